#include "seamtrack/core/job_motion.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace seamtrack {

Transform workpiece_in_base(const Transform& base_T_tool, const Transform& tool_T_camera,
                            const Transform& camera_T_workpiece) {
  return base_T_tool * tool_T_camera * camera_T_workpiece;
}

Mat3 tool_attitude_in_workpiece(const Mat3& base_R_tool_taught, const Mat3& base_R_workpiece_taught) {
  return base_R_workpiece_taught.transpose() * base_R_tool_taught;
}

Mat3 tool_attitude_in_base(const Mat3& workpiece_R_tool, const Mat3& base_R_workpiece) {
  return base_R_workpiece * workpiece_R_tool;
}

Vec3 approach_point(const Vec3& start_mm, const Mat3& base_R_tool, double r_mm) {
  return start_mm - r_mm * base_R_tool.col(2);
}

TorchAngles torch_angles_at(const TorchAngles& before, const TorchAngles& after, double s_mm,
                            double s_change_mm, double blend_mm) noexcept {
  double w = 0;
  if (!(blend_mm > 0)) {
    w = s_mm < s_change_mm ? 0.0 : 1.0;
  } else {
    const double u = std::clamp((s_mm - (s_change_mm - 0.5 * blend_mm)) / blend_mm, 0.0, 1.0);
    w = 0.5 - 0.5 * std::cos(std::numbers::pi * u);
  }
  auto mix = [w](double a, double b) { return a + w * (b - a); };
  return TorchAngles{mix(before.travel_rad, after.travel_rad), mix(before.work_rad, after.work_rad),
                     mix(before.pitch_mm, after.pitch_mm)};
}

namespace {

bool finite_pose(const Transform& t) { return t.matrix().allFinite(); }

bool same_pose(const Transform& a, const Transform& b) {
  return (a.translation() - b.translation()).norm() < 1e-9 && rotation_angle_between(a.linear(), b.linear()) < 1e-9;
}

}  // namespace

double transit_height_mm(const Vec3& p, const TransitConfig& cfg) noexcept {
  const double n = cfg.up.norm();
  return n > 0 ? (p - cfg.plane_point_mm).dot(cfg.up) / n : 0.0;
}

std::vector<Transform> transit_waypoints(const Transform& from, const Transform& to, const TransitConfig& cfg) {
  if (!finite_pose(from) || !finite_pose(to)) throw std::invalid_argument("transit: a pose is not finite");
  if (!(cfg.lift_mm > 0) || !std::isfinite(cfg.lift_mm))
    throw std::invalid_argument("transit: lift_mm must be > 0 (got " + std::to_string(cfg.lift_mm) + ")");
  if (!std::isfinite(cfg.clearance_mm)) throw std::invalid_argument("transit: clearance_mm is not finite");
  if (!cfg.up.allFinite() || !(cfg.up.norm() > 1e-9) || !cfg.plane_point_mm.allFinite())
    throw std::invalid_argument("transit: the workpiece's up direction and plane point must be finite, up non-zero");
  const Vec3 up = cfg.up.normalized();
  // p raised along up to the clearance height when it is lower.
  auto raised = [&](const Vec3& p) { return Vec3(p + (cfg.clearance_mm - transit_height_mm(p, cfg)) * up); };

  const Mat3 r_from = from.linear();
  const Mat3 r_to = to.linear();
  const Vec3 lift = approach_point(from.translation(), r_from, cfg.lift_mm);
  const Vec3 approach = approach_point(to.translation(), r_to, cfg.lift_mm);

  std::vector<Transform> out;
  auto add = [&out](const Mat3& r, const Vec3& p) {
    const Transform t = make_transform(r, p);
    if (out.empty() || !same_pose(out.back(), t)) out.push_back(t);
  };
  add(r_from, lift);
  if (transit_height_mm(lift, cfg) < cfg.clearance_mm) add(r_to, raised(lift));
  if (transit_height_mm(approach, cfg) < cfg.clearance_mm) add(r_to, raised(approach));
  add(r_to, approach);
  return out;
}

const char* to_string(StartSearchStatus s) {
  switch (s) {
    case StartSearchStatus::forward: return "forward";
    case StartSearchStatus::backward: return "backward";
    case StartSearchStatus::found: return "found";
    case StartSearchStatus::not_found: return "not_found";
    case StartSearchStatus::no_stripe: return "no_stripe";
  }
  return "?";
}

StartPointSearch::StartPointSearch(const StartSearchConfig& cfg) : cfg_(cfg) {
  if (!(cfg.threshold > 0) || !std::isfinite(cfg.threshold))
    throw std::invalid_argument("start search: threshold must be > 0");
  if (!(cfg.max_travel_mm > 0) || !std::isfinite(cfg.max_travel_mm))
    throw std::invalid_argument("start search: max_travel_mm must be > 0");
  if (cfg.confirm_samples < 1) throw std::invalid_argument("start search: confirm_samples must be >= 1");
  if (cfg.max_invalid_samples < 1) throw std::invalid_argument("start search: max_invalid_samples must be >= 1");
}

void StartPointSearch::reset() noexcept {
  status_ = StartSearchStatus::forward;
  have_first_ = false;
  started_short_ = false;
  reversed_ = false;
  past_count_ = 0;
  invalid_ = 0;
  start_s_ = 0;
}

int StartPointSearch::direction() const noexcept {
  switch (status_) {
    case StartSearchStatus::forward: return 1;
    case StartSearchStatus::backward: return -1;
    default: return 0;
  }
}

StartSearchStatus StartPointSearch::update(double s_mm, bool valid, double segment_mm) noexcept {
  if (status_ != StartSearchStatus::forward && status_ != StartSearchStatus::backward) return status_;
  if (!std::isfinite(s_mm)) {
    status_ = StartSearchStatus::no_stripe;  // no position: nothing can be located; stop
    return status_;
  }
  if (!valid || !std::isfinite(segment_mm) || segment_mm < 0) {
    if (++invalid_ >= cfg_.max_invalid_samples) status_ = StartSearchStatus::no_stripe;
    return status_;
  }
  invalid_ = 0;

  if (!have_first_) {
    // Not past the threshold: the start lies ahead along Gamma; already past: behind.
    have_first_ = true;
    origin_s_ = s_mm;
    started_short_ = beyond(segment_mm);
    status_ = started_short_ ? StartSearchStatus::backward : StartSearchStatus::forward;
    before_s_ = s_mm;
    before_len_ = segment_mm;
    return status_;
  }

  const bool crossed = beyond(segment_mm) != started_short_;
  if (crossed) {
    if (past_count_ == 0) {
      first_past_s_ = s_mm;
      first_past_len_ = segment_mm;
    }
    if (++past_count_ >= cfg_.confirm_samples) {
      // Where the length passes the threshold, linearly between the bracketing samples.
      const double den = before_len_ - first_past_len_;
      const double u = std::abs(den) > 1e-12 ? std::clamp((before_len_ - cfg_.threshold) / den, 0.0, 1.0) : 0.5;
      start_s_ = before_s_ + u * (first_past_s_ - before_s_);
      status_ = StartSearchStatus::found;
    }
    return status_;
  }
  past_count_ = 0;
  before_s_ = s_mm;
  before_len_ = segment_mm;

  // Scanned max_travel on this side: the other side, then give up.
  const double travelled = (s_mm - origin_s_) * direction();
  if (travelled > cfg_.max_travel_mm) {
    if (!reversed_) {
      reversed_ = true;
      status_ = status_ == StartSearchStatus::forward ? StartSearchStatus::backward : StartSearchStatus::forward;
    } else {
      status_ = StartSearchStatus::not_found;
    }
  }
  return status_;
}

}  // namespace seamtrack
