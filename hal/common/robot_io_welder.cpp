// The robot_io welder: the arc is a digital output of the robot controller (e.g. UR
// set_digital_out), an optional digital input reports a welder fault. Works with any robot
// backend that offers digital_io().
#include "seamtrack/hal/backend_factories.hpp"
#include "seamtrack/hal/digital_io.hpp"

#include <atomic>
#include <optional>

namespace seamtrack::hal {

const char* to_string(IoStatus s) {
  switch (s) {
    case IoStatus::ok: return "ok";
    case IoStatus::no_such_io: return "no such I/O";
    case IoStatus::link_down: return "link down";
  }
  return "unknown";
}

namespace {

WelderCommandStatus to_welder(IoStatus s) {
  switch (s) {
    case IoStatus::ok: return WelderCommandStatus::ok;
    case IoStatus::link_down: return WelderCommandStatus::link_down;
    case IoStatus::no_such_io: break;
  }
  return WelderCommandStatus::failed;
}

class RobotIoWelder final : public Welder {
 public:
  RobotIoWelder(Robot& robot, DigitalIo& io, int out, std::optional<int> fault_in)
      : robot_(robot), io_(io), out_(out), fault_in_(fault_in) {}

  StartupStatus connect() override {
    if (robot_.link() != RobotLink::connected)
      return StartupStatus::failure("robot_io: the robot controller is not connected (connect the robot first)");
    const IoStatus s = io_.set_digital_out(out_, false, 0.0);  // arc off from the start
    if (s != IoStatus::ok)
      return StartupStatus::failure("robot_io: cannot set digital output " + std::to_string(out_) + " off (" +
                                    to_string(s) + ")");
    return StartupStatus::success();
  }

  WelderCommandStatus arc_on(double t_s) noexcept override {
    const IoStatus s = io_.set_digital_out(out_, true, t_s);
    if (s == IoStatus::ok) requested_.store(true, std::memory_order_release);
    error_.store(s == IoStatus::ok ? "" : "robot_io: the arc-on output could not be set", std::memory_order_release);
    return to_welder(s);
  }

  WelderCommandStatus arc_off(double t_s) noexcept override {
    requested_.store(false, std::memory_order_release);  // whatever the link says: we want it off
    const IoStatus s = io_.set_digital_out(out_, false, t_s);
    error_.store(s == IoStatus::ok ? "" : "robot_io: the arc-off output could not be set", std::memory_order_release);
    return to_welder(s);
  }

  WelderState state(double t_s) const noexcept override {
    WelderState w;
    w.t_s = t_s;
    w.arc_requested = requested_.load(std::memory_order_acquire);
    bool fault = false;
    if (fault_in_ && io_.digital_in(*fault_in_, fault) && fault) {
      w.arc = ArcState::fault;
      return w;
    }
    if (robot_.link() != RobotLink::connected) {
      // The output can no longer be read back: the welder is out of our control.
      w.arc = ArcState::fault;
      return w;
    }
    bool out = false;
    if (io_.digital_out(out_, out))
      w.arc = out ? ArcState::on : ArcState::off;
    else
      w.arc = w.arc_requested ? ArcState::on : ArcState::off;
    return w;
  }

  const char* last_error() const noexcept override { return error_.load(std::memory_order_acquire); }

 private:
  Robot& robot_;
  DigitalIo& io_;
  const int out_;
  const std::optional<int> fault_in_;
  std::atomic<bool> requested_{false};
  std::atomic<const char*> error_{""};
};

}  // namespace

std::unique_ptr<Welder> make_robot_io_welder(const config::CellConfig& cell, Robot& robot, Clock&,
                                             std::string& error) {
  if (!cell.welder.robot_io) {
    error = "welder.robot_io: missing (the output that switches the arc)";
    return nullptr;
  }
  DigitalIo* io = robot.digital_io();
  if (!io) {
    error = std::string("welder.backend 'robot_io' needs a robot backend with digital I/O; robot.backend '") +
            config::to_string(cell.robot.backend) + "' has none";
    return nullptr;
  }
  return std::make_unique<RobotIoWelder>(robot, *io, cell.welder.robot_io->arc_on_output,
                                         cell.welder.robot_io->arc_fault_input);
}

}  // namespace seamtrack::hal
