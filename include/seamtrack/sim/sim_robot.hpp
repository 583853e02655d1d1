#pragma once
// The simulated robot: integrates Cartesian twist commands through a dead time and a
// first-order lag, with acceleration and speed limits and optional pose noise, and
// publishes its state at its own rate. Deterministic: the state at time t depends only on
// the commands sent before t - dead_time and on the seed.
//
// It is advanced lazily to the clock's time on every call (1 ms steps), under a mutex: the
// simulator is not a real-time path, and this keeps lockstep runs repeatable whatever the
// thread interleaving.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/robot.hpp"
#include "seamtrack/sim/faults.hpp"

#include <array>
#include <cstdint>
#include <mutex>

namespace seamtrack::sim {

struct SimRobotParams {
  double lag_s = 0.02;
  double dead_time_s = 0.008;
  double state_rate_hz = 250;
  double pose_noise_mm = 0;
  double max_linear_speed_mm_s = 250;
  double max_angular_speed_rad_s = 1.0;
  double max_linear_accel_mm_s2 = 2000;
  double max_angular_accel_rad_s2 = 20;
  double command_hold_s = 0.1;  // the controller's watchdog: no new command this long -> stop
  double step_s = 0.001;        // integration step
  std::uint64_t seed = 1;

  static SimRobotParams from_config(const config::RobotConfig& rc, std::uint64_t seed);
};

class SimRobot final : public hal::Robot {
 public:
  SimRobot(const SimRobotParams& p, hal::Clock& clock, const FaultSchedule& faults, const Transform& start_pose);

  hal::StartupStatus connect() override;
  bool latest_state(hal::RobotState& out) const noexcept override;
  hal::CommandStatus send_twist(const hal::Twist& cmd, double t_s) noexcept override;
  hal::CommandStatus stop(double t_s) noexcept override;
  hal::RobotLink link() const noexcept override;

  /// The true pose (no noise) at the clock's current time; for the camera and ground truth.
  Transform true_pose_now() const noexcept;
  /// The true pose at time t (t not before the last advance; advances the model to t).
  Transform true_pose_at(double t_s) const noexcept;
  /// Current true velocity (after lag and limits).
  hal::Twist velocity() const noexcept;

 private:
  struct Cmd {
    double t_s = 0;
    hal::Twist twist;
  };
  void advance_locked(double t_s) const noexcept;
  hal::Twist command_at_locked(double t_s) const noexcept;
  void publish_locked(double t_tick) const noexcept;

  SimRobotParams p_;
  hal::Clock& clock_;
  const FaultSchedule& faults_;
  mutable std::mutex m_;
  bool connected_ = false;
  // Model state (mutable: advanced lazily from const readers).
  mutable double t_ = 0;
  mutable Transform pose_;
  mutable hal::Twist vel_;
  mutable double next_publish_s_ = 0;
  mutable std::uint64_t publish_count_ = 0;
  mutable hal::RobotState published_;
  mutable bool has_published_ = false;
  mutable bool deviation_applied_ = false;
  // Commands waiting for their dead time: a fixed ring, oldest first.
  static constexpr std::size_t kCmdRing = 1024;
  mutable std::array<Cmd, kCmdRing> cmds_{};
  mutable std::size_t cmd_head_ = 0, cmd_count_ = 0;
  mutable Cmd active_{};  // the command in effect (already past its dead time)
  mutable bool has_active_ = false;
};

}  // namespace seamtrack::sim
