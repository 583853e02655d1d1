#pragma once
// The safety supervisor's decision logic (docs/safety.md): a plain class with no threads,
// clocks or I/O. Each step() takes one snapshot of the cell's health signals and says
// whether a fault must latch, and which. The Pipeline's supervisor thread gathers the
// signals, calls step() at its period and carries out the reaction (arc off, robot stop,
// latch); tests drive step() directly.
//
// Flag_cam (the vision stopped working, MULTI §2.2 (3)):
//   camera_timeout        no frame for safety.camera_timeout_ms
//   camera_error          the camera reported errors on kCameraErrorsInARow grabs in a row
//   camera_disconnected   the camera is gone
//   invalid_frames        more than safety.max_invalid_ms of invalid extractions in a row (as frames)
//                         (frames whose stripe shortens toward the plates' end are the
//                         seam's end, judged by the planner, and not counted)
//   buffer_empty          the look-ahead buffer is empty while the arc is on
// Flag_R (the robot is not where it should be):
//   robot_deviation       the measured tool pose is further than safety.max_deviation_mm /
//                         _deg from the expected one (the commanded twists integrated from
//                         the measured pose, pulled back to it with time constant
//                         expected_time_constant_s, so a jump shows at once and a robot
//                         that does not follow its commands within a few seconds)
//   robot_state_stale     no new robot state for safety.robot_state_timeout_ms
//   robot_link_lost       the robot backend reports its link down
// Others:
//   heartbeat_missed      a pipeline thread did not beat for safety.heartbeat_timeout_ms
//   welder_fault          the welder reports a fault
//   command_invalid       a command sent was not finite or beyond the limits
//   command_rejected      the robot backend refused a command
//   tracking_fault        the tracking pipeline stopped on its own fault (seam lost, no seam
//                         found, real-time set-up refused): the detail names it
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/core/pose.hpp"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace seamtrack::runtime {

enum class SafetyFault : std::uint8_t {
  none,
  camera_timeout,
  camera_error,
  camera_disconnected,
  invalid_frames,
  buffer_empty,
  robot_deviation,
  robot_state_stale,
  robot_link_lost,
  heartbeat_missed,
  welder_fault,
  command_invalid,
  command_rejected,
  tracking_fault,
  stop_requested,  // not a fault: the reaction of a clean stop (SIGTERM, `ctl stop`)
};
const char* to_string(SafetyFault f);  // snake_case as above
/// "Flag_cam", "Flag_R" or "other".
const char* flag_of(SafetyFault f);

/// The pipeline threads the supervisor watches (heartbeats).
enum class WatchedThread : std::uint8_t { capture, extraction, planner, motion, count };
const char* to_string(WatchedThread t);

struct SupervisorConfig {
  double period_s = 0.004;            // the supervisor's own period (the control period)
  double camera_timeout_s = 0.1;
  int max_invalid_frames = 10;
  int camera_errors_in_a_row = 3;
  double max_deviation_mm = 5;
  double max_deviation_rad = 0.0873;
  double robot_state_timeout_s = 0.1;
  double heartbeat_timeout_s = 0.5;
  double expected_time_constant_s = 1.0;
  double max_speed_mm_s = 100, max_angular_rad_s = 1;  // commands beyond these: command_invalid
  std::size_t flight_recorder_cycles = 5000;
  static SupervisorConfig from_cell(const config::CellConfig& cell);
};

/// What the pipeline tells the supervisor about the job, one value per step.
/// moving: a move between welds (arc off; no seam expected, so invalid frames are not a fault).
enum class JobPhase : std::uint8_t { idle, approach, tracking, finishing, finished, fault, moving };

/// One snapshot of the health signals (gathered by the supervisor thread).
struct SupervisorInputs {
  double now_s = 0;
  JobPhase phase = JobPhase::idle;
  bool arc_on = false;             // the supervisor switched the arc on (its own record)
  // Camera.
  bool have_frame = false;
  double last_frame_s = 0;         // clock time of the newest frame grabbed
  bool camera_disconnected = false;
  int camera_errors_in_a_row = 0;
  int invalid_in_a_row = 0;        // invalid extractions in a row (seam-end frames excluded)
  std::size_t buffer_size = 0;
  // Robot.
  bool have_state = false;
  std::uint64_t state_sequence = 0;
  double state_t_s = 0;
  Transform tool = Transform::Identity();
  bool link_up = true;
  // The newest command sent and whether the backend took it.
  bool have_command = false;
  Vec3 cmd_linear_mm_s = Vec3::Zero();
  Vec3 cmd_angular_rad_s = Vec3::Zero();
  bool command_rejected = false;
  bool command_link_down = false;
  // Threads: last heartbeat time (clock), < 0 = not started yet.
  double beat_s[static_cast<int>(WatchedThread::count)] = {-1, -1, -1, -1};
  bool welder_fault = false;
  bool tracking_fault = false;
};

/// One supervisor cycle in the flight recorder (plain numbers: copyable into the log).
struct FlightRecord {
  double t_s = 0;
  JobPhase phase = JobPhase::idle;
  bool arc_on = false;
  double frame_age_s = -1;       // -1: no frame yet
  int invalid_in_a_row = 0;
  std::uint32_t buffer_size = 0;
  double tool_mm[3] = {0, 0, 0};
  double deviation_mm = 0, deviation_deg = 0;
  double cmd_speed_mm_s = 0, cmd_angular_deg_s = 0;
  double state_age_s = -1;
  SafetyFault fault = SafetyFault::none;
};

class SupervisorLogic {
 public:
  explicit SupervisorLogic(const SupervisorConfig& cfg);
  /// One cycle: updates the expected pose, records the cycle, and returns the fault to
  /// latch (none when healthy). No allocation. detail_thread: the thread that missed its
  /// heartbeat (heartbeat_missed only).
  SafetyFault step(const SupervisorInputs& in) noexcept;
  WatchedThread missed_thread() const noexcept { return missed_; }
  /// The measured-vs-expected distance of the last step (mm, rad).
  double deviation_mm() const noexcept { return dev_mm_; }
  double deviation_rad() const noexcept { return dev_rad_; }
  /// Forget the expected pose (a new job; a reset).
  void reset() noexcept;

  /// The last cycles, oldest first (up to flight_recorder_cycles).
  std::vector<FlightRecord> flight_record() const;
  std::size_t recorded() const noexcept { return count_; }

 private:
  SafetyFault check(const SupervisorInputs& in) noexcept;
  void update_expected(const SupervisorInputs& in) noexcept;
  void record(const SupervisorInputs& in, SafetyFault f) noexcept;
  SupervisorConfig cfg_;
  double active_since_s_ = -1;  // when the job became active (-1: idle)
  bool have_expected_ = false;
  std::uint64_t last_seq_ = 0;
  double last_state_t_ = 0;
  Transform expected_ = Transform::Identity();
  double dev_mm_ = 0, dev_rad_ = 0;
  WatchedThread missed_ = WatchedThread::capture;
  std::vector<FlightRecord> ring_;  // allocated in the constructor
  std::size_t head_ = 0, count_ = 0;
};

}  // namespace seamtrack::runtime
