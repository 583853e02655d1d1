// The modbus robot against a real Modbus/TCP server we did not write: pymodbus, playing the
// robot (fake_plc.py integrates the setpoints into the pose) and the cell PLC.
#include "modbus_test_support.hpp"

#include "seamtrack/hal/backend_factories.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

namespace seamtrack {
namespace {

using hal::CommandStatus;
using hal::RobotLink;
using test::Client;
using test::FakePlc;
using test::wait_for;

struct Rig {
  std::unique_ptr<FakePlc> plc;
  hal::WallClock clock;
  std::unique_ptr<hal::Robot> robot;
  std::string error;
};

/// Server + robot, connected (fails the test otherwise).
void start(Rig& rig, const std::vector<std::string>& plc_args, const std::string& robot_extra = "") {
  rig.plc = std::make_unique<FakePlc>(plc_args);
  ASSERT_TRUE(rig.plc->ok()) << "fake_plc.py did not start (/usr/bin/python3 with pymodbus)";
  const config::CellConfig cell = test::modbus_cell(rig.plc->port(), robot_extra);
  rig.robot = hal::make_modbus_robot(cell, rig.clock, rig.error);
  ASSERT_NE(rig.robot, nullptr) << rig.error;
  const hal::StartupStatus s = rig.robot->connect();
  ASSERT_TRUE(s.ok) << s.message;
}

hal::Twist twist(Vec3 v, Vec3 w = Vec3::Zero()) {
  hal::Twist t;
  t.linear_mm_s = v;
  t.angular_rad_s = w;
  return t;
}

// Exact float32 values: 10 = 0x41200000, -20 = 0xC1A00000, 5 = 0x40A00000,
// 0.25 = 0x3E800000, -0.5 = 0xBF000000.
struct OrderCase {
  const char* name;
  bool low_first;
};
class ModbusRobotWordOrder : public ::testing::TestWithParam<OrderCase> {};

TEST_P(ModbusRobotWordOrder, SetpointsLandInTheRightRegistersAndThePoseIsReadBack) {
  const bool low = GetParam().low_first;
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {"--word-order", low ? "low_first" : "high_first", "--pose0", "500,-40,300,0,0,0"},
                                low ? "    word_order: low_first\n" : ""));
  hal::RobotState st;
  ASSERT_GE(wait_for([&] { return rig.robot->latest_state(st); }, 1.0), 0);
  EXPECT_EQ(st.link, RobotLink::connected);
  EXPECT_NEAR((st.base_T_tool.translation() - Vec3(500, -40, 300)).norm(), 0, 1e-3);
  EXPECT_TRUE(st.base_T_tool.linear().isApprox(Mat3::Identity(), 1e-6));

  Client c(rig.plc->port());
  ASSERT_TRUE(c.ok());
  const double t0 = rig.clock.now_s();
  ASSERT_EQ(rig.robot->send_twist(twist(Vec3(10, -20, 5), Vec3(0.25, 0, -0.5)), t0), CommandStatus::ok);
  std::vector<std::uint16_t> r;
  ASSERT_GE(wait_for([&] { r = c.regs(0, 12); return r.size() == 12 && (r[0] != 0 || r[1] != 0); }, 1.0), 0);
  const std::uint16_t hi_first[12] = {0x4120, 0, 0xC1A0, 0, 0x40A0, 0, 0x3E80, 0, 0, 0, 0xBF00, 0};
  for (int i = 0; i < 12; ++i) {
    const int j = low ? (i ^ 1) : i;  // low_first: the two registers of each value swapped
    EXPECT_EQ(r[static_cast<std::size_t>(i)], hi_first[j]) << "register " << i;
  }
  // The fake robot integrates the setpoints (decoded in its own Python): the pose moves.
  for (int k = 0; k < 25; ++k) {  // keep the command fresh for 200 ms
    rig.robot->send_twist(twist(Vec3(10, -20, 5), Vec3(0.25, 0, -0.5)), rig.clock.now_s());
    std::this_thread::sleep_for(std::chrono::milliseconds(8));
  }
  ASSERT_EQ(rig.robot->stop(rig.clock.now_s()), CommandStatus::ok);
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  ASSERT_TRUE(rig.robot->latest_state(st));
  const Vec3 d = st.base_T_tool.translation() - Vec3(500, -40, 300);
  EXPECT_GT(d.x(), 1.0);
  EXPECT_LT(d.y(), -2.0);
  EXPECT_GT(d.z(), 0.5);
  EXPECT_NEAR(d.y() / d.x(), -2.0, 0.05);  // along the commanded direction
  EXPECT_NEAR(d.z() / d.x(), 0.5, 0.05);
  const Vec3 rpy = rpy_from_rotation(st.base_T_tool.linear());
  EXPECT_GT(rpy.x(), 0.01);   // +wx
  EXPECT_LT(rpy.z(), -0.02);  // -wz
  EXPECT_STREQ(rig.robot->last_error(), "");
}

INSTANTIATE_TEST_SUITE_P(BothOrders, ModbusRobotWordOrder,
                         ::testing::Values(OrderCase{"high_first", false}, OrderCase{"low_first", true}),
                         [](const auto& p) { return std::string(p.param.name); });

TEST(ModbusRobot, Int16WithScaleAndByteSwap) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig,
                                {"--type", "int16", "--byte-swap", "--linear-scale", "10", "--angular-scale", "1000",
                                 "--pose0", "123.4,-5,60,0,0,0.5"},
                                "    value_type: int16\n    byte_swap: true\n    linear_scale: 10\n"
                                "    angular_scale: 1000\n    heartbeat_register: 6\n"));
  hal::RobotState st;
  ASSERT_GE(wait_for([&] { return rig.robot->latest_state(st); }, 1.0), 0);
  EXPECT_NEAR((st.base_T_tool.translation() - Vec3(123.4, -5, 60)).norm(), 0, 1e-9);
  EXPECT_NEAR(rpy_from_rotation(st.base_T_tool.linear()).z(), 0.5, 1e-9);
  Client c(rig.plc->port());
  ASSERT_EQ(rig.robot->send_twist(twist(Vec3(-1.5, 0, 0)), rig.clock.now_s()), CommandStatus::ok);
  std::vector<std::uint16_t> r;
  ASSERT_GE(wait_for([&] { r = c.regs(0, 7); return r.size() == 7 && r[0] != 0; }, 1.0), 0);
  EXPECT_EQ(r[0], 0xF1FF);  // -15 = 0xFFF1, bytes swapped
  // Setpoints and heartbeat in one block (heartbeat_register right after them).
  const auto hb0 = r[6];
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_NE(c.regs(6, 1).at(0), hb0);
}

TEST(ModbusRobot, HeartbeatAdvancesEveryCycle) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {}));
  Client c(rig.plc->port());
  ASSERT_TRUE(c.ok());
  const auto a = c.regs(12, 1);
  const double t0 = test::mono_s();
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  const auto b = c.regs(12, 1);
  const double dt = test::mono_s() - t0;
  ASSERT_EQ(a.size(), 1u);
  ASSERT_EQ(b.size(), 1u);
  const int advanced = (b[0] - a[0] + 65536) % 65536;
  std::printf("heartbeat: +%d in %.0f ms (cycle 8 ms)\n", advanced, dt * 1e3);
  EXPECT_GE(advanced, static_cast<int>(dt / 0.008 * 0.5));  // at least half the nominal rate
  EXPECT_LE(advanced, static_cast<int>(dt / 0.008 * 1.1) + 2);
}

TEST(ModbusRobot, EnableCoilOffMeansNoMotionAndAClearStatus) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {"--enable-coil", "5", "--enabled", "0"}, "    enable_coil: 5\n"));
  Client c(rig.plc->port());
  hal::RobotState st0, st;
  ASSERT_GE(wait_for([&] { return rig.robot->latest_state(st0); }, 1.0), 0);
  for (int k = 0; k < 20; ++k) {
    EXPECT_EQ(rig.robot->send_twist(twist(Vec3(20, 0, 0)), rig.clock.now_s()), CommandStatus::rejected);
    std::this_thread::sleep_for(std::chrono::milliseconds(8));
  }
  EXPECT_NE(std::strstr(rig.robot->last_error(), "not enabled"), nullptr) << rig.robot->last_error();
  EXPECT_NE(std::strstr(rig.robot->last_error(), "enable coil 5"), nullptr) << rig.robot->last_error();
  EXPECT_EQ(rig.robot->link(), RobotLink::connected);  // the link is fine, the robot may not move
  for (std::uint16_t v : c.regs(0, 12)) EXPECT_EQ(v, 0);
  ASSERT_TRUE(rig.robot->latest_state(st));
  EXPECT_EQ(st.base_T_tool.translation(), st0.base_T_tool.translation());
  EXPECT_GT(st.sequence, st0.sequence);  // the pose is still read back
  EXPECT_EQ(rig.robot->send_twist(twist(Vec3::Zero()), rig.clock.now_s()), CommandStatus::ok);  // zero is fine
  // The PLC enables the robot: motion.
  ASSERT_TRUE(c.write_coil(5, true));
  ASSERT_GE(wait_for([&] { return rig.robot->send_twist(twist(Vec3(20, 0, 0)), rig.clock.now_s()) == CommandStatus::ok; },
                     0.5), 0);
  ASSERT_GE(wait_for([&] {
              rig.robot->send_twist(twist(Vec3(20, 0, 0)), rig.clock.now_s());
              return rig.robot->latest_state(st) && st.base_T_tool.translation().x() > st0.base_T_tool.translation().x() + 1;
            }, 1.0), 0);
  // ... and disables it again mid-motion: zero setpoints from the backend itself.
  ASSERT_TRUE(c.write_coil(5, false));
  ASSERT_GE(wait_for([&] {
              rig.robot->send_twist(twist(Vec3(20, 0, 0)), rig.clock.now_s());
              const auto r = c.regs(0, 2);
              return r.size() == 2 && r[0] == 0 && r[1] == 0;
            }, 0.5), 0);
}

TEST(ModbusRobot, FaultRegisterIsALinkErrorWithTheCode) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {"--fault", "120"}, "    fault_register: 120\n"));
  Client c(rig.plc->port());
  EXPECT_EQ(rig.robot->link(), RobotLink::connected);
  ASSERT_EQ(rig.robot->send_twist(twist(Vec3(5, 0, 0)), rig.clock.now_s()), CommandStatus::ok);
  ASSERT_TRUE(c.write_reg(120, 42));
  const double t = wait_for([&] { return rig.robot->link() == RobotLink::error; }, 1.0);
  ASSERT_GE(t, 0);
  std::printf("fault register -> link error in %.1f ms\n", t * 1e3);
  EXPECT_LT(t, 0.1);
  EXPECT_NE(std::strstr(rig.robot->last_error(), "code 42"), nullptr) << rig.robot->last_error();
  hal::RobotState st;
  ASSERT_TRUE(rig.robot->latest_state(st));
  EXPECT_EQ(st.link, RobotLink::error);
  EXPECT_EQ(rig.robot->send_twist(twist(Vec3(5, 0, 0)), rig.clock.now_s()), CommandStatus::rejected);
  ASSERT_GE(wait_for([&] { const auto r = c.regs(0, 2); return r.size() == 2 && r[0] == 0; }, 0.5), 0);
  // Cleared by the controller: connected again.
  ASSERT_TRUE(c.write_reg(120, 0));
  EXPECT_GE(wait_for([&] { return rig.robot->link() == RobotLink::connected; }, 1.0), 0);
}

TEST(ModbusRobot, ServerKilledIsLinkLossWithinTheTimeoutAndItReconnects) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {}, "    reconnect_min_ms: 50\n    reconnect_max_ms: 200\n"));
  const int port = rig.plc->port();
  ASSERT_EQ(rig.robot->link(), RobotLink::connected);
  const double t0 = test::mono_s();
  rig.plc->kill_now();
  const double t = wait_for([&] { return rig.robot->link() == RobotLink::disconnected; }, 1.0);
  ASSERT_GE(t, 0) << "link loss not detected";
  std::printf("server killed -> link disconnected in %.1f ms (link_timeout_ms 100)\n", (test::mono_s() - t0) * 1e3);
  EXPECT_LE(t, 0.100);
  hal::RobotState st;
  ASSERT_TRUE(rig.robot->latest_state(st));
  EXPECT_EQ(st.link, RobotLink::disconnected);
  EXPECT_EQ(rig.robot->send_twist(twist(Vec3(1, 0, 0)), rig.clock.now_s()), CommandStatus::link_down);
  EXPECT_NE(std::strstr(rig.robot->last_error(), "robot.modbus"), nullptr);
  std::printf("last_error: %s\n", rig.robot->last_error());
  // The server comes back on the same port: reconnected (back-off 50 … 200 ms).
  rig.plc = std::make_unique<FakePlc>(std::vector<std::string>{"--port", std::to_string(port)});
  ASSERT_TRUE(rig.plc->ok());
  const double tr = wait_for([&] { return rig.robot->link() == RobotLink::connected; }, 3.0);
  ASSERT_GE(tr, 0) << rig.robot->last_error();
  std::printf("server back -> connected in %.0f ms\n", tr * 1e3);
}

TEST(ModbusRobot, FrozenServerIsLinkLossWithinTheTimeout) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {}));
  ASSERT_EQ(rig.robot->link(), RobotLink::connected);
  rig.plc->pause();  // SIGSTOP: the socket stays open, no reply comes
  const double t = wait_for([&] { return rig.robot->link() == RobotLink::disconnected; }, 1.0);
  rig.plc->resume();
  ASSERT_GE(t, 0) << "link loss not detected";
  std::printf("server frozen -> link disconnected in %.1f ms (link_timeout_ms 100)\n", t * 1e3);
  // link_timeout_ms after the last answer, which is at most a cycle (8 ms) older than the
  // pause; plus scheduling slack on a loaded test machine.
  EXPECT_LE(t, 0.100 + 0.008 + 0.025);
  EXPECT_GE(wait_for([&] { return rig.robot->link() == RobotLink::connected; }, 3.0), 0) << rig.robot->last_error();
}

TEST(ModbusRobot, StopWritesZeroAtOnceOnItsOwnConnection) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {}));
  Client c(rig.plc->port());
  ASSERT_EQ(rig.robot->send_twist(twist(Vec3(30, 0, 0)), rig.clock.now_s()), CommandStatus::ok);
  ASSERT_GE(wait_for([&] { const auto r = c.regs(0, 2); return r.size() == 2 && r[0] != 0; }, 1.0), 0);
  ASSERT_EQ(rig.robot->stop(rig.clock.now_s()), CommandStatus::ok);
  const auto r = c.regs(0, 12);  // right after stop() returned
  ASSERT_EQ(r.size(), 12u);
  for (std::uint16_t v : r) EXPECT_EQ(v, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // and the I/O thread keeps it zero
  for (std::uint16_t v : c.regs(0, 12)) EXPECT_EQ(v, 0);
  // A later command moves again.
  ASSERT_EQ(rig.robot->send_twist(twist(Vec3(30, 0, 0)), rig.clock.now_s()), CommandStatus::ok);
  EXPECT_GE(wait_for([&] { const auto x = c.regs(0, 2); return x.size() == 2 && x[0] != 0; }, 1.0), 0);
}

TEST(ModbusRobot, CommandsNotRefreshedAreZeroedAfterTheLinkTimeout) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {}));
  Client c(rig.plc->port());
  ASSERT_EQ(rig.robot->send_twist(twist(Vec3(30, 0, 0)), rig.clock.now_s()), CommandStatus::ok);
  ASSERT_GE(wait_for([&] { const auto r = c.regs(0, 2); return r.size() == 2 && r[0] != 0; }, 1.0), 0);
  // The motion thread goes quiet: zero within link_timeout_ms (100) + a cycle.
  const double t = wait_for([&] { const auto r = c.regs(0, 2); return r.size() == 2 && r[0] == 0; }, 1.0);
  ASSERT_GE(t, 0);
  EXPECT_LT(t, 0.15);
}

TEST(ModbusRobot, RejectsNonFiniteAndTooFastTwists) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {}));
  EXPECT_EQ(rig.robot->send_twist(twist(Vec3(std::nan(""), 0, 0)), rig.clock.now_s()), CommandStatus::rejected);
  EXPECT_NE(std::strstr(rig.robot->last_error(), "not finite"), nullptr);
  EXPECT_EQ(rig.robot->send_twist(twist(Vec3(101, 0, 0)), rig.clock.now_s()), CommandStatus::rejected);  // max 100 mm/s
  EXPECT_EQ(rig.robot->send_twist(twist(Vec3(100, 0, 0)), rig.clock.now_s()), CommandStatus::ok);
}

TEST(ModbusRobot, PoseOutsideTheWorkspaceIsRejected) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {"--pose0", "3500,0,0,0,0,0", "--fault", "120"}));
  hal::RobotState st;
  EXPECT_FALSE(rig.robot->latest_state(st));  // never published
  EXPECT_EQ(rig.robot->link(), RobotLink::error);
  EXPECT_NE(std::strstr(rig.robot->last_error(), "[3500.0, 0.0, 0.0] mm is outside robot.workspace"), nullptr)
      << rig.robot->last_error();
  EXPECT_EQ(rig.robot->send_twist(twist(Vec3(1, 0, 0)), rig.clock.now_s()), CommandStatus::rejected);
  // Back inside (the fake robot moves when commanded; here the test moves the pose itself).
  Client c(rig.plc->port());
  ASSERT_TRUE(c.write_reg(120, 1));  // freeze the fake robot (robot fault) so it keeps our pose
  const std::uint16_t inside[12] = {0x44FA, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};  // x = 2000 mm
  ASSERT_TRUE(c.write_regs(100, inside, 12));  // one FC16: no half-written pose
  EXPECT_GE(wait_for([&] { return rig.robot->latest_state(st); }, 1.0), 0);
  EXPECT_NEAR(st.base_T_tool.translation().x(), 2000, 1e-9);
}

TEST(ModbusRobot, NonFinitePoseIsRejected) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, {"--fault", "120"}, "    fault_register: 120\n"));
  Client c(rig.plc->port());
  ASSERT_TRUE(c.write_reg(120, 1));  // a robot fault freezes the fake robot: the pose registers stay ours
  ASSERT_GE(wait_for([&] { return rig.robot->link() == RobotLink::error; }, 1.0), 0);
  ASSERT_TRUE(c.write_reg(100, 0x7FC0));  // x = NaN
  ASSERT_GE(wait_for([&] { return std::strstr(rig.robot->last_error(), "not finite") != nullptr; }, 1.0), 0)
      << rig.robot->last_error();
  hal::RobotState a, b;
  ASSERT_TRUE(rig.robot->latest_state(a));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(rig.robot->latest_state(b));
  EXPECT_EQ(a.sequence, b.sequence);  // nothing new published
  EXPECT_TRUE(b.base_T_tool.translation().allFinite());
}

TEST(ModbusRobot, ConnectFailuresSayWhatIsWrong) {
  hal::WallClock clock;
  std::string error;
  {
    FakePlc probe({});  // a port that was free a moment ago
    ASSERT_TRUE(probe.ok());
    const int port = probe.port();
    probe.kill_now();
    auto robot = hal::make_modbus_robot(test::modbus_cell(port), clock, error);
    ASSERT_NE(robot, nullptr);
    const hal::StartupStatus s = robot->connect();
    EXPECT_FALSE(s.ok);
    std::printf("%s\n", s.message.c_str());
    EXPECT_NE(s.message.find("robot.modbus: cannot connect to 127.0.0.1:" + std::to_string(port)), std::string::npos);
    EXPECT_NE(s.message.find("Connection refused"), std::string::npos);
  }
  {
    FakePlc plc({});
    ASSERT_TRUE(plc.ok());
    // The server has 2048 registers: 5000 is not one of them.
    auto robot = hal::make_modbus_robot(test::modbus_cell(plc.port(), "    pose_register: 5000\n"), clock, error);
    ASSERT_NE(robot, nullptr);
    const hal::StartupStatus s = robot->connect();
    EXPECT_FALSE(s.ok);
    std::printf("%s\n", s.message.c_str());
    EXPECT_NE(s.message.find("reading the pose (FC03, address 5000 … 5011)"), std::string::npos) << s.message;
    EXPECT_NE(s.message.find("Illegal data address"), std::string::npos) << s.message;
  }
}

}  // namespace
}  // namespace seamtrack
