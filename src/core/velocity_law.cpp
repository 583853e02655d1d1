#include "seamtrack/core/velocity_law.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace seamtrack {

namespace {

bool positive(double v) { return std::isfinite(v) && v > 0; }

bool valid_pose(const Transform& t) {
  if (!t.matrix().allFinite()) return false;
  const Mat3 r = t.linear();
  return (r.transpose() * r - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-6 && r.determinant() > 0;
}

/// v with its norm reduced to at most max_norm; sets flag in limits when it had to.
Vec3 clamp_norm(const Vec3& v, double max_norm, std::uint8_t flag, std::uint8_t& limits) {
  const double n = v.norm();
  if (n > max_norm) {
    limits = static_cast<std::uint8_t>(limits | flag);
    return n > 0 ? Vec3(v * (max_norm / n)) : Vec3::Zero();
  }
  return v;
}

/// Moves from prev toward want by at most max_step (the per-cycle acceleration limit).
Vec3 step_toward(const Vec3& prev, const Vec3& want, double max_step, std::uint8_t flag, std::uint8_t& limits) {
  return prev + clamp_norm(want - prev, max_step, flag, limits);
}

}  // namespace

const char* to_string(MotionStatus s) {
  switch (s) {
    case MotionStatus::tracking: return "tracking";
    case MotionStatus::buffer_dry: return "buffer_dry";
    case MotionStatus::stale_state: return "stale_state";
    case MotionStatus::stale_path: return "stale_path";
    case MotionStatus::invalid_input: return "invalid_input";
  }
  return "?";
}

VelocityLaw::VelocityLaw(const VelocityLawConfig& cfg) : cfg_(cfg), dt_(0) {
  if (!positive(cfg.control_rate_hz)) throw std::invalid_argument("VelocityLawConfig.control_rate_hz must be > 0");
  if (!positive(cfg.max_speed_mm_s)) throw std::invalid_argument("VelocityLawConfig.max_speed_mm_s must be > 0");
  if (!positive(cfg.travel_speed_mm_s) || cfg.travel_speed_mm_s > cfg.max_speed_mm_s) {
    throw std::invalid_argument("VelocityLawConfig.travel_speed_mm_s must be in (0, max_speed_mm_s]");
  }
  if (!positive(cfg.max_accel_mm_s2)) throw std::invalid_argument("VelocityLawConfig.max_accel_mm_s2 must be > 0");
  if (!positive(cfg.max_angular_speed_rad_s)) {
    throw std::invalid_argument("VelocityLawConfig.max_angular_speed_rad_s must be > 0");
  }
  if (!positive(cfg.max_angular_accel_rad_s2)) {
    throw std::invalid_argument("VelocityLawConfig.max_angular_accel_rad_s2 must be > 0");
  }
  if (!positive(cfg.reach_tolerance_mm)) throw std::invalid_argument("VelocityLawConfig.reach_tolerance_mm must be > 0");
  if (!positive(cfg.max_state_age_s)) throw std::invalid_argument("VelocityLawConfig.max_state_age_s must be > 0");
  if (!std::isfinite(cfg.max_path_age_s) || cfg.max_path_age_s < 0) {
    throw std::invalid_argument("VelocityLawConfig.max_path_age_s must be >= 0");
  }
  dt_ = 1.0 / cfg.control_rate_hz;
}

void VelocityLaw::reset() noexcept {
  last_ = Twist{};
  have_seg_start_ = false;
  seg_start_.setZero();
}

MotionCommand VelocityLaw::brake(MotionStatus why) noexcept {
  MotionCommand c;
  c.status = why;
  // Toward zero by at most one cycle's acceleration (exactly zero once within it).
  c.twist.linear_mm_s = step_toward(last_.linear_mm_s, Vec3::Zero(), cfg_.max_accel_mm_s2 * dt_, kLimitAccel, c.limits);
  c.twist.angular_rad_s =
      step_toward(last_.angular_rad_s, Vec3::Zero(), cfg_.max_angular_accel_rad_s2 * dt_, kLimitAngularAccel, c.limits);
  if (!c.twist.linear_mm_s.allFinite() || !c.twist.angular_rad_s.allFinite()) c.twist = Twist{};
  last_ = c.twist;
  return c;
}

MotionCommand VelocityLaw::step(const Transform& tool, double tool_t_s, double now_s, LookaheadBuffer& buf) noexcept {
  if (!valid_pose(tool) || !std::isfinite(tool_t_s) || !std::isfinite(now_s)) {
    MotionCommand c;
    c.status = MotionStatus::invalid_input;
    last_ = Twist{};
    return c;
  }
  const Vec3 p = tool.translation();
  if (!have_seg_start_) {
    seg_start_ = p;
    have_seg_start_ = true;
  }
  if (now_s - tool_t_s > cfg_.max_state_age_s) return brake(MotionStatus::stale_state);
  if (cfg_.max_path_age_s > 0 && !(now_s - buf.newest_t_s() <= cfg_.max_path_age_s)) {
    return brake(MotionStatus::stale_path);
  }

  // Pop the targets reached or passed.
  int popped = 0;
  while (const PathPoint* f = buf.front()) {
    const Vec3 q = f->target.translation();
    bool done = (q - p).norm() <= cfg_.reach_tolerance_mm;
    if (!done) {
      const Vec3 seg = q - seg_start_;
      done = seg.norm() > 1e-9 && (p - q).dot(seg) >= 0;
    }
    if (!done) break;
    seg_start_ = q;
    buf.pop();
    ++popped;
  }
  if (buf.empty()) {
    MotionCommand c = brake(MotionStatus::buffer_dry);
    c.popped = popped;
    return c;
  }

  MotionCommand c;
  c.status = MotionStatus::tracking;
  c.popped = popped;
  const PathPoint& tgt = *buf.front();
  const Vec3 q = tgt.target.translation();
  const Vec3 d = q - p;
  const double dist = d.norm();  // > reach tolerance > 0
  const Vec3 dir = d / dist;
  c.distance_mm = dist;
  const Vec3 seg = q - seg_start_;
  const double seg_n = seg.norm();
  c.cross_track_mm = seg_n > 1e-9 ? (d - d.dot(seg / seg_n) * (seg / seg_n)).norm() : 0.0;

  // eq. 18-19: toward the target at delta; capped so the tool can stop at the last target.
  double speed = cfg_.travel_speed_mm_s;
  const double remaining = dist + buf.span_mm();
  const double v_end = std::sqrt(2.0 * cfg_.max_accel_mm_s2 * remaining);
  if (v_end < speed) {
    speed = v_end;
    c.limits = static_cast<std::uint8_t>(c.limits | kLimitEnd);
  }
  Vec3 v = speed * dir;

  // eq. 20-21 with axis-angle: rotate from R to R_(i+1) in the time the translation takes.
  const Mat3 dr = tgt.target.linear() * tool.linear().transpose();
  const Vec3 rv = rotation_vector_from_matrix(dr);
  c.angle_rad = rv.norm();
  const double t_arrive = std::max(dist / std::max(speed, 1e-9), 2.0 * dt_);
  Vec3 w = rv / t_arrive;
  const double wn = w.norm();
  if (wn > cfg_.max_angular_speed_rad_s) {
    const double k = cfg_.max_angular_speed_rad_s / wn;
    w *= k;
    if (cfg_.synchronize) v *= k;
    c.limits = static_cast<std::uint8_t>(c.limits | kLimitAngular);
  }
  v = clamp_norm(v, cfg_.max_speed_mm_s, kLimitSpeed, c.limits);
  w = clamp_norm(w, cfg_.max_angular_speed_rad_s, kLimitAngular, c.limits);

  // Acceleration: change per cycle. prev and want are both inside the speed balls, so the
  // result is too (convexity).
  c.twist.linear_mm_s = step_toward(last_.linear_mm_s, v, cfg_.max_accel_mm_s2 * dt_, kLimitAccel, c.limits);
  c.twist.angular_rad_s = step_toward(last_.angular_rad_s, w, cfg_.max_angular_accel_rad_s2 * dt_, kLimitAngularAccel,
                                      c.limits);
  if (!c.twist.linear_mm_s.allFinite() || !c.twist.angular_rad_s.allFinite()) {
    c.twist = Twist{};
    c.status = MotionStatus::invalid_input;
  }
  last_ = c.twist;
  return c;
}

}  // namespace seamtrack
