#pragma once
// A point-to-point move through waypoints (the transit between welds, the approach to a
// weld's scan pose, issue 9): the velocity law (MULTI eq. 18-21, its limits) with the
// waypoints as its look-ahead targets, then in position at the last one.
//
// The velocity law lets go of a target within reach_tolerance_mm of the MEASURED pose; a
// robot's dead time and lag carry the tool on by speed x latency (0.5 mm at the law's end
// speed in the simulated cell). So once the tool is at rest, a move that is not within
// in_position of the last waypoint flies it again at settle_speed (slow enough that the
// latency carries it less than the tolerance), at most max_settles times, then fails.
//
// Pure code: no threads, clocks or I/O. Everything is allocated in the constructor; start()
// and step() do not allocate, lock or throw. Every twist is finite and within the law's
// limits (the law's guarantee).
#include "seamtrack/core/lookahead.hpp"
#include "seamtrack/core/velocity_law.hpp"

#include <cstdint>
#include <span>

namespace seamtrack {

struct WaypointMoveConfig {
  double speed_mm_s = 60;           // cruise (<= the law's max_speed_mm_s)
  double settle_speed_mm_s = 2;     // flying the last waypoint again
  double in_position_mm = 0.2;      // arrived: within this of the last waypoint ...
  double in_position_rad = 0.0034906585039886592;  // ... and this (0.2 deg), at rest
  int max_settles = 5;              // re-flights of the last waypoint before giving up
  double rest_s = 0.1;              // at rest: the command zero this long (cover the robot's
                                    // dead time + 3 x its lag; 25 cycles at 250 Hz) ...
  double rest_speed_mm_s = 12.5;    // ... and the measured pose moving slower than this (above
                                    // the measurement noise; 0.05 mm per cycle at 250 Hz)
};

enum class MoveStatus : std::uint8_t {
  idle,      // nothing to do (not started)
  moving,    // flying the waypoints
  settling,  // at rest but not in position: flying the last waypoint again
  arrived,   // at rest within in_position of the last waypoint
  failed,    // not in position after max_settles, the law's input invalid, or the measured
             // pose stale for rest_s (rest_cycles() cycles) in a row (fail_reason says which)
};
const char* to_string(MoveStatus s);

class WaypointMove {
 public:
  /// law: the cell's velocity law (its limits; its travel speed is replaced by the move's
  /// speeds). capacity: the most waypoints one move may have. Throws std::invalid_argument
  /// on a bad configuration (construction only).
  WaypointMove(const VelocityLawConfig& law, const WaypointMoveConfig& cfg, std::size_t capacity = 16);

  /// Starts a move through `waypoints` (base frame, at least one). False, and status
  /// failed, when there are more than the capacity or a pose is not finite.
  bool start(std::span<const Transform> waypoints) noexcept;
  /// One control cycle: the measured tool pose (at tool_t_s) and the cycle's time; the twist
  /// to send. Zero twist when idle, arrived or failed.
  MoveStatus step(const Transform& tool, double tool_t_s, double now_s, Twist& out) noexcept;

  MoveStatus status() const noexcept { return status_; }
  int settles() const noexcept { return settles_; }
  /// Waypoints not reached yet (the last one while settling).
  std::size_t remaining() const noexcept { return buffer_.size(); }
  /// The last waypoint (Identity before the first start()).
  const Transform& goal() const noexcept { return goal_; }
  /// Why it failed: the law's status on the failing cycle (buffer_dry: not in position
  /// after max_settles; stale_state: no fresh measured pose for rest_cycles() cycles, the law
  /// decelerating meanwhile).
  MotionStatus fail_reason() const noexcept { return fail_reason_; }
  /// rest_s at the law's control rate: max(1, ceil(rest_s x control_rate_hz)) cycles.
  int rest_cycles() const noexcept { return rest_cycles_; }

 private:
  void push_goal() noexcept;

  WaypointMoveConfig cfg_;
  int rest_cycles_ = 1;
  double rest_motion_mm_ = 0;  // rest_speed_mm_s over one control cycle
  VelocityLaw cruise_, settle_;
  VelocityLaw* law_ = nullptr;
  LookaheadBuffer buffer_;
  Transform goal_ = Transform::Identity();
  double goal_s_ = 0;
  MoveStatus status_ = MoveStatus::idle;
  MotionStatus fail_reason_ = MotionStatus::buffer_dry;
  int settles_ = 0;
  int rest_ = 0;
  int stale_ = 0;  // control cycles in a row on a stale measured pose
  bool have_last_ = false;
  Vec3 last_p_ = Vec3::Zero();
};

}  // namespace seamtrack
