#pragma once
// Robot HAL: the latest measured tool pose, and Cartesian twist commands in the base frame.
#include "seamtrack/core/pose.hpp"
#include "seamtrack/hal/digital_io.hpp"
#include "seamtrack/hal/status.hpp"

#include <cstdint>

namespace seamtrack::hal {

enum class RobotLink : std::uint8_t { connected, disconnected, error };
const char* to_string(RobotLink s);

struct RobotState {
  std::uint64_t sequence = 0;  // increments with every new state from the controller
  double t_s = 0;              // when the controller measured it, on the cell's clock
  Transform base_T_tool = Transform::Identity();
  RobotLink link = RobotLink::disconnected;
};

/// Cartesian velocity of the tool centre point, base frame.
struct Twist {
  Vec3 linear_mm_s = Vec3::Zero();
  Vec3 angular_rad_s = Vec3::Zero();
};

enum class CommandStatus : std::uint8_t {
  ok,
  rejected,   // not finite, or beyond the backend's limits: nothing was sent
  link_down,  // not connected
};
const char* to_string(CommandStatus s);

/// Threads: the motion thread calls latest_state() and send_twist() every control cycle; the
/// supervisor thread calls latest_state(), link() and stop() on its own (it must be able to
/// stop the robot when the motion thread is stuck). Backends make these four calls safe to
/// use from two threads at once, without blocking either for long (docs/safety.md).
class Robot {
 public:
  virtual ~Robot() = default;
  virtual StartupStatus connect() = 0;

  // Steady state: no allocation, no exceptions.
  /// Copies the latest state; false if no state has arrived yet.
  virtual bool latest_state(RobotState& out) const noexcept = 0;
  /// Streams one velocity command, sent at t_s on the cell's clock.
  virtual CommandStatus send_twist(const Twist& cmd, double t_s) noexcept = 0;
  /// Zero twist, then the backend's own stop.
  virtual CommandStatus stop(double t_s) noexcept = 0;
  virtual RobotLink link() const noexcept = 0;
  /// The controller's digital I/O, when the backend offers it (the robot_io welder); nullptr
  /// otherwise. The pointer stays valid as long as the robot object.
  virtual DigitalIo* digital_io() noexcept { return nullptr; }
  /// What went wrong last (link lost, a rejected value, a peer's garbage): a static or
  /// preallocated string, valid until the next call. Empty when nothing went wrong.
  virtual const char* last_error() const noexcept { return ""; }
};

}  // namespace seamtrack::hal
