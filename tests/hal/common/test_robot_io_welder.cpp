// The robot_io welder on a fake robot with digital I/O, and the factory's refusals.
#include "seamtrack/hal/backend_factories.hpp"
#include "seamtrack/hal/factory.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <array>

#include "alloc_counter.hpp"

namespace {

namespace cfg = seamtrack::config;
namespace hal = seamtrack::hal;
using seamtrack::test::kMinimalCell;
using seamtrack::test::replaced;

class FakeIoRobot final : public hal::Robot, public hal::DigitalIo {
 public:
  hal::StartupStatus connect() override { return hal::StartupStatus::success(); }
  bool latest_state(hal::RobotState&) const noexcept override { return false; }
  hal::CommandStatus send_twist(const hal::Twist&, double) noexcept override { return hal::CommandStatus::ok; }
  hal::CommandStatus stop(double) noexcept override { return hal::CommandStatus::ok; }
  hal::RobotLink link() const noexcept override { return link_; }
  hal::DigitalIo* digital_io() noexcept override { return with_io ? this : nullptr; }

  hal::IoStatus set_digital_out(int index, bool value, double) noexcept override {
    if (link_ != hal::RobotLink::connected) return hal::IoStatus::link_down;
    if (index < 0 || index >= 8) return hal::IoStatus::no_such_io;
    outs[static_cast<std::size_t>(index)] = value;
    ++writes;
    return hal::IoStatus::ok;
  }
  bool digital_in(int index, bool& value) const noexcept override {
    if (index < 0 || index >= 8) return false;
    value = ins[static_cast<std::size_t>(index)];
    return true;
  }
  bool digital_out(int index, bool& value) const noexcept override {
    if (!readback || index < 0 || index >= 8) return false;
    value = outs[static_cast<std::size_t>(index)];
    return true;
  }

  hal::RobotLink link_ = hal::RobotLink::connected;
  bool with_io = true, readback = true;
  std::array<bool, 8> outs{}, ins{};
  int writes = 0;
};

cfg::CellConfig io_cell(const std::string& block) {
  const auto r = cfg::parse_cell_config(
      replaced(kMinimalCell, "welder:\n  backend: sim\n", "welder:\n  backend: robot_io\n  robot_io:\n" + block),
      "io.yaml");
  EXPECT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors.front().to_string());
  return r.config.value_or(cfg::CellConfig{});
}

TEST(RobotIoWelderAlloc, SwitchingAndStateAllocateNothing) {
#if !SEAMTRACK_ALLOC_COUNTING
  GTEST_SKIP() << "the sanitizer replaces operator new";
#endif
  const cfg::CellConfig cell = io_cell("    arc_on_output: 3\n    arc_fault_input: 5\n");
  FakeIoRobot robot;
  hal::WallClock clock;
  std::string err;
  auto w = hal::make_robot_io_welder(cell, robot, clock, err);
  ASSERT_NE(w, nullptr) << err;
  ASSERT_TRUE(w->connect());
  seamtrack::test::AllocScope scope;
  for (int k = 0; k < 200; ++k) {
    const double now = k * 0.004;
    if (k == 10) (void)w->arc_on(now);
    if (k == 50) robot.ins[5] = true;
    if (k == 60) (void)w->arc_off(now);
    if (k == 80) robot.link_ = hal::RobotLink::disconnected;
    if (k == 90) (void)w->arc_on(now);  // refused: link down
    if (k == 100) robot.link_ = hal::RobotLink::connected;
    (void)w->state(now);
    (void)w->last_error();
  }
  EXPECT_EQ(scope.count(), 0);
}

TEST(RobotIoWelder, SwitchesTheOutputAndReadsTheFaultInput) {
  const cfg::CellConfig cell = io_cell("    arc_on_output: 3\n    arc_fault_input: 5\n");
  FakeIoRobot robot;
  robot.outs[3] = true;  // left on by someone: connect switches it off
  hal::WallClock clock;
  std::string err;
  auto w = hal::make_robot_io_welder(cell, robot, clock, err);
  ASSERT_NE(w, nullptr) << err;
  ASSERT_TRUE(w->connect());
  EXPECT_FALSE(robot.outs[3]);
  EXPECT_EQ(w->state(0).arc, hal::ArcState::off);

  EXPECT_EQ(w->arc_on(1), hal::WelderCommandStatus::ok);
  EXPECT_TRUE(robot.outs[3]);
  EXPECT_EQ(w->state(1).arc, hal::ArcState::on);
  EXPECT_TRUE(w->state(1).arc_requested);

  robot.ins[5] = true;  // the power source reports a fault
  EXPECT_EQ(w->state(2).arc, hal::ArcState::fault);
  EXPECT_EQ(w->arc_off(2), hal::WelderCommandStatus::ok);
  EXPECT_EQ(w->arc_off(2), hal::WelderCommandStatus::ok);  // idempotent
  EXPECT_FALSE(robot.outs[3]);
  robot.ins[5] = false;
  EXPECT_EQ(w->state(3).arc, hal::ArcState::off);

  robot.link_ = hal::RobotLink::disconnected;  // the output is out of reach
  EXPECT_EQ(w->state(4).arc, hal::ArcState::fault);
  EXPECT_EQ(w->arc_on(4), hal::WelderCommandStatus::link_down);
  EXPECT_EQ(w->arc_off(4), hal::WelderCommandStatus::link_down);
  EXPECT_FALSE(w->state(4).arc_requested);
}

TEST(RobotIoWelder, WithoutReadbackTheRequestIsTheState) {
  const cfg::CellConfig cell = io_cell("    arc_on_output: 1\n");
  FakeIoRobot robot;
  robot.readback = false;
  hal::WallClock clock;
  std::string err;
  auto w = hal::make_robot_io_welder(cell, robot, clock, err);
  ASSERT_NE(w, nullptr);
  ASSERT_TRUE(w->connect());
  EXPECT_EQ(w->state(0).arc, hal::ArcState::off);
  ASSERT_EQ(w->arc_on(0), hal::WelderCommandStatus::ok);
  EXPECT_EQ(w->state(0).arc, hal::ArcState::on);
}

TEST(RobotIoWelder, RefusedWithoutDigitalIoOrAnOutputThatDoesNotExist) {
  FakeIoRobot robot;
  robot.with_io = false;
  hal::WallClock clock;
  std::string err;
  EXPECT_EQ(hal::make_robot_io_welder(io_cell("    arc_on_output: 1\n"), robot, clock, err), nullptr);
  EXPECT_NE(err.find("needs a robot backend with digital I/O"), std::string::npos) << err;

  FakeIoRobot r2;
  auto w = hal::make_robot_io_welder(io_cell("    arc_on_output: 9\n"), r2, clock, err);
  ASSERT_NE(w, nullptr);
  const hal::StartupStatus s = w->connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.message.find("digital output 9"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("no such I/O"), std::string::npos) << s.message;

  FakeIoRobot r3;
  r3.link_ = hal::RobotLink::disconnected;
  auto w3 = hal::make_robot_io_welder(io_cell("    arc_on_output: 1\n"), r3, clock, err);
  ASSERT_NE(w3, nullptr);
  EXPECT_FALSE(w3->connect());
}

TEST(BackendFactory, SimulatedAndRealDevicesDoNotMix) {
  hal::WallClock clock;
  std::string err;
  // a simulated camera with a real welder
  auto r = cfg::parse_cell_config(
      replaced(kMinimalCell, "welder:\n  backend: sim\n",
               "welder:\n  backend: robot_io\n  robot_io:\n    arc_on_output: 1\n"),
      "mix.yaml");
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(hal::create_backends(*r.config, clock, err));
  EXPECT_NE(err.find("use welder.backend 'sim'"), std::string::npos) << err;
}

}  // namespace
