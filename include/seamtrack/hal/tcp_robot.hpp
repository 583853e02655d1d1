#pragma once
// The tcp robot backend (robot.backend tcp): velocity streaming to a robot controller over
// TCP, the actual tool pose read back, the controller's digital I/O. Two dialects
// (robot.tcp.dialect): ur (Universal Robots URScript + real-time state stream) and generic
// (seamtrack's line protocol). Wire formats: docs/protocols.md; behaviour: docs/hardware.md.
//
// Threads: connect() starts one I/O thread that owns the sockets (connect, reconnect with
// back-off, send at robot.tcp.cycle_ms, receive and validate). The Robot / DigitalIo calls
// only touch atomics and seqlock slots: no lock, no allocation, no system call other than
// clock_gettime and (stop, set_digital_out) one write to an eventfd that wakes the thread.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/digital_io.hpp"
#include "seamtrack/hal/robot.hpp"
#include "seamtrack/hal/tcp_protocol.hpp"

#include <cstdint>
#include <memory>
#include <string>

namespace seamtrack::hal {

/// Everything the backend reads from the config, in internal units.
struct TcpRobotSettings {
  config::TcpDialect dialect = config::TcpDialect::generic;
  std::string host;
  int port = 0;
  int state_port = 0;  // ur; == port: one connection carries both
  double cycle_s = 0.008;
  double state_timeout_s = 0.02;
  double connect_timeout_s = 2;
  double reconnect_min_s = 0.1;
  double reconnect_max_s = 2;
  double send_timeout_s = 0.02;
  double watchdog_s = 0.1;
  int max_bad_messages = 5;
  tcp::Workspace workspace;
  double max_linear_speed_mm_s = 100;
  double max_angular_speed_rad_s = 1;
  double max_linear_accel_mm_s2 = 1000;
};

/// From a loaded config; false (and `error` set, naming the key) when robot.tcp is missing.
bool tcp_settings_from(const config::CellConfig& cell, TcpRobotSettings& out, std::string& error);

struct TcpRobotStats {
  std::uint64_t states = 0;          // valid states published
  std::uint64_t garbage = 0;         // invalid messages dropped
  std::uint64_t commands_sent = 0;   // velocity commands written to the socket
  std::uint64_t sessions = 0;        // connections established
  std::uint64_t connect_failures = 0;
};

class TcpRobot final : public Robot, public DigitalIo {
 public:
  TcpRobot(TcpRobotSettings settings, Clock& clock);
  ~TcpRobot() override;
  TcpRobot(const TcpRobot&) = delete;
  TcpRobot& operator=(const TcpRobot&) = delete;

  /// Resolves the host, starts the I/O thread and waits up to robot.tcp.connect_timeout_ms
  /// for the first valid state. On failure the thread is stopped again.
  StartupStatus connect() override;

  bool latest_state(RobotState& out) const noexcept override;
  CommandStatus send_twist(const Twist& cmd, double t_s) noexcept override;
  CommandStatus stop(double t_s) noexcept override;
  RobotLink link() const noexcept override;
  DigitalIo* digital_io() noexcept override { return this; }
  const char* last_error() const noexcept override;

  IoStatus set_digital_out(int index, bool value, double t_s) noexcept override;
  bool digital_in(int index, bool& value) const noexcept override;
  bool digital_out(int index, bool& value) const noexcept override;

  TcpRobotStats stats() const noexcept;
  const TcpRobotSettings& settings() const noexcept;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace seamtrack::hal
