// The simulated robot and welder: dynamics, limits, publishing and scripted faults.
#include "seamtrack/sim/sim_robot.hpp"
#include "seamtrack/sim/sim_welder.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace seamtrack;
using namespace seamtrack::sim;

namespace {

SimRobotParams params() {
  SimRobotParams p;
  p.lag_s = 0.05;
  p.dead_time_s = 0.01;
  p.state_rate_hz = 100;
  p.max_linear_speed_mm_s = 200;
  p.max_linear_accel_mm_s2 = 1e6;  // not the limiting factor unless a test says so
  p.max_angular_accel_rad_s2 = 1e6;
  return p;
}

// Streams a constant command every 4 ms (a 250 Hz motion loop) until t_end.
void stream(SimRobot& r, hal::ManualClock& clock, const hal::Twist& cmd, double t_end) {
  for (double t = clock.now_s(); t < t_end - 1e-9; t += 0.004) {
    clock.advance_to(t);
    ASSERT_EQ(r.send_twist(cmd, t), hal::CommandStatus::ok);
  }
  clock.advance_to(t_end);
}

}  // namespace

TEST(SimRobot, FollowsATwistWithDeadTimeAndFirstOrderLag) {
  hal::ManualClock clock(0);
  FaultSchedule faults;
  SimRobot r(params(), clock, faults, Transform::Identity());
  ASSERT_TRUE(r.connect());
  hal::Twist cmd;
  cmd.linear_mm_s = Vec3(10, 0, 0);
  stream(r, clock, cmd, 0.009);
  EXPECT_NEAR(r.velocity().linear_mm_s.x(), 0, 1e-12) << "moved before the dead time";
  // One lag time after the dead time: 1 - 1/e of the command (discrete 1 ms steps: within 2%).
  stream(r, clock, cmd, 0.01 + 0.05);
  EXPECT_NEAR(r.velocity().linear_mm_s.x(), 10 * (1 - std::exp(-1.0)), 0.2);
  // Settled after many lag times; position is the integral of the velocity.
  stream(r, clock, cmd, 1.0);
  EXPECT_NEAR(r.velocity().linear_mm_s.x(), 10, 1e-3);
  const double expect_x = 10 * (1.0 - 0.01 - 0.05 * (1 - std::exp(-(1.0 - 0.01) / 0.05)));
  EXPECT_NEAR(r.true_pose_now().translation().x(), expect_x, 0.05);
}

TEST(SimRobot, RotatesAboutBaseAxes) {
  hal::ManualClock clock(0);
  FaultSchedule faults;
  auto p = params();
  p.lag_s = 0;
  p.dead_time_s = 0;
  SimRobot r(p, clock, faults, Transform::Identity());
  ASSERT_TRUE(r.connect());
  hal::Twist cmd;
  cmd.angular_rad_s = Vec3(0, 0, 0.5);
  stream(r, clock, cmd, 1.0);
  EXPECT_NEAR(rotation_angle_between(r.true_pose_now().linear(), rot_z(0.5)), 0, 2e-3);
}

TEST(SimRobot, RejectsNonFiniteAndOverLimitCommands) {
  hal::ManualClock clock(0);
  FaultSchedule faults;
  SimRobot r(params(), clock, faults, Transform::Identity());
  hal::Twist cmd;
  cmd.linear_mm_s = Vec3(1, 0, 0);
  EXPECT_EQ(r.send_twist(cmd, 0), hal::CommandStatus::link_down) << "accepted before connect";
  ASSERT_TRUE(r.connect());
  cmd.linear_mm_s = Vec3(std::nan(""), 0, 0);
  EXPECT_EQ(r.send_twist(cmd, 0), hal::CommandStatus::rejected);
  cmd.linear_mm_s = Vec3(0, 250, 0);
  EXPECT_EQ(r.send_twist(cmd, 0), hal::CommandStatus::rejected);
  cmd.linear_mm_s = Vec3(0, 150, 0);
  EXPECT_EQ(r.send_twist(cmd, 0), hal::CommandStatus::ok);
}

TEST(SimRobot, AccelerationLimitBoundsTheVelocityRamp) {
  hal::ManualClock clock(0);
  FaultSchedule faults;
  auto p = params();
  p.lag_s = 0;
  p.dead_time_s = 0;
  p.max_linear_accel_mm_s2 = 100;
  SimRobot r(p, clock, faults, Transform::Identity());
  ASSERT_TRUE(r.connect());
  hal::Twist cmd;
  cmd.linear_mm_s = Vec3(100, 0, 0);
  stream(r, clock, cmd, 0.5);
  EXPECT_NEAR(r.velocity().linear_mm_s.x(), 50, 0.2);
}

TEST(SimRobot, StopsWhenCommandsStopArriving) {
  hal::ManualClock clock(0);
  FaultSchedule faults;
  SimRobot r(params(), clock, faults, Transform::Identity());
  ASSERT_TRUE(r.connect());
  hal::Twist cmd;
  cmd.linear_mm_s = Vec3(20, 0, 0);
  stream(r, clock, cmd, 0.5);
  EXPECT_GT(r.velocity().linear_mm_s.x(), 19);
  clock.advance_to(1.5);  // no commands for a second: the controller's watchdog stops it
  EXPECT_NEAR(r.velocity().linear_mm_s.norm(), 0, 1e-6);
}

TEST(SimRobot, PublishesStateAtItsOwnRateWithRepeatableNoise) {
  auto p = params();
  p.pose_noise_mm = 0.05;
  FaultSchedule faults;
  hal::ManualClock c1(0), c2(0);
  SimRobot a(p, c1, faults, Transform::Identity()), b(p, c2, faults, Transform::Identity());
  ASSERT_TRUE(a.connect());
  ASSERT_TRUE(b.connect());
  c1.advance_to(1.0);
  c2.advance_to(1.0);
  hal::RobotState sa, sb;
  ASSERT_TRUE(a.latest_state(sa));
  ASSERT_TRUE(b.latest_state(sb));
  EXPECT_EQ(sa.sequence, 100u);  // 100 Hz for 1 s (ticks 0 .. 0.99)
  EXPECT_NEAR(sa.t_s, 0.99, 1e-9);
  EXPECT_TRUE(sa.base_T_tool.isApprox(sb.base_T_tool, 0)) << "same seed, different noise";
  EXPECT_GT(sa.base_T_tool.translation().norm(), 0.0) << "noise not applied";
  EXPECT_LT(sa.base_T_tool.translation().norm(), 0.5);
}

TEST(SimRobot, DeviationFaultJumpsThePoseAtItsTime) {
  hal::ManualClock clock(0);
  FaultSchedule faults({Fault{FaultType::robot_deviation, 0.3, 0, 5.0}});
  SimRobot r(params(), clock, faults, Transform::Identity());
  ASSERT_TRUE(r.connect());
  clock.advance_to(0.299);
  EXPECT_NEAR(r.true_pose_now().translation().norm(), 0, 1e-12);
  clock.advance_to(0.302);
  EXPECT_NEAR(r.true_pose_now().translation().y(), 5.0, 1e-12);
  clock.advance_to(0.35);
  hal::RobotState s;
  ASSERT_TRUE(r.latest_state(s));
  EXPECT_NEAR(s.base_T_tool.translation().y(), 5.0, 1e-12);
}

TEST(SimRobot, LinkLossStopsStateAndCommands) {
  hal::ManualClock clock(0);
  FaultSchedule faults({Fault{FaultType::robot_link_loss, 0.5, 0, 0}});
  SimRobot r(params(), clock, faults, Transform::Identity());
  ASSERT_TRUE(r.connect());
  clock.advance_to(0.495);
  hal::RobotState s;
  ASSERT_TRUE(r.latest_state(s));
  EXPECT_EQ(r.link(), hal::RobotLink::connected);
  const auto seq = s.sequence;
  clock.advance_to(2.0);
  ASSERT_TRUE(r.latest_state(s));
  EXPECT_EQ(s.sequence, seq) << "state kept coming after the link was lost";
  EXPECT_LT(s.t_s, 0.5);
  EXPECT_EQ(s.link, hal::RobotLink::disconnected);
  EXPECT_EQ(r.link(), hal::RobotLink::disconnected);
  EXPECT_EQ(r.send_twist(hal::Twist{}, 2.0), hal::CommandStatus::link_down);
}

TEST(SimWelder, ArcOnAndOffWithDelays) {
  FaultSchedule faults;
  SimWelder w({0.05, 0.01, 150}, faults);
  EXPECT_EQ(w.state(0).arc, hal::ArcState::off);
  w.arc_on(1.0);
  EXPECT_EQ(w.state(1.04).arc, hal::ArcState::off);
  EXPECT_TRUE(w.state(1.04).arc_requested);
  const auto on = w.state(1.05);
  EXPECT_EQ(on.arc, hal::ArcState::on);
  EXPECT_TRUE(on.has_current);
  EXPECT_DOUBLE_EQ(on.current_a, 150);
  w.arc_off(2.0);
  EXPECT_EQ(w.state(2.005).arc, hal::ArcState::on);
  EXPECT_EQ(w.state(2.011).arc, hal::ArcState::off);
  EXPECT_DOUBLE_EQ(w.last_arc_off_command_s(), 2.0);
}

TEST(SimWelder, ArcFaultFiresAtItsTimeAndArcOffAcknowledgesIt) {
  FaultSchedule faults({Fault{FaultType::arc_fault, 3.0, 0, 0}});
  SimWelder w({0.0, 0.0, 150}, faults);
  w.arc_on(0);
  EXPECT_EQ(w.state(2.999).arc, hal::ArcState::on);
  EXPECT_EQ(w.state(3.0).arc, hal::ArcState::fault);
  w.arc_off(3.01);
  EXPECT_EQ(w.state(3.02).arc, hal::ArcState::off);
}

TEST(SimFaults, ScheduleAnswersByTypeAndTime) {
  FaultSchedule s({Fault{FaultType::camera_stall, 8.0, 1.0, 0}, Fault{FaultType::arc_fault, 2.0, 0, 0}});
  EXPECT_EQ(s.faults().front().type, FaultType::arc_fault) << "not sorted by time";
  EXPECT_EQ(s.active(FaultType::camera_stall, 7.99), nullptr);
  EXPECT_NE(s.active(FaultType::camera_stall, 8.5), nullptr);
  EXPECT_EQ(s.active(FaultType::camera_stall, 9.0), nullptr);
  EXPECT_NE(s.active(FaultType::arc_fault, 100), nullptr);
  FaultType t{};
  EXPECT_TRUE(fault_type_from_string("robot_link_loss", t));
  EXPECT_EQ(t, FaultType::robot_link_loss);
  EXPECT_FALSE(fault_type_from_string("meteor", t));
}
