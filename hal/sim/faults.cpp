#include "seamtrack/sim/faults.hpp"

#include <algorithm>
#include <limits>
#include <cstring>

namespace seamtrack::sim {

const char* to_string(FaultType t) {
  switch (t) {
    case FaultType::camera_stall: return "camera_stall";
    case FaultType::camera_disconnect: return "camera_disconnect";
    case FaultType::robot_deviation: return "robot_deviation";
    case FaultType::robot_link_loss: return "robot_link_loss";
    case FaultType::arc_fault: return "arc_fault";
    case FaultType::camera_garbage: return "camera_garbage";
    case FaultType::thread_stall: return "thread_stall";
  }
  return "unknown";
}

const char* to_string(StallThread t) {
  switch (t) {
    case StallThread::capture: return "capture";
    case StallThread::extraction: return "extraction";
    case StallThread::planner: return "planner";
    case StallThread::motion: return "motion";
    case StallThread::supervisor: return "supervisor";
  }
  return "unknown";
}

bool fault_type_from_string(const char* s, FaultType& out) {
  for (FaultType t : {FaultType::camera_stall, FaultType::camera_disconnect, FaultType::robot_deviation,
                      FaultType::robot_link_loss, FaultType::arc_fault, FaultType::camera_garbage,
                      FaultType::thread_stall}) {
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

namespace seamtrack::sim {

double FaultSchedule::stalled_until(StallThread thread, double t_s) const {
  double until = t_s;
  for (const Fault& f : faults_) {
    if (f.at_s > t_s) break;
    if (f.type == FaultType::thread_stall && f.thread == thread && f.active_at(t_s)) {
      until = std::max(until, f.duration_s > 0 ? f.at_s + f.duration_s : std::numeric_limits<double>::infinity());
    }
  }
  return until;
}

std::function<double(int, double)> FaultSchedule::stall_hook() const {
  for (const Fault& f : faults_) {
    if (f.type == FaultType::thread_stall) {
      return [this](int thread, double now_s) { return stalled_until(static_cast<StallThread>(thread), now_s); };
    }
  }
  return {};
}

}  // namespace seamtrack::sim
