// Look-ahead buffer and the PBVS velocity law (MULTI eq. 18-21), closed loop: the test
// integrates pose += twist * dt at 250 Hz (rotation: R <- exp([w] dt) R, base frame).
#include "seamtrack/core/lookahead.hpp"
#include "seamtrack/core/pauta.hpp"
#include "seamtrack/core/posture.hpp"
#include "seamtrack/core/velocity_law.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

using namespace seamtrack;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
constexpr double kRate = 250.0, kDt = 1.0 / kRate;

Mat3 frame_xz(const Vec3& x, const Vec3& z) {
  Mat3 r;
  r.col(0) = x.normalized();
  r.col(2) = z.normalized();
  r.col(1) = r.col(2).cross(r.col(0));
  return r;
}

void integrate(Transform& pose, const Twist& tw, double dt) {
  pose.translation() += tw.linear_mm_s * dt;
  pose.linear() = (matrix_from_rotation_vector(tw.angular_rad_s * dt) * pose.linear()).eval();
}

// Checks every command against the configured limits (with the previous command).
struct LimitChecker {
  explicit LimitChecker(const VelocityLawConfig& c) : cfg(c) {}
  VelocityLawConfig cfg;
  Twist prev;
  double max_speed = 0, max_dv = 0, max_w = 0, max_dw = 0;
  int cycles = 0;
  void check(const Twist& t) {
    EXPECT_TRUE(t.linear_mm_s.allFinite() && t.angular_rad_s.allFinite());
    const double v = t.linear_mm_s.norm(), w = t.angular_rad_s.norm();
    const double dv = (t.linear_mm_s - prev.linear_mm_s).norm(), dw = (t.angular_rad_s - prev.angular_rad_s).norm();
    max_speed = std::max(max_speed, v);
    max_w = std::max(max_w, w);
    max_dv = std::max(max_dv, dv);
    max_dw = std::max(max_dw, dw);
    const double eps = 1e-9;
    EXPECT_LE(v, cfg.max_speed_mm_s * (1 + eps)) << "cycle " << cycles;
    EXPECT_LE(w, cfg.max_angular_speed_rad_s * (1 + eps)) << "cycle " << cycles;
    EXPECT_LE(dv, cfg.max_accel_mm_s2 / cfg.control_rate_hz * (1 + eps)) << "cycle " << cycles;
    EXPECT_LE(dw, cfg.max_angular_accel_rad_s2 / cfg.control_rate_hz * (1 + eps)) << "cycle " << cycles;
    prev = t;
    ++cycles;
  }
};

// The front of a buffer (a default point when empty, which the tests never expect).
const PathPoint& front_of(const LookaheadBuffer& b) {
  static const PathPoint none{};
  const PathPoint* p = b.front();
  return p ? *p : none;
}

PathPoint path_point(double s, const Transform& path, const TorchAngles& a = {}) {
  PathPoint p;
  p.s_mm = s;
  p.t_s = s / 8.0;
  p.path = path;
  p.target = tracking_target(path, a);
  return p;
}

// Path poses on a circle about +Z (radius r, centre c, counter-clockwise), Z into the
// material (-z), every 1 mm.
Transform circle_pose(double r, const Vec3& c, double th) {
  const Vec3 p = c + r * Vec3(std::cos(th), std::sin(th), 0);
  return make_transform(frame_xz(Vec3(-std::sin(th), std::cos(th), 0), Vec3(0, 0, -1)), p);
}

}  // namespace

// ---- buffer ----

TEST(TrajBuffer, FixedCapacityRingWithLookaheadDistance) {
  LookaheadBuffer b(4);
  EXPECT_EQ(b.capacity(), 4u);
  EXPECT_TRUE(b.empty());
  EXPECT_EQ(b.front(), nullptr);
  EXPECT_EQ(b.lookahead_mm(Vec3::Zero()), 0.0);
  EXPECT_TRUE(std::isnan(b.newest_t_s()));
  const Mat3 r = frame_xz(Vec3::UnitX(), -Vec3::UnitZ());
  for (int i = 0; i < 4; ++i) EXPECT_EQ(b.push(path_point(i, make_transform(r, Vec3(i, 0, 0)))), BufferPush::ok);
  EXPECT_TRUE(b.full());
  EXPECT_EQ(b.push(path_point(4, make_transform(r, Vec3(4, 0, 0)))), BufferPush::full);
  EXPECT_EQ(b.dropped(), 1u);
  EXPECT_DOUBLE_EQ(b.span_mm(), 3.0);
  EXPECT_DOUBLE_EQ(b.lookahead_mm(Vec3(-2, 0, 0)), 5.0);
  EXPECT_DOUBLE_EQ(b.newest_t_s(), 3.0 / 8.0);
  EXPECT_TRUE(b.pop());
  EXPECT_EQ(front_of(b).s_mm, 1.0);
  ASSERT_NE(b.at(2), nullptr);
  EXPECT_EQ(b.at(2)->s_mm, 3.0);
  EXPECT_EQ(b.at(3), nullptr);
  EXPECT_EQ(b.push(path_point(4, make_transform(r, Vec3(4, 0, 0)))), BufferPush::ok);  // wraps around
  EXPECT_EQ(b.span_mm() + front_of(b).s_mm, 4.0);
  EXPECT_EQ(b.push(path_point(5, make_transform(r, Vec3(5, 0, 0)))), BufferPush::full);
  EXPECT_EQ(b.dropped(), 2u);
  b.pop();
  EXPECT_EQ(b.push(path_point(2, make_transform(r, Vec3(2, 0, 0)))), BufferPush::out_of_order);
  Transform bad = make_transform(r, Vec3(5, 0, 0));
  bad.translation().y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(b.push(path_point(5, bad)), BufferPush::invalid);
  Transform skew = make_transform(r, Vec3(5, 0, 0));
  skew.linear()(0, 1) += 0.01;
  EXPECT_EQ(b.push(path_point(5, skew)), BufferPush::invalid);
  b.clear();
  EXPECT_TRUE(b.empty());
  EXPECT_EQ(b.push(path_point(0, make_transform(r, Vec3(0, 0, 0)))), BufferPush::ok);  // a new path
  EXPECT_THROW(LookaheadBuffer(0), std::invalid_argument);
}

// ---- velocity law, closed loop ----

TEST(TrajVelocityLaw, FollowsAStraightLineInAnyDirection) {
  for (const Vec3& dir : {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0.3).normalized(), Vec3(0, -1, 0)}) {
    const Mat3 r = frame_xz(dir, (Vec3(0, 0, -1) - Vec3(0, 0, -1).dot(dir) * dir));
    const Vec3 o(100, -50, 20);
    const TorchAngles torch{10 * kDeg, 5 * kDeg, 15};
    LookaheadBuffer buf(512);
    for (int i = 0; i <= 200; ++i) buf.push(path_point(i, make_transform(r, o + i * dir), torch));
    const Vec3 q0 = front_of(buf).target.translation();
    const Mat3 rq = front_of(buf).target.linear();
    VelocityLaw law;
    LimitChecker lim(law.config());
    Transform pose = front_of(buf).target;
    double t = 0, max_xt = 0, max_ang = 0, speed_sum = 0;
    int tracking = 0;
    for (int k = 0; k < 40 * 250; ++k, t += kDt) {
      const MotionCommand c = law.step(pose, t, t, buf);
      lim.check(c.twist);
      if (c.status == MotionStatus::tracking) {
        ++tracking;
        speed_sum += c.twist.linear_mm_s.norm();
      }
      integrate(pose, c.twist, kDt);
      const Vec3 e = pose.translation() - q0;
      max_xt = std::max(max_xt, (e - e.dot(dir) * dir).norm());
      max_ang = std::max(max_ang, rotation_angle_between(pose.linear(), rq));
      if (c.status == MotionStatus::buffer_dry && c.standstill()) break;
    }
    EXPECT_LT(max_xt, 1e-9) << dir.transpose();
    EXPECT_LT(max_ang, 1e-9);
    EXPECT_NEAR(speed_sum / tracking, 8.0, 0.05);
    EXPECT_NEAR((pose.translation() - q0).dot(dir), 200.0, 0.1);  // stopped at the end
    EXPECT_TRUE(buf.empty());
  }
}

TEST(TrajVelocityLaw, ConvergesOntoALineFromAnOffsetStart) {
  const Mat3 r = frame_xz(Vec3::UnitX(), -Vec3::UnitZ());
  LookaheadBuffer buf(512);
  for (int i = 0; i <= 100; ++i) buf.push(path_point(i, make_transform(r, Vec3(i, 0, 0))));
  VelocityLaw law;
  LimitChecker lim(law.config());
  Transform pose = make_transform(r * rot_x(3 * kDeg), Vec3(0, 2.0, 1.0));  // 2.2 mm and 3 deg off
  double t = 0, err_after_5mm = 0;
  for (int k = 0; k < 20 * 250; ++k, t += kDt) {
    const MotionCommand c = law.step(pose, t, t, buf);
    lim.check(c.twist);
    integrate(pose, c.twist, kDt);
    if (pose.translation().x() > 5) err_after_5mm = std::max(err_after_5mm, pose.translation().tail<2>().norm());
  }
  EXPECT_LT(err_after_5mm, 0.05);
  EXPECT_LT(rotation_angle_between(pose.linear(), r), 0.01 * kDeg);
}

TEST(TrajVelocityLaw, FollowsACircleWithinFiveHundredthsOfAMillimetre) {
  // R = 50 mm circle at 8 mm/s, targets every 1 mm, torch 10 deg push, 5 deg work, 15 mm
  // pitch: the targets Q(th) = Rz(th) Q(0) lie on a circle about the same axis.
  const double rad = 50;
  const Vec3 c(300, 100, 10);
  const TorchAngles torch{10 * kDeg, 5 * kDeg, 15};
  const double n_pts = std::floor(2 * kPi * rad);
  LookaheadBuffer buf(1024);
  for (int i = 0; i <= static_cast<int>(n_pts); ++i) {
    buf.push(path_point(i, circle_pose(rad, c, i / rad), torch));
  }
  const Transform q0 = tracking_target(circle_pose(rad, c, 0), torch);
  const Vec3 q0c = q0.translation() - c;
  const double rho = q0c.head<2>().norm(), zq = q0c.z(), phi0 = std::atan2(q0c.y(), q0c.x());
  VelocityLaw law;
  LimitChecker lim(law.config());
  Transform pose = q0;
  double t = 0, max_xt = 0, sum_xt = 0, max_ang = 0;
  int n = 0;
  for (int k = 0; k < 60 * 250; ++k, t += kDt) {
    const MotionCommand cmd = law.step(pose, t, t, buf);
    lim.check(cmd.twist);
    integrate(pose, cmd.twist, kDt);
    if (cmd.status != MotionStatus::tracking) break;
    const Vec3 d = pose.translation() - c;
    const double xt = std::hypot(d.head<2>().norm() - rho, d.z() - zq);
    max_xt = std::max(max_xt, xt);
    sum_xt += xt;
    ++n;
    // Orientation against the target at the tool's angle.
    const double phi = std::atan2(d.y(), d.x()) - phi0;
    max_ang = std::max(max_ang, rotation_angle_between(pose.linear(), rot_z(phi) * q0.linear()));
  }
  std::printf("[ figures  ] circle R 50 at 8 mm/s, 250 Hz: cross-track max %.4f mm, mean %.4f mm; "
              "attitude max %.3f deg\n",
              max_xt, sum_xt / n, max_ang / kDeg);
  EXPECT_GT(n, 35 * 250);  // went round
  EXPECT_LT(max_xt, 0.05);
  EXPECT_LT(max_ang, 0.5 * kDeg);
}

TEST(TrajVelocityLaw, ToleratesServoLagDeadTimeAndSlowStateUpdates) {
  // The simulated robot of config/sim-cell.yaml: first-order lag 8 ms, dead time 4 ms,
  // measured pose every 8 ms (125 Hz) while the law runs at 250 Hz.
  const double rad = 50;
  const Vec3 c(0, 0, 0);
  const TorchAngles torch{10 * kDeg, 5 * kDeg, 15};
  LookaheadBuffer buf(1024);
  for (int i = 0; i <= 300; ++i) buf.push(path_point(i, circle_pose(rad, c, i / rad), torch));
  const Transform q0 = tracking_target(circle_pose(rad, c, 0), torch);
  const Vec3 q0c = q0.translation() - c;
  const double rho = q0c.head<2>().norm(), zq = q0c.z(), phi0 = std::atan2(q0c.y(), q0c.x());
  VelocityLaw law;
  Transform truth = q0, measured = q0;
  double measured_t = 0, t = 0, max_xt = 0, max_ang = 0;
  Twist actual, delayed;
  int n = 0;
  for (int k = 0; k < 40 * 250; ++k, t += kDt) {
    if (k % 2 == 0) {
      measured = truth;
      measured_t = t;
    }
    const MotionCommand cmd = law.step(measured, measured_t, t, buf);
    if (cmd.status != MotionStatus::tracking) break;
    const Twist applied = delayed;  // one cycle (4 ms) dead time
    delayed = cmd.twist;
    const double a = kDt / 0.008;
    actual.linear_mm_s += a * (applied.linear_mm_s - actual.linear_mm_s);
    actual.angular_rad_s += a * (applied.angular_rad_s - actual.angular_rad_s);
    integrate(truth, actual, kDt);
    if (t < 1.0) continue;
    ++n;
    const Vec3 d = truth.translation() - c;
    max_xt = std::max(max_xt, std::hypot(d.head<2>().norm() - rho, d.z() - zq));
    const double phi = std::atan2(d.y(), d.x()) - phi0;
    max_ang = std::max(max_ang, rotation_angle_between(truth.linear(), rot_z(phi) * q0.linear()));
  }
  std::printf("[ figures  ] circle with 8 ms lag, 4 ms dead time, 125 Hz state: cross-track max %.4f mm, "
              "attitude max %.3f deg over %.1f s\n",
              max_xt, max_ang / kDeg, n * kDt);
  EXPECT_GT(n, 30 * 250);
  EXPECT_LT(max_xt, 0.05);
  EXPECT_LT(max_ang, 0.5 * kDeg);
}

TEST(TrajVelocityLaw, LimitsHoldThroughASuddenFiveMillimetreTargetJump) {
  VelocityLawConfig cfg;
  cfg.max_accel_mm_s2 = 200;
  cfg.max_speed_mm_s = 10;
  cfg.max_angular_speed_rad_s = 10 * kDeg;
  cfg.max_angular_accel_rad_s2 = 0.5;
  VelocityLaw law(cfg);
  LimitChecker lim(cfg);
  const Mat3 r = frame_xz(Vec3::UnitX(), -Vec3::UnitZ());
  LookaheadBuffer buf(512);
  for (int i = 0; i <= 300; ++i) buf.push(path_point(i, make_transform(r, Vec3(i, 0, 0))));
  Transform pose = front_of(buf).target;
  double t = 0;
  std::uint8_t seen = 0;
  bool jumped = false, rotated = false;
  double err_late = 0;
  for (int k = 0; k < 40 * 250; ++k, t += kDt) {
    if (!jumped && pose.translation().x() > 20) {
      // The seam turns out to be 5 mm to the side from here on.
      const double s0 = front_of(buf).s_mm;
      buf.clear();
      for (int i = static_cast<int>(s0); i <= 300; ++i) buf.push(path_point(i, make_transform(r, Vec3(i, 5, 0))));
      jumped = true;
    }
    if (!rotated && pose.translation().x() > 120) {
      // And the posture jumps by 30 deg about the travel axis.
      const double s0 = front_of(buf).s_mm;
      buf.clear();
      for (int i = static_cast<int>(s0); i <= 300; ++i) {
        buf.push(path_point(i, make_transform(r * rot_x(30 * kDeg), Vec3(i, 5, 0))));
      }
      rotated = true;
    }
    const MotionCommand c = law.step(pose, t, t, buf);
    lim.check(c.twist);
    seen = static_cast<std::uint8_t>(seen | c.limits);
    integrate(pose, c.twist, kDt);
    if (pose.translation().x() > 60 && pose.translation().x() < 110) {
      err_late = std::max(err_late, std::abs(pose.translation().y() - 5));
    }
    if (c.status == MotionStatus::buffer_dry && c.standstill()) break;
  }
  std::printf("[ figures  ] 5 mm jump: max speed %.3f mm/s, max dv %.4f mm/s per cycle, max w %.4f rad/s, "
              "max dw %.5f rad/s per cycle (limits 10, 0.8, %.4f, 0.002)\n",
              lim.max_speed, lim.max_dv, lim.max_w, lim.max_dw, cfg.max_angular_speed_rad_s);
  EXPECT_TRUE(jumped && rotated);
  EXPECT_TRUE(seen & kLimitAccel);         // the jump needed the acceleration limit
  EXPECT_TRUE(seen & kLimitAngular);       // the posture jump the angular-rate limit
  EXPECT_TRUE(seen & kLimitAngularAccel);
  EXPECT_LT(err_late, 0.05);               // and it settled on the new line
  EXPECT_LT(rotation_angle_between(pose.linear(), r * rot_x(30 * kDeg)), 0.1 * kDeg);
}

TEST(TrajVelocityLaw, NonFiniteInputGivesZeroTwistWithStatus) {
  const Mat3 r = frame_xz(Vec3::UnitX(), -Vec3::UnitZ());
  LookaheadBuffer buf(64);
  for (int i = 0; i <= 50; ++i) buf.push(path_point(i, make_transform(r, Vec3(i, 0, 0))));
  VelocityLaw law;
  Transform pose = front_of(buf).target;
  double t = 0;
  for (int k = 0; k < 100; ++k, t += kDt) integrate(pose, law.step(pose, t, t, buf).twist, kDt);
  ASSERT_GT(law.last_command().linear_mm_s.norm(), 7.9);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  Transform bad = pose;
  bad.translation().x() = nan;
  const MotionCommand c1 = law.step(bad, t, t, buf);
  EXPECT_EQ(c1.status, MotionStatus::invalid_input);
  EXPECT_TRUE(c1.standstill());
  bad = pose;
  bad.linear()(1, 2) = inf;
  EXPECT_EQ(law.step(bad, t, t, buf).status, MotionStatus::invalid_input);
  bad = pose;
  bad.linear() *= 1.01;  // not a rotation
  EXPECT_EQ(law.step(bad, t, t, buf).status, MotionStatus::invalid_input);
  EXPECT_EQ(law.step(pose, nan, t, buf).status, MotionStatus::invalid_input);
  const MotionCommand c5 = law.step(pose, t, inf, buf);
  EXPECT_EQ(c5.status, MotionStatus::invalid_input);
  EXPECT_TRUE(c5.standstill());
  EXPECT_STREQ(to_string(c5.status), "invalid_input");
  // Good input again: restarts from zero within the acceleration limit.
  const MotionCommand c6 = law.step(pose, t, t, buf);
  EXPECT_EQ(c6.status, MotionStatus::tracking);
  EXPECT_LE(c6.twist.linear_mm_s.norm(), law.config().max_accel_mm_s2 * kDt * (1 + 1e-12));
}

TEST(TrajVelocityLaw, RunsDryAndStaleDataDecelerateWithinTheLimits) {
  VelocityLawConfig cfg;
  cfg.max_accel_mm_s2 = 20;             // 0.08 mm/s per cycle: 100 cycles from 8 mm/s
  cfg.max_angular_accel_rad_s2 = 0.25;  // 0.001 rad/s per cycle
  for (const MotionStatus why : {MotionStatus::buffer_dry, MotionStatus::stale_state, MotionStatus::stale_path}) {
    VelocityLawConfig c2 = cfg;
    if (why == MotionStatus::stale_path) c2.max_path_age_s = 5.0;  // path points t = s / 8: up to 25 s
    VelocityLaw law(c2);
    LimitChecker lim(c2);
    LookaheadBuffer buf(512);
    // A slow turn (so there is an angular velocity to stop too).
    for (int i = 0; i <= 200; ++i) buf.push(path_point(i, circle_pose(60, Vec3::Zero(), i / 60.0)));
    Transform pose = front_of(buf).target;
    double t = 0;
    int k = 0;
    for (; k < 5 * 250; ++k, t += kDt) {
      const MotionCommand c = law.step(pose, t, t, buf);
      lim.check(c.twist);
      integrate(pose, c.twist, kDt);
    }
    ASSERT_NEAR(law.last_command().linear_mm_s.norm(), 8.0, 0.01);
    ASSERT_GT(law.last_command().angular_rad_s.norm(), 0.1);
    if (why == MotionStatus::buffer_dry) buf.clear();
    double prev_v = law.last_command().linear_mm_s.norm();
    int cycles_to_stop = -1;
    for (int j = 0; j < 400; ++j, t += kDt) {
      // Stale state: the robot's pose stops updating; stale path: nothing pushed for 5 s.
      // (the newest path point was captured at s / 8 = 25 s).
      const double now = why == MotionStatus::stale_path ? t + 40.0 : t;
      const double tool_t = why == MotionStatus::stale_state ? 5.0 - kDt : now;
      const MotionCommand c = law.step(pose, tool_t, now, buf);
      lim.check(c.twist);
      if (why == MotionStatus::stale_state && j < 5) {
        // still fresh for max_state_age_s (0.02 s = 5 cycles)
      } else {
        EXPECT_EQ(c.status, why) << j;
        const double v = c.twist.linear_mm_s.norm();
        EXPECT_LE(v, prev_v + 1e-12);  // only slower
        if (c.standstill() && cycles_to_stop < 0) cycles_to_stop = j;
      }
      prev_v = c.twist.linear_mm_s.norm();
      integrate(pose, c.twist, kDt);
    }
    std::printf("[ figures  ] %s: stopped after %d cycles (8 mm/s at 20 mm/s^2: >= 100)\n", to_string(why),
                cycles_to_stop);
    EXPECT_GE(cycles_to_stop, 100);
    EXPECT_LE(cycles_to_stop, 145);  // angular: 0.133 rad/s at 0.001 rad/s per cycle
  }
}

TEST(TrajVelocityLaw, StopsAtTheEndOfTheBufferWithoutOvershoot) {
  VelocityLawConfig cfg;
  cfg.max_accel_mm_s2 = 20;
  VelocityLaw law(cfg);
  LimitChecker lim(cfg);
  const Mat3 r = frame_xz(Vec3::UnitX(), -Vec3::UnitZ());
  LookaheadBuffer buf(64);
  for (int i = 0; i <= 30; ++i) buf.push(path_point(i, make_transform(r, Vec3(i, 0, 0))));
  Transform pose = front_of(buf).target;
  double t = 0;
  MotionCommand c;
  std::uint8_t seen = 0;
  for (int k = 0; k < 10 * 250; ++k, t += kDt) {
    c = law.step(pose, t, t, buf);
    lim.check(c.twist);
    seen = static_cast<std::uint8_t>(seen | c.limits);
    integrate(pose, c.twist, kDt);
  }
  EXPECT_EQ(c.status, MotionStatus::buffer_dry);
  EXPECT_TRUE(c.standstill());
  EXPECT_TRUE(seen & kLimitEnd);
  EXPECT_NEAR(pose.translation().x(), 30.0, 0.12);
}

TEST(TrajVelocityLaw, RotationFinishesWhenTheTranslationDoes) {
  // One target 10 mm away, turned 12 deg: the angle left is proportional to the distance.
  const Mat3 r0 = frame_xz(Vec3::UnitX(), -Vec3::UnitZ());
  const Mat3 r1 = matrix_from_rotation_vector(Vec3(0.3, -0.5, 0.8).normalized() * 12 * kDeg) * r0;
  LookaheadBuffer buf(4);
  buf.push(path_point(0, make_transform(r1, Vec3(10, 0, 0))));
  VelocityLaw law;
  Transform pose = make_transform(r0, Vec3::Zero());
  double t = 0;
  double worst_ratio_gap = 0;
  for (int k = 0; k < 500; ++k, t += kDt) {
    const MotionCommand c = law.step(pose, t, t, buf);
    if (c.status != MotionStatus::tracking) break;
    if (k > 10) worst_ratio_gap = std::max(worst_ratio_gap, std::abs(c.angle_rad / (12 * kDeg) - c.distance_mm / 10));
    integrate(pose, c.twist, kDt);
  }
  EXPECT_TRUE(buf.empty());
  EXPECT_LT(rotation_angle_between(pose.linear(), r1), 0.3 * kDeg);
  EXPECT_LT(worst_ratio_gap, 0.02);
}

TEST(TrajVelocityLaw, PopsTargetsThatWerePassed) {
  const Mat3 r = frame_xz(Vec3::UnitX(), -Vec3::UnitZ());
  LookaheadBuffer buf(64);
  for (int i = 0; i <= 20; ++i) buf.push(path_point(i, make_transform(r, Vec3(i, 0, 0))));
  VelocityLaw law;
  Transform pose = front_of(buf).target;
  MotionCommand c = law.step(pose, 0, 0, buf);
  EXPECT_EQ(c.popped, 1);  // the first target, reached
  pose.translation() = Vec3(4.5, 0.8, 0);  // e.g. the robot was pushed ahead
  c = law.step(pose, kDt, kDt, buf);
  EXPECT_EQ(c.popped, 4);  // 1, 2, 3, 4 are behind the tool
  EXPECT_EQ(front_of(buf).s_mm, 5.0);
  EXPECT_NEAR(c.cross_track_mm, 0.8, 1e-12);
  EXPECT_THROW(VelocityLaw(VelocityLawConfig{200.0}), std::invalid_argument);  // above max speed
}

// ---- the whole chain ----

TEST(TrajChain, NoisySeamWithOutliersToTorchMotion) {
  // A V-groove along a helix seen at 30 fps while travelling 8 mm/s: seam points with
  // 0.05 mm noise and 5 % outliers of 1-5 mm, stripe sides with 1 deg noise. Pauta ->
  // PathBuilder -> buffer -> velocity law at 250 Hz, against the true targets.
  const double r = 60, pitch = 60, c = std::hypot(r, pitch / (2 * kPi));
  auto pos = [&](double s) {
    const double th = s / c;
    return Vec3(r * std::cos(th), r * std::sin(th), pitch * th / (2 * kPi));
  };
  auto tan = [&](double s) {
    const double th = s / c;
    return Vec3(-r * std::sin(th), r * std::cos(th), pitch / (2 * kPi)).normalized();
  };
  auto normal = [&](double s) {
    const Vec3 t = tan(s), up = Vec3::UnitZ();
    return (up - up.dot(t) * t).normalized();
  };
  const TorchAngles torch{10 * kDeg, 0, 15};
  auto truth_target = [&](double s) { return tracking_target(make_transform(frame_xz(tan(s), -normal(s)), pos(s)), torch); };

  PautaFilter pauta;
  PathBuilderConfig pcfg;
  pcfg.torch = torch;
  PathBuilder builder(pcfg);
  LookaheadBuffer buf(2048);
  std::mt19937 rng(2024);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double length = 300, fps = 30, speed = 8;
  int outliers = 0;
  for (int i = 0;; ++i) {
    const double t = i / fps, s = speed * t;
    if (s > length) break;
    const Vec3 n = normal(s), tt = tan(s), b = n.cross(tt);
    SeamPoint sp;
    sp.t_s = t;
    sp.p_mm = pos(s) + 0.05 * Vec3(g(rng), g(rng), g(rng));
    if (u01(rng) < 0.05) {
      sp.p_mm += (1 + 4 * u01(rng)) * Vec3(g(rng), g(rng), g(rng)).normalized();
      ++outliers;
    }
    sp.side_l = std::sin(30 * kDeg) * b + std::cos(30 * kDeg) * n + kDeg * Vec3(g(rng), g(rng), g(rng));
    sp.side_r = -std::sin(30 * kDeg) * b + std::cos(30 * kDeg) * n + kDeg * Vec3(g(rng), g(rng), g(rng));
    sp.camera_mm = pos(s) + 130 * n - 45 * tt;
    sp.has_camera = true;
    pauta.push(sp);
    SeamPoint f;
    while (pauta.pop(f)) {
      builder.push(f);
      PathPoint pp;
      while (builder.pop(pp)) EXPECT_EQ(buf.push(pp), BufferPush::ok);
    }
  }
  pauta.flush();
  SeamPoint f;
  while (pauta.pop(f)) builder.push(f);
  builder.flush();
  PathPoint pp;
  while (builder.pop(pp)) EXPECT_EQ(buf.push(pp), BufferPush::ok);

  // Dense truth of the target curve, for the cross-track error.
  std::vector<double> ts;
  std::vector<Transform> tq;
  for (double s = 0; s <= length; s += 0.02) {
    ts.push_back(s);
    tq.push_back(truth_target(s));
  }
  VelocityLaw law;
  LimitChecker lim(law.config());
  Transform pose = front_of(buf).target;
  std::size_t near = 0;
  double t = 0, max_xt = 0, sum_xt = 0, sum_xt2 = 0, max_ang = 0, sum_ang = 0;
  int n = 0;
  for (int k = 0; k < 60 * 250; ++k, t += kDt) {
    const MotionCommand cmd = law.step(pose, t, t, buf);
    lim.check(cmd.twist);
    integrate(pose, cmd.twist, kDt);
    if (cmd.status != MotionStatus::tracking) break;
    // Nearest truth sample, searched forward from the last one.
    const std::size_t lo = near > 200 ? near - 200 : 0, hi = std::min(tq.size(), near + 400);
    double best = 1e18;
    for (std::size_t j = lo; j < hi; ++j) {
      const double d = (tq[j].translation() - pose.translation()).squaredNorm();
      if (d < best) {
        best = d;
        near = j;
      }
    }
    if (ts[near] < 10 || ts[near] > length - 10) continue;  // the seam's ends
    const double xt = std::sqrt(best), ang = rotation_angle_between(pose.linear(), tq[near].linear());
    max_xt = std::max(max_xt, xt);
    sum_xt += xt;
    sum_xt2 += xt * xt;
    max_ang = std::max(max_ang, ang);
    sum_ang += ang;
    ++n;
  }
  std::printf("[ figures  ] chain (helix, 30 fps, noise 0.05, %d outliers of %llu points, %llu rejected): "
              "tracking error mean %.3f max %.3f rms %.3f mm; attitude mean %.2f max %.2f deg\n",
              outliers, static_cast<unsigned long long>(pauta.stats().pushed),
              static_cast<unsigned long long>(pauta.stats().rejected), sum_xt / n, max_xt, std::sqrt(sum_xt2 / n),
              sum_ang / n / kDeg, max_ang / kDeg);
  ASSERT_GT(n, 200 * 250 / 8);
  // The 15 mm pitch turns attitude noise into position: 0.5 deg is 0.13 mm at the tool.
  EXPECT_LT(max_xt, 0.2);
  EXPECT_LT(sum_xt / n, 0.05);
  EXPECT_LT(max_ang, 2.0 * kDeg);
  EXPECT_LT(sum_ang / n, 1.0 * kDeg);
}
