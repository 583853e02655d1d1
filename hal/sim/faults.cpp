#include "seamtrack/sim/faults.hpp"

#include <algorithm>
#include <cstring>

namespace seamtrack::sim {

const char* to_string(FaultType t) {
  switch (t) {
    case FaultType::camera_stall: return "camera_stall";
    case FaultType::camera_disconnect: return "camera_disconnect";
    case FaultType::robot_deviation: return "robot_deviation";
    case FaultType::robot_link_loss: return "robot_link_loss";
    case FaultType::arc_fault: return "arc_fault";
  }
  return "unknown";
}

bool fault_type_from_string(const char* s, FaultType& out) {
  for (FaultType t : {FaultType::camera_stall, FaultType::camera_disconnect, FaultType::robot_deviation,
                      FaultType::robot_link_loss, FaultType::arc_fault}) {
    if (std::strcmp(s, to_string(t)) == 0) {
      out = t;
      return true;
    }
  }
  return false;
}

FaultSchedule::FaultSchedule(std::vector<Fault> faults) : faults_(std::move(faults)) {
  std::stable_sort(faults_.begin(), faults_.end(), [](const Fault& a, const Fault& b) { return a.at_s < b.at_s; });
}

const Fault* FaultSchedule::active(FaultType type, double t_s) const {
  for (const Fault& f : faults_) {
    if (f.at_s > t_s) break;
    if (f.type == type && f.active_at(t_s)) return &f;
  }
  return nullptr;
}

}  // namespace seamtrack::sim
