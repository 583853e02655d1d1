#pragma once
// PBVS velocity law (MULTI §3.1.5, eq. 18-21, rotation by axis-angle): one call per control
// cycle turns the measured tool pose and the next target of the look-ahead buffer into a
// Cartesian twist in the base frame.
//
//   translation: v = delta * unit(Q_(i+1) - p)                        (eq. 18-19)
//   rotation:    dR = R_(i+1) * R^T (base frame), w = rotvec(dR) / T,  T = |Q_(i+1) - p| / |v|
//                so the rotation finishes when the tool arrives        (eq. 20-21)
//   a target is popped when the tool is within reach_tolerance_mm of it, or has passed it
//   (its projection on the segment previous target -> target lies beyond the target).
//   Limits: speed, angular rate (scaling v and w together keeps them synchronised),
//   acceleration as the change of the command per cycle (1 / control_rate_hz), angular
//   acceleration likewise; near the end of the buffer the speed is capped so the tool can
//   stop at the last target. Buffer dry, stale robot state or stale path data: decelerate
//   to a stop within the acceleration limits. Non-finite input: zero twist at once.
//
// Every output is finite. Time is an argument; no allocation; no exceptions after
// construction.
#include "seamtrack/core/lookahead.hpp"
#include "seamtrack/core/trajectory.hpp"

#include <cstdint>

namespace seamtrack {

struct VelocityLawConfig {
  double travel_speed_mm_s = 8.0;            // delta (MULTI eq. 19), 0 < delta <= max_speed
  double control_rate_hz = 250.0;            // the cycle the limits are applied at
  double max_speed_mm_s = 100.0;
  double max_accel_mm_s2 = 1000.0;           // |v_k - v_(k-1)| <= max_accel / rate
  double max_angular_speed_rad_s = 0.7853981633974483;  // 45 deg/s
  double max_angular_accel_rad_s2 = 5.0;     // |w_k - w_(k-1)| <= this / rate
  double reach_tolerance_mm = 0.1;           // a target within this is reached
  double max_state_age_s = 0.02;             // measured pose older than this: stale
  double max_path_age_s = 0;                 // newest path point older than this: stale
                                             // (0 = off; must cover the planner latency)
  bool synchronize = true;                   // angular limit slows the translation too
};

enum class MotionStatus : std::uint8_t {
  tracking,       // moving toward a target
  buffer_dry,     // no target left: decelerating (or stopped)
  stale_state,    // the measured pose is too old: decelerating
  stale_path,     // no new path point for max_path_age_s: decelerating
  invalid_input,  // a non-finite or non-orthonormal measured pose, or a non-finite time: zero
};
const char* to_string(MotionStatus s);

/// Which limits shaped the command this cycle (bit flags).
enum LimitFlag : std::uint8_t {
  kLimitSpeed = 1,        // max_speed_mm_s
  kLimitAngular = 2,      // max_angular_speed_rad_s
  kLimitAccel = 4,        // max_accel_mm_s2
  kLimitAngularAccel = 8, // max_angular_accel_rad_s2
  kLimitEnd = 16,         // braking toward the last target of the buffer
};

struct MotionCommand {
  Twist twist;
  MotionStatus status = MotionStatus::invalid_input;
  std::uint8_t limits = 0;     // LimitFlag bits
  int popped = 0;              // targets popped this cycle
  double distance_mm = 0;      // tool to the current target (0 without one)
  double angle_rad = 0;        // orientation error to the current target
  double cross_track_mm = 0;   // tool to the line previous target -> current target
  bool standstill() const noexcept {
    return twist.linear_mm_s.isZero(0) && twist.angular_rad_s.isZero(0);
  }
};

class VelocityLaw {
 public:
  /// Throws std::invalid_argument on a bad configuration (construction only).
  explicit VelocityLaw(const VelocityLawConfig& cfg = {});

  /// One control cycle. tool: measured base_T_tool, measured at tool_t_s; now_s: the
  /// cycle's time (same clock). Pops reached targets from the buffer.
  MotionCommand step(const Transform& tool, double tool_t_s, double now_s, LookaheadBuffer& buffer) noexcept;
  /// Forgets the last command (next one starts from zero) and the segment start.
  void reset() noexcept;

  const Twist& last_command() const noexcept { return last_; }
  const VelocityLawConfig& config() const noexcept { return cfg_; }
  double cycle_s() const noexcept { return dt_; }

 private:
  MotionCommand brake(MotionStatus why) noexcept;

  VelocityLawConfig cfg_;
  double dt_;
  Twist last_;
  Vec3 seg_start_ = Vec3::Zero();
  bool have_seg_start_ = false;
};

}  // namespace seamtrack
