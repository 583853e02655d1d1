#pragma once
// Scripted faults of the simulated cell, by simulated time.
#include <cstdint>
#include <functional>
#include <vector>

namespace seamtrack::sim {

enum class FaultType : std::uint8_t {
  camera_stall,       // frames stop (grab times out)
  camera_disconnect,  // the camera reports disconnected
  robot_deviation,    // the robot's pose jumps by `mm` off the commanded path
  robot_link_loss,    // robot state stops and the link reports disconnected
  arc_fault,          // the welder reports a fault
  camera_garbage,     // frames keep coming but are unreadable (uniform noise)
  thread_stall,       // a pipeline thread stops running (`thread` names it)
};
const char* to_string(FaultType t);

/// The threads a thread_stall can stop (Pipeline's thread indices, in this order).
enum class StallThread : std::uint8_t { capture, extraction, planner, motion, supervisor };
const char* to_string(StallThread t);
bool fault_type_from_string(const char* s, FaultType& out);

struct Fault {
  FaultType type = FaultType::camera_stall;
  double at_s = 0;
  double duration_s = 0;  // 0 = until the end of the run
  double mm = 0;          // robot_deviation: size of the jump
  StallThread thread = StallThread::capture;  // thread_stall: which thread
  bool active_at(double t_s) const { return t_s >= at_s && (duration_s <= 0 || t_s < at_s + duration_s); }
};

/// The run's fault script, sorted by time. Queries are O(number of faults), no allocation.
class FaultSchedule {
 public:
  FaultSchedule() = default;
  explicit FaultSchedule(std::vector<Fault> faults);
  const std::vector<Fault>& faults() const { return faults_; }
  /// The first fault of this type active at t, or nullptr.
  const Fault* active(FaultType type, double t_s) const;
  /// thread_stall: until when `thread` must not run, at t (<= t_s: it runs; +inf: for good).
  double stalled_until(StallThread thread, double t_s) const;
  /// The pipeline's stall hook (PipelineConfig::stall_until) for this script: asks
  /// stalled_until() with the thread's index (StallThread order); empty when the script has
  /// no thread_stall. The schedule must outlive the function.
  std::function<double(int, double)> stall_hook() const;

 private:
  std::vector<Fault> faults_;
};

}  // namespace seamtrack::sim
