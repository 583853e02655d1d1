// WaypointMove: the velocity law through waypoints, then in position at the last one, against
// a kinematic robot with a dead time and a first-order lag (the latency that makes the law
// alone stop short or past), in lockstep at the control rate.
#include "seamtrack/core/waypoint_move.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <utility>
#include <numbers>
#include <vector>

using namespace seamtrack;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// Integrates commands delayed by dead_s through a lag of tau_s (1 ms steps); the measured
/// pose is the true one (no noise), reported at the cycle.
class LaggyRobot {
 public:
  LaggyRobot(const Transform& start, double dead_s, double tau_s) : pose_(start), dead_(dead_s), tau_(tau_s) {}
  void command(const Twist& c, double t) { q_.push_back({t + dead_, c}); }
  void advance_to(double t) {
    while (t_ + 1e-4 < t) {
      const double dt = 0.001;
      t_ += dt;
      while (!q_.empty() && q_.front().first <= t_) {
        want_ = q_.front().second;
        q_.pop_front();
      }
      const double k = dt / (tau_ + dt);
      vel_.linear_mm_s += k * (want_.linear_mm_s - vel_.linear_mm_s);
      vel_.angular_rad_s += k * (want_.angular_rad_s - vel_.angular_rad_s);
      pose_.translation() += vel_.linear_mm_s * dt;
      const Vec3 w = vel_.angular_rad_s * dt;
      if (w.norm() > 0) pose_.linear() = (Eigen::AngleAxisd(w.norm(), w.normalized()) * pose_.linear()).eval();
    }
  }
  const Transform& pose() const { return pose_; }

 private:
  Transform pose_;
  double dead_, tau_;
  double t_ = 0;
  std::deque<std::pair<double, Twist>> q_;
  Twist want_, vel_;
};

struct Flight {
  MoveStatus status = MoveStatus::idle;
  double t_s = 0, max_speed = 0, max_angular = 0, max_step = 0;
  int settles = 0;
  Transform end = Transform::Identity();
};

Flight fly(WaypointMove& m, LaggyRobot& r, const VelocityLawConfig& law, double limit_s) {
  Flight f;
  const double dt = 1.0 / law.control_rate_hz;
  Twist prev;
  for (double t = dt; t < limit_s; t += dt) {
    r.advance_to(t);
    Twist c;
    f.status = m.step(r.pose(), t, t, c);
    EXPECT_TRUE(c.linear_mm_s.allFinite() && c.angular_rad_s.allFinite());
    f.max_speed = std::max(f.max_speed, c.linear_mm_s.norm());
    f.max_angular = std::max(f.max_angular, c.angular_rad_s.norm());
    f.max_step = std::max(f.max_step, (c.linear_mm_s - prev.linear_mm_s).norm());
    prev = c;
    r.command(c, t);
    f.t_s = t;
    if (f.status != MoveStatus::moving && f.status != MoveStatus::settling) break;
  }
  f.settles = m.settles();
  f.end = r.pose();
  return f;
}

VelocityLawConfig cell_law() {
  VelocityLawConfig c;
  c.control_rate_hz = 250;
  c.max_speed_mm_s = 100;
  c.max_accel_mm_s2 = 1000;
  return c;
}

}  // namespace

TEST(TrajWaypointMove, ThroughTheWaypointsAndInPositionDespiteTheLatency) {
  const VelocityLawConfig law = cell_law();
  const Mat3 down = rotation_from_rpy(std::numbers::pi, 0, 0);
  const Transform from = make_transform(down, Vec3(0, 0, 20));
  const std::vector<Transform> wps = {make_transform(down, Vec3(0, 0, 60)),
                                      make_transform(down * rot_z(90 * kDeg), Vec3(200, 100, 60)),
                                      make_transform(down * rot_z(90 * kDeg), Vec3(200, 100, 25))};
  WaypointMove m(law, WaypointMoveConfig{});
  ASSERT_TRUE(m.start(wps));
  LaggyRobot r(from, 0.008, 0.02);
  const Flight f = fly(m, r, law, 30);
  std::printf("[ move ] %s in %.2f s, %d settles, %.3f mm / %.3f deg off\n", to_string(f.status), f.t_s, f.settles,
              (f.end.translation() - wps.back().translation()).norm(),
              rotation_angle_between(f.end.linear(), wps.back().linear()) / kDeg);
  EXPECT_EQ(f.status, MoveStatus::arrived);
  EXPECT_LE((f.end.translation() - wps.back().translation()).norm(), 0.2 + 0.01);
  EXPECT_LE(rotation_angle_between(f.end.linear(), wps.back().linear()), 0.2 * kDeg + 1e-4);
  EXPECT_GE(f.settles, 1) << "the latency should have left the law alone short or past";
  EXPECT_LE(f.max_speed, 60 + 1e-9);  // the move's cruise speed
  EXPECT_LE(f.max_angular, law.max_angular_speed_rad_s + 1e-9);
  EXPECT_LE(f.max_step, law.max_accel_mm_s2 / law.control_rate_hz + 1e-9);
  Twist c;
  EXPECT_EQ(m.step(f.end, f.t_s, f.t_s, c), MoveStatus::arrived);  // stays arrived, zero command
  EXPECT_TRUE(c.linear_mm_s.isZero(0) && c.angular_rad_s.isZero(0));
}

TEST(TrajWaypointMove, WithoutSettlingTheLatencyLeavesItOutOfPositionAndItFails) {
  const VelocityLawConfig law = cell_law();
  WaypointMoveConfig cfg;
  cfg.max_settles = 0;
  WaypointMove m(law, cfg);
  const Transform from = Transform::Identity();
  const std::vector<Transform> wps = {make_transform(Mat3::Identity(), Vec3(100, 0, 0))};
  ASSERT_TRUE(m.start(wps));
  LaggyRobot r(from, 0.008, 0.02);
  const Flight f = fly(m, r, law, 30);
  EXPECT_EQ(f.status, MoveStatus::failed);
  EXPECT_GT((f.end.translation() - wps.back().translation()).norm(), 0.2);
}

TEST(TrajWaypointMove, BadInputIsRefused) {
  const VelocityLawConfig law = cell_law();
  WaypointMove m(law, WaypointMoveConfig{}, 2);
  EXPECT_EQ(m.status(), MoveStatus::idle);
  Twist c;
  EXPECT_EQ(m.step(Transform::Identity(), 0, 0, c), MoveStatus::idle);
  EXPECT_FALSE(m.start({}));
  const std::vector<Transform> three(3, Transform::Identity());
  EXPECT_FALSE(m.start(three));  // over the capacity
  EXPECT_EQ(m.status(), MoveStatus::failed);
  Transform bad = Transform::Identity();
  bad.translation().x() = std::nan("");
  EXPECT_FALSE(m.start(std::vector<Transform>{bad}));
  // A non-finite measured pose mid-move: zero twist, failed.
  ASSERT_TRUE(m.start(std::vector<Transform>{make_transform(Mat3::Identity(), Vec3(10, 0, 0))}));
  EXPECT_EQ(m.step(bad, 0.004, 0.004, c), MoveStatus::failed);
  EXPECT_TRUE(c.linear_mm_s.isZero(0));
  EXPECT_EQ(m.fail_reason(), MotionStatus::invalid_input);

  WaypointMoveConfig cfg;
  cfg.in_position_mm = law.reach_tolerance_mm;  // could never be told from "reached"
  EXPECT_THROW(WaypointMove(law, cfg), std::invalid_argument);
  cfg = WaypointMoveConfig{};
  cfg.speed_mm_s = 0;
  EXPECT_THROW(WaypointMove(law, cfg), std::invalid_argument);
  cfg = WaypointMoveConfig{};
  cfg.rest_s = 0;
  EXPECT_THROW(WaypointMove(law, cfg), std::invalid_argument);
}

TEST(TrajWaypointMove, AStaleMeasuredPoseIsNeverInPositionAndFailsTheMove) {
  // The measured pose stops coming (its time stamp frozen) while the tool sits on the goal:
  // the move must not call it arrived on the old pose; it decelerates and fails after
  // rest_cycles stale cycles, fail_reason stale_state. A fresh pose before that resumes it.
  const VelocityLawConfig law = cell_law();
  const WaypointMoveConfig cfg;
  WaypointMove m(law, cfg);
  const Transform goal = make_transform(Mat3::Identity(), Vec3(0.05, 0, 0));
  ASSERT_TRUE(m.start(std::vector<Transform>{goal}));
  const double dt = 1.0 / law.control_rate_hz;
  Twist c;
  double t = dt;
  // Fresh for a few cycles, then frozen at t_frozen.
  for (; t < 5 * dt; t += dt) m.step(goal, t, t, c);
  const double t_frozen = t;
  int stale_cycles = 0;
  MoveStatus st = MoveStatus::moving;
  for (int k = 0; k < 10 * m.rest_cycles() && st != MoveStatus::failed; ++k, t += dt) {
    st = m.step(goal, t_frozen, t, c);
    EXPECT_NE(st, MoveStatus::arrived) << "arrived on a stale pose at cycle " << k;
    EXPECT_TRUE(c.linear_mm_s.allFinite());
    if (t - t_frozen > law.max_state_age_s) ++stale_cycles;
  }
  EXPECT_EQ(st, MoveStatus::failed);
  EXPECT_EQ(m.fail_reason(), MotionStatus::stale_state);
  EXPECT_NEAR(stale_cycles, m.rest_cycles(), 1);

  // A pose that is stale for fewer cycles does not fail the move; once fresh it arrives.
  ASSERT_TRUE(m.start(std::vector<Transform>{goal}));
  t = dt;
  for (int k = 0; k < m.rest_cycles() - 5; ++k, t += dt) m.step(goal, 0, t, c);
  EXPECT_EQ(m.status(), MoveStatus::moving);
  for (int k = 0; k < 4 * m.rest_cycles() && st != MoveStatus::arrived; ++k, t += dt) st = m.step(goal, t, t, c);
  EXPECT_EQ(st, MoveStatus::arrived);
}

// The rest is a time (issue 21: no bound counted in cycles): 0.1 s is 25 cycles at 250 Hz,
// 100 at 1000 Hz, 13 at 125 Hz.
TEST(TrajWaypointMove, TheRestIsATimeAtTheControlRate) {
  VelocityLawConfig law = cell_law();
  const WaypointMoveConfig cfg;
  for (const auto& [rate, cycles] : {std::pair{250.0, 25}, std::pair{1000.0, 100}, std::pair{125.0, 13}}) {
    law.control_rate_hz = rate;
    EXPECT_EQ(WaypointMove(law, cfg).rest_cycles(), cycles) << rate << " Hz";
  }
  law.control_rate_hz = 0;
  EXPECT_THROW(WaypointMove(law, cfg), std::invalid_argument);
}
