// The tcp robot backend against a fake controller on 127.0.0.1 (fake_controller.hpp), both
// dialects: streaming rate and units, the pose read back, stop, digital I/O, and the link
// under a peer that stalls, closes, refuses or sends garbage. Every wait is bounded.
#include "seamtrack/hal/backend_factories.hpp"
#include "seamtrack/hal/tcp_robot.hpp"

#include "fake_controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

namespace {

using seamtrack::Vec3;
using seamtrack::hal::CommandStatus;
using seamtrack::hal::IoStatus;
using seamtrack::hal::RobotLink;
using seamtrack::hal::RobotState;
using seamtrack::hal::TcpRobot;
using seamtrack::hal::TcpRobotSettings;
using seamtrack::hal::Twist;
using seamtrack::test::FakeController;
using seamtrack::test::steady_s;
using seamtrack::test::wait_for;
namespace config = seamtrack::config;

TcpRobotSettings settings_for(const FakeController& fake, config::TcpDialect d) {
  TcpRobotSettings s;
  s.dialect = d;
  s.host = "127.0.0.1";
  s.port = fake.port();
  s.state_port = fake.port();
  s.cycle_s = 0.01;
  s.state_timeout_s = 0.15;
  s.connect_timeout_s = 3.0;
  s.reconnect_min_s = 0.05;
  s.reconnect_max_s = 0.2;
  s.send_timeout_s = 0.05;
  s.watchdog_s = 0.1;
  s.max_bad_messages = 3;
  s.max_linear_speed_mm_s = 200;
  s.max_angular_speed_rad_s = 1;
  s.max_linear_accel_mm_s2 = 800;
  return s;
}

Twist twist(double vx, double vy, double vz, double wz = 0) {
  Twist t;
  t.linear_mm_s = Vec3(vx, vy, vz);
  t.angular_rad_s = Vec3(0, 0, wz);
  return t;
}

std::vector<std::string> lines_starting(const FakeController& f, const std::string& prefix) {
  std::vector<std::string> out;
  for (const auto& l : f.lines())
    if (l.text.rfind(prefix, 0) == 0) out.push_back(l.text);
  return out;
}

class TcpRobotBoth : public ::testing::TestWithParam<config::TcpDialect> {
 protected:
  FakeController::Dialect fake_dialect() const {
    return GetParam() == config::TcpDialect::ur ? FakeController::Dialect::ur : FakeController::Dialect::generic;
  }
  bool ur() const { return GetParam() == config::TcpDialect::ur; }
  seamtrack::hal::WallClock clock;
};

INSTANTIATE_TEST_SUITE_P(Dialects, TcpRobotBoth,
                         ::testing::Values(config::TcpDialect::ur, config::TcpDialect::generic),
                         [](const auto& param_info) { return std::string(config::to_string(param_info.param)); });

TEST_P(TcpRobotBoth, ConnectsAndReadsThePoseInMillimetres) {
  FakeController fake(fake_dialect());
  fake.set_pose_mm(Vec3(412.5, -100.25, 300), Vec3(0, 3.0, 0));
  TcpRobot robot(settings_for(fake, GetParam()), clock);
  RobotState s;
  EXPECT_FALSE(robot.latest_state(s));
  EXPECT_EQ(robot.send_twist(twist(1, 0, 0), 0), CommandStatus::link_down);
  const double t0 = clock.now_s();
  const auto st = robot.connect();
  ASSERT_TRUE(st.ok) << st.message;
  EXPECT_NE(robot.link(), RobotLink::disconnected);
  ASSERT_TRUE(robot.latest_state(s));
  EXPECT_NE(s.link, RobotLink::disconnected);
  EXPECT_GE(s.t_s, t0);
  EXPECT_LE(s.t_s, clock.now_s());
  EXPECT_NEAR(s.base_T_tool.translation().x(), 412.5, 1e-9);
  EXPECT_NEAR(s.base_T_tool.translation().y(), -100.25, 1e-9);
  EXPECT_NEAR(s.base_T_tool.translation().z(), 300, 1e-9);
  EXPECT_NEAR(Eigen::AngleAxisd(s.base_T_tool.linear()).angle(), 3.0, 1e-9);
  const std::uint64_t seq = s.sequence;
  ASSERT_TRUE(wait_for([&] { return robot.latest_state(s) && s.sequence > seq + 3; }, 3.0));
  EXPECT_STREQ(robot.last_error(), "");
}

TEST_P(TcpRobotBoth, TwistArrivesInDeviceUnitsAtTheConfiguredRate) {
  FakeController fake(fake_dialect());
  TcpRobot robot(settings_for(fake, GetParam()), clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  fake.clear_lines();
  // The motion thread commands every 2 ms for 300 ms; the backend sends the newest command
  // once per cycle (10 ms).
  const double t0 = steady_s();
  while (steady_s() - t0 < 0.3) {
    ASSERT_EQ(robot.send_twist(twist(10, -20, 5, 0.25), clock.now_s()), CommandStatus::ok);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const double elapsed = steady_s() - t0;
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  const auto cmds = lines_starting(fake, ur() ? "speedl(" : "V ");
  // Never more than one per cycle; about one per cycle (fewer only on a loaded machine).
  EXPECT_LE(static_cast<double>(cmds.size()), elapsed / 0.01 + 2);
  EXPECT_GE(cmds.size(), 10U);
  ASSERT_FALSE(cmds.empty());
  if (ur()) {
    EXPECT_EQ(cmds.back(), "speedl([0.01,-0.02,0.005,0,0,0.25],0.8,0.1)");
  } else {
    // Sequence numbers grow by one per line that carries one (V, S, H).
    std::uint32_t prev = 0;
    for (const auto& l : fake.lines()) {
      if ((l.text[0] != 'V' && l.text[0] != 'S' && l.text[0] != 'H') || l.text[1] != ' ') continue;
      const auto sq = static_cast<std::uint32_t>(std::stoul(l.text.substr(2)));
      if (prev != 0) {
        EXPECT_EQ(sq, prev + 1) << l.text;
      }
      prev = sq;
    }
    EXPECT_EQ(cmds.back().substr(cmds.back().find(' ', 2)), " 10 -20 5 0 0 0.25");
  }
  EXPECT_GE(robot.stats().commands_sent, cmds.size());
  // Nothing new is commanded: no more velocity lines (the controller's watchdog stops it).
  const std::size_t before = lines_starting(fake, ur() ? "speedl(" : "V ").size();
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  EXPECT_EQ(lines_starting(fake, ur() ? "speedl(" : "V ").size(), before);
  if (!ur()) {
    EXPECT_GE(lines_starting(fake, "H ").size(), 1U);  // heartbeats instead
  }
}

TEST_P(TcpRobotBoth, StopSendsZeroThenTheStop) {
  FakeController fake(fake_dialect());
  TcpRobot robot(settings_for(fake, GetParam()), clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  ASSERT_EQ(robot.send_twist(twist(57.125, 0, 0), clock.now_s()), CommandStatus::ok);
  ASSERT_TRUE(wait_for([&] { return !lines_starting(fake, ur() ? "speedl(" : "V ").empty(); }, 3.0));
  fake.clear_lines();
  const double t0 = steady_s();
  ASSERT_EQ(robot.stop(clock.now_s()), CommandStatus::ok);
  ASSERT_TRUE(wait_for([&] { return fake.lines().size() >= 2; }, 3.0));
  const auto l = fake.lines();
  EXPECT_LT(l[1].t_s - t0, 0.25);  // at once (woken), not only at the next cycle
  if (ur()) {
    EXPECT_EQ(l[0].text, "speedl([0,0,0,0,0,0],0.8,0.1)");
    EXPECT_EQ(l[1].text, "stopl(0.8)");
  } else {
    EXPECT_EQ(l[0].text.substr(0, 2), "V ");
    EXPECT_EQ(l[0].text.substr(l[0].text.find(' ', 2)), " 0 0 0 0 0 0");
    EXPECT_EQ(l[1].text.substr(0, 2), "S ");
    EXPECT_EQ(std::stoul(l[1].text.substr(2)), std::stoul(l[0].text.substr(2)) + 1);
  }
  // The twist queued before the stop is not sent after it.
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  for (const auto& x : fake.lines()) EXPECT_EQ(x.text.find(ur() ? "0.057125" : " 57.125 "), std::string::npos) << x.text;
}

TEST_P(TcpRobotBoth, DigitalIoRoundTrip) {
  FakeController fake(fake_dialect());
  fake.inputs.store(0b1010);
  TcpRobot robot(settings_for(fake, GetParam()), clock);
  seamtrack::hal::DigitalIo* io = robot.digital_io();
  ASSERT_NE(io, nullptr);
  bool v = false;
  EXPECT_FALSE(io->digital_in(1, v));  // unknown before the first state
  EXPECT_EQ(io->set_digital_out(2, true, 0), IoStatus::link_down);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  ASSERT_TRUE(io->digital_in(1, v));
  EXPECT_TRUE(v);
  ASSERT_TRUE(io->digital_in(2, v));
  EXPECT_FALSE(v);
  EXPECT_EQ(io->set_digital_out(ur() ? 8 : 64, true, 0), IoStatus::no_such_io);
  EXPECT_EQ(io->set_digital_out(-1, true, 0), IoStatus::no_such_io);
  ASSERT_EQ(io->set_digital_out(2, true, clock.now_s()), IoStatus::ok);
  ASSERT_EQ(io->set_digital_out(2, true, clock.now_s()), IoStatus::ok);  // idempotent
  ASSERT_TRUE(wait_for([&] { return io->digital_out(2, v) && v; }, 3.0));
  EXPECT_EQ(fake.outputs(), 0b100U);
  ASSERT_EQ(io->set_digital_out(2, false, clock.now_s()), IoStatus::ok);
  ASSERT_TRUE(wait_for([&] { return io->digital_out(2, v) && !v; }, 3.0));
  const auto outs = lines_starting(fake, ur() ? "  set_standard_digital_out(2" : "O 2 ");
  ASSERT_GE(outs.size(), 2U);
  EXPECT_EQ(outs.back(), ur() ? "  set_standard_digital_out(2,False)" : "O 2 0");
  if (ur()) {
    EXPECT_GE(lines_starting(fake, "sec seamtrack_io():").size(), 2U);
  }
  // Through the robot_io welder.
  config::CellConfig cell;
  cell.robot.backend = config::RobotBackend::tcp;
  cell.welder.robot_io = config::RobotIoWelderConfig{3, 1};
  std::string err;
  auto welder = seamtrack::hal::make_robot_io_welder(cell, robot, clock, err);
  ASSERT_NE(welder, nullptr) << err;
  ASSERT_TRUE(welder->connect().ok);
  EXPECT_EQ(welder->state(0).arc, seamtrack::hal::ArcState::fault);  // input 1 is set: a welder fault
  fake.inputs.store(0);
  ASSERT_EQ(welder->arc_on(clock.now_s()), seamtrack::hal::WelderCommandStatus::ok);
  ASSERT_TRUE(wait_for([&] { return welder->state(0).arc == seamtrack::hal::ArcState::on; }, 3.0));
  ASSERT_EQ(welder->arc_off(clock.now_s()), seamtrack::hal::WelderCommandStatus::ok);
  ASSERT_TRUE(wait_for([&] { return welder->state(0).arc == seamtrack::hal::ArcState::off; }, 3.0));
}

TEST_P(TcpRobotBoth, StalledPeerMakesTheLinkAnErrorWithinTheTimeout) {
  FakeController fake(fake_dialect());
  TcpRobot robot(settings_for(fake, GetParam()), clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  const double t0 = steady_s();
  fake.stall.store(true);
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::error; }, 3.0));
  const double dt = steady_s() - t0;
  EXPECT_LT(dt, 0.15 + 0.3);  // robot.state_timeout_ms 150, plus the last state's age and slack
  RobotState s;
  ASSERT_TRUE(robot.latest_state(s));
  EXPECT_EQ(s.link, RobotLink::error);
  ASSERT_TRUE(wait_for([&] { return std::string(robot.last_error()).find("no valid state") != std::string::npos; },
                       0.5))
      << robot.last_error();
  // The states come back: connected again, the error cleared.
  fake.stall.store(false);
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::connected; }, 3.0)) << robot.last_error();
  EXPECT_EQ(robot.stats().sessions, 1U);
}

TEST_P(TcpRobotBoth, StallLongerThanTheConnectTimeoutReconnects) {
  FakeController fake(fake_dialect());
  auto st = settings_for(fake, GetParam());
  st.connect_timeout_s = 0.4;
  TcpRobot robot(st, clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  fake.stall.store(true);
  ASSERT_TRUE(wait_for([&] { return fake.accepts() >= 2; }, 4.0));
  fake.stall.store(false);
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::connected; }, 4.0)) << robot.last_error();
  EXPECT_GE(robot.stats().sessions, 2U);
}

TEST_P(TcpRobotBoth, PeerCloseDisconnectsThenReconnectsWithBackOff) {
  FakeController fake(fake_dialect());
  TcpRobot robot(settings_for(fake, GetParam()), clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  fake.refuse.store(true);  // the next attempts are accepted and closed at once
  fake.close_now.store(true);
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::disconnected; }, 3.0)) << to_string(robot.link());
  EXPECT_NE(std::string(robot.last_error()).find("closed the connection"), std::string::npos) << robot.last_error();
  EXPECT_EQ(robot.send_twist(twist(1, 0, 0), clock.now_s()), CommandStatus::link_down);
  EXPECT_EQ(robot.stop(clock.now_s()), CommandStatus::link_down);
  // Back-off: 50 (after a session that worked), 100, 200, 200 ms ... between attempts (reconnect_min 50, max 200).
  ASSERT_TRUE(wait_for([&] { return fake.accepts() >= 5; }, 4.0));
  const auto t = fake.accept_times();
  ASSERT_GE(t.size(), 5U);
  EXPECT_GE(t[1] - t[0], 0.045);
  EXPECT_GE(t[2] - t[1], 0.095);
  EXPECT_GE(t[3] - t[2], 0.19);
  EXPECT_GE(t[4] - t[3], 0.19);
  EXPECT_LT(t[4] - t[3], 1.0);  // capped at reconnect_max (200 ms), plus slack
  fake.refuse.store(false);
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::connected; }, 3.0)) << robot.last_error();
  EXPECT_EQ(robot.send_twist(twist(1, 0, 0), clock.now_s()), CommandStatus::ok);
  EXPECT_STREQ(robot.last_error(), "");
}

TEST_P(TcpRobotBoth, GarbageIsCountedAndDroppedThenAnErrorWhenRepeated) {
  FakeController fake(fake_dialect());
  TcpRobot robot(settings_for(fake, GetParam()), clock);  // max_bad_messages 3
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  // Two bad messages between good ones: dropped, counted, the link stays up.
  fake.garbage_burst.store(2);
  ASSERT_TRUE(wait_for([&] { return robot.stats().garbage >= 2; }, 3.0));
  EXPECT_EQ(fake.accepts(), 1);
  EXPECT_NE(std::string(robot.last_error()).find("dropped"), std::string::npos) << robot.last_error();
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::connected; }, 3.0));
  // Three in a row: the link is an error, the connection is dropped and made again.
  const auto g0 = robot.stats().garbage;
  fake.garbage_burst.store(3);
  ASSERT_TRUE(wait_for([&] { return robot.stats().garbage >= g0 + 3; }, 3.0));
  ASSERT_TRUE(wait_for([&] { return fake.accepts() >= 2; }, 3.0));
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::connected; }, 3.0)) << robot.last_error();
}

TEST_P(TcpRobotBoth, PosesOutsideTheWorkspaceOrNotFiniteAreRejected) {
  FakeController fake(fake_dialect());
  TcpRobot robot(settings_for(fake, GetParam()), clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  fake.outside_workspace.store(true);
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::error; }, 3.0));
  RobotState s;
  ASSERT_TRUE(robot.latest_state(s));
  EXPECT_LT(s.base_T_tool.translation().x(), 3000);  // the last valid one
  EXPECT_GE(robot.stats().garbage, 1U);
  fake.outside_workspace.store(false);
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::connected; }, 4.0));
  const auto g0 = robot.stats().garbage;
  fake.nan_pose.store(true);
  ASSERT_TRUE(wait_for([&] { return robot.stats().garbage >= g0 + 1; }, 3.0));
  ASSERT_TRUE(robot.latest_state(s));
  EXPECT_TRUE(s.base_T_tool.matrix().allFinite());
  fake.nan_pose.store(false);
}

TEST_P(TcpRobotBoth, ControllerNotReadyIsALinkError) {
  FakeController fake(fake_dialect());
  TcpRobot robot(settings_for(fake, GetParam()), clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  fake.halted.store(true);
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::error; }, 3.0));
  EXPECT_NE(std::string(robot.last_error()).find(ur() ? "not ready" : "HALT"), std::string::npos) << robot.last_error();
  fake.halted.store(false);
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::connected; }, 3.0));
}

TEST_P(TcpRobotBoth, RejectsTwistsThatAreNotFiniteOrTooFast) {
  FakeController fake(fake_dialect());
  TcpRobot robot(settings_for(fake, GetParam()), clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  EXPECT_EQ(robot.send_twist(twist(std::nan(""), 0, 0), 0), CommandStatus::rejected);
  EXPECT_EQ(robot.send_twist(twist(0, 0, 0, std::numeric_limits<double>::infinity()), 0), CommandStatus::rejected);
  EXPECT_EQ(robot.send_twist(twist(150, 150, 0), 0), CommandStatus::rejected);  // 212 mm/s > 200
  EXPECT_EQ(robot.send_twist(twist(0, 0, 0, 1.5), 0), CommandStatus::rejected);  // 1.5 rad/s > 1
  EXPECT_NE(std::string(robot.last_error()).find("rejected"), std::string::npos);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  EXPECT_TRUE(lines_starting(fake, ur() ? "speedl(" : "V ").empty());
  EXPECT_EQ(robot.send_twist(twist(100, 100, 0), 0), CommandStatus::ok);
}

TEST_P(TcpRobotBoth, NoControllerFailsConnectNamingTheAddress) {
  int port = 0;
  {
    FakeController gone(fake_dialect());
    port = gone.port();
  }  // closed: connection refused
  FakeController other(fake_dialect());
  auto st = settings_for(other, GetParam());
  st.port = st.state_port = port;
  st.connect_timeout_s = 0.2;
  TcpRobot robot(st, clock);
  const double t0 = steady_s();
  const auto r = robot.connect();
  EXPECT_FALSE(r.ok);
  EXPECT_LT(steady_s() - t0, 2.0);  // connect_timeout 200 ms, plus stopping the thread
  EXPECT_NE(r.message.find("robot.tcp"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("127.0.0.1:" + std::to_string(port)), std::string::npos) << r.message;
  EXPECT_EQ(robot.link(), RobotLink::disconnected);
}

TEST_P(TcpRobotBoth, TwoThreadsAtOnce) {
  FakeController fake(fake_dialect());
  TcpRobot robot(settings_for(fake, GetParam()), clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  std::atomic<bool> done{false};
  std::atomic<int> bad{0};
  std::thread motion([&] {
    RobotState s;
    while (!done.load()) {
      if (robot.latest_state(s) && !s.base_T_tool.matrix().allFinite()) bad.fetch_add(1);
      robot.send_twist(twist(1, 2, 3), clock.now_s());
    }
  });
  std::thread supervisor([&] {
    RobotState s;
    int i = 0;
    while (!done.load()) {
      robot.latest_state(s);
      (void)robot.link();
      (void)robot.last_error();
      if (++i % 1000 == 0) robot.stop(clock.now_s());
      if (i % 500 == 0) robot.digital_io()->set_digital_out(1, (i / 500) % 2 == 0, clock.now_s());
      std::this_thread::yield();
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  done.store(true);
  motion.join();
  supervisor.join();
  EXPECT_EQ(bad.load(), 0);
  EXPECT_FALSE(lines_starting(fake, ur() ? "speedl(" : "V ").empty());
  EXPECT_TRUE(wait_for([&] { return robot.link() == RobotLink::connected; }, 3.0));
}

// ---- generic only ----

TEST(TcpRobotGeneric, HelloVersionMismatchFailsConnect) {
  seamtrack::hal::WallClock clock;
  FakeController fake(FakeController::Dialect::generic);
  fake.hello_version.store(2);
  auto st = settings_for(fake, config::TcpDialect::generic);
  st.connect_timeout_s = 0.3;
  TcpRobot robot(st, clock);
  const auto r = robot.connect();
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("version 2"), std::string::npos) << r.message;
  const auto hello = lines_starting(fake, "HELLO ");
  ASSERT_FALSE(hello.empty());
  EXPECT_EQ(hello[0], "HELLO seamtrack 1");
}

// ---- ur only ----

TEST(TcpRobotUr, SeparateCommandAndStatePorts) {
  seamtrack::hal::WallClock clock;
  FakeController commands(FakeController::Dialect::ur, /*stream_state=*/false);
  FakeController states(FakeController::Dialect::ur);
  states.set_pose_mm(Vec3(-250, 500, 120), Vec3(0.5, 0, 0));
  auto st = settings_for(commands, config::TcpDialect::ur);
  st.state_port = states.port();
  TcpRobot robot(st, clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  RobotState s;
  ASSERT_TRUE(robot.latest_state(s));
  EXPECT_NEAR(s.base_T_tool.translation().y(), 500, 1e-9);
  ASSERT_EQ(robot.send_twist(twist(0, 0, -2), clock.now_s()), CommandStatus::ok);
  ASSERT_TRUE(wait_for([&] { return !lines_starting(commands, "speedl(").empty(); }, 3.0));
  EXPECT_EQ(lines_starting(commands, "speedl(")[0], "speedl([0,0,-0.002,0,0,0],0.8,0.1)");
  EXPECT_TRUE(lines_starting(states, "speedl(").empty());
  // The command connection closing ends the session too.
  commands.close_now.store(true);
  ASSERT_TRUE(wait_for([&] { return commands.accepts() >= 2; }, 4.0));
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::connected; }, 3.0));
}

TEST(TcpRobotUr, OutOfStepStreamDropsTheConnection) {
  // A size field outside 1060 … 4096: the stream cannot be resynchronised, so the link is an
  // error and the connection is made again.
  seamtrack::hal::WallClock clock;
  FakeController fake(FakeController::Dialect::ur);
  TcpRobot robot(settings_for(fake, config::TcpDialect::ur), clock);
  {
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
  }
  fake.bad_frame.store(true);
  ASSERT_TRUE(wait_for([&] { return fake.accepts() >= 2; }, 3.0));
  EXPECT_GE(robot.stats().garbage, 1U);
  ASSERT_TRUE(wait_for([&] { return robot.link() == RobotLink::connected; }, 3.0)) << robot.last_error();
}

// ---- the factory and the config ----

std::string example_config_text() {
  std::ifstream in(std::string(SEAMTRACK_SOURCE_DIR) + "/config/example-aravis-tcp.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(TcpRobotFactory, MakesARobotFromTheConfig) {
  FakeController fake(FakeController::Dialect::ur);
  std::string text = example_config_text();
  ASSERT_FALSE(text.empty());
  const std::string from = "    host: 192.168.0.10\n    port: 49152\n    cycle_ms: 4\n";
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, from.size(),
               "    host: 127.0.0.1\n    port: " + std::to_string(fake.port()) +
                   "\n    cycle_ms: 8\n    dialect: ur\n    watchdog_ms: 80\n    connect_timeout_ms: 1000\n"
                   "    reconnect_min_ms: 20\n    reconnect_max_ms: 500\n    send_timeout_ms: 15\n"
                   "    max_bad_messages: 4\n");
  const auto loaded = config::parse_cell_config(text, "tcp.yaml");
  ASSERT_TRUE(loaded.ok()) << (loaded.errors.empty() ? "" : loaded.errors[0].to_string());
  const config::CellConfig& cell = *loaded.config;
  ASSERT_TRUE(cell.robot.tcp);
  EXPECT_EQ(cell.robot.tcp->dialect, config::TcpDialect::ur);
  EXPECT_FALSE(cell.robot.tcp->state_port);
  EXPECT_DOUBLE_EQ(cell.robot.tcp->watchdog_s, 0.08);
  seamtrack::hal::WallClock clock;
  std::string err;
  auto robot = seamtrack::hal::make_tcp_robot(cell, clock, err);
  ASSERT_NE(robot, nullptr) << err;
  auto* tcp = dynamic_cast<TcpRobot*>(robot.get());
  ASSERT_NE(tcp, nullptr);
  EXPECT_EQ(tcp->settings().state_port, fake.port());
  EXPECT_DOUBLE_EQ(tcp->settings().send_timeout_s, 0.015);
  EXPECT_EQ(tcp->settings().max_bad_messages, 4);
  EXPECT_DOUBLE_EQ(tcp->settings().state_timeout_s, 0.012);
  const auto st = robot->connect();
  ASSERT_TRUE(st.ok) << st.message;
  EXPECT_NE(robot->digital_io(), nullptr);
  ASSERT_EQ(robot->send_twist(twist(1, 0, 0), clock.now_s()), CommandStatus::ok);
  ASSERT_TRUE(wait_for([&] { return !lines_starting(fake, "speedl(").empty(); }, 3.0));
  EXPECT_EQ(lines_starting(fake, "speedl(")[0], "speedl([0.001,0,0,0,0,0],0.8,0.08)");
}

TEST(TcpRobotFactory, ConfigErrorsNameTheKey) {
  std::string text = example_config_text();
  const std::string from = "    cycle_ms: 4\n";
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, from.size(), "    cycle_ms: 4\n    dialect: abb\n    reconnect_min_ms: 500\n    reconnect_max_ms: 100\n");
  const auto loaded = config::parse_cell_config(text, "tcp.yaml");
  ASSERT_FALSE(loaded.ok());
  std::string all;
  for (const auto& e : loaded.errors) all += e.to_string() + "\n";
  EXPECT_NE(all.find("robot.tcp.dialect"), std::string::npos) << all;
  EXPECT_NE(all.find("robot.tcp.reconnect_max_ms"), std::string::npos) << all;
  // Without robot.tcp the factory says so.
  config::CellConfig cell;
  seamtrack::hal::WallClock clock;
  std::string err;
  EXPECT_EQ(seamtrack::hal::make_tcp_robot(cell, clock, err), nullptr);
  EXPECT_NE(err.find("robot.tcp"), std::string::npos);
}

}  // namespace
