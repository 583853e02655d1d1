#include "seamtrack/core/waypoint_move.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace seamtrack {
namespace {

VelocityLawConfig with_speed(VelocityLawConfig c, double speed_mm_s) {
  c.travel_speed_mm_s = std::min(speed_mm_s, c.max_speed_mm_s);
  c.max_path_age_s = 0;  // every waypoint is there from the start: no path stream to go stale
  return c;
}

bool finite_pose(const Transform& t) { return t.matrix().allFinite(); }

}  // namespace

const char* to_string(MoveStatus s) {
  switch (s) {
    case MoveStatus::idle: return "idle";
    case MoveStatus::moving: return "moving";
    case MoveStatus::settling: return "settling";
    case MoveStatus::arrived: return "arrived";
    case MoveStatus::failed: return "failed";
  }
  return "?";
}

WaypointMove::WaypointMove(const VelocityLawConfig& law, const WaypointMoveConfig& cfg, std::size_t capacity)
    : cfg_(cfg),
      cruise_(with_speed(law, cfg.speed_mm_s)),
      settle_(with_speed(law, cfg.settle_speed_mm_s)),
      buffer_(capacity) {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(cfg.speed_mm_s) || !positive(cfg.settle_speed_mm_s) || !positive(cfg.in_position_mm) ||
      !positive(cfg.in_position_rad) || !positive(cfg.rest_speed_mm_s) || !positive(cfg.rest_s))
    throw std::invalid_argument("waypoint move: speeds, in-position tolerances, rest_s and rest_speed_mm_s must be > 0");
  if (cfg.max_settles < 0) throw std::invalid_argument("waypoint move: max_settles must be >= 0");
  if (!positive(law.control_rate_hz)) throw std::invalid_argument("waypoint move: the law's control rate must be > 0");
  rest_cycles_ = std::max(1, static_cast<int>(std::ceil(cfg.rest_s * law.control_rate_hz - 1e-9)));
  rest_motion_mm_ = cfg.rest_speed_mm_s / law.control_rate_hz;
  if (cfg.in_position_mm <= law.reach_tolerance_mm)
    throw std::invalid_argument("waypoint move: in_position_mm (" + std::to_string(cfg.in_position_mm) +
                                ") must exceed the law's reach_tolerance_mm (" + std::to_string(law.reach_tolerance_mm) +
                                ")");
}

bool WaypointMove::start(std::span<const Transform> waypoints) noexcept {
  buffer_.clear();
  settles_ = 0;
  rest_ = 0;
  stale_ = 0;
  have_last_ = false;
  if (waypoints.empty() || waypoints.size() > buffer_.capacity()) {
    status_ = MoveStatus::failed;
    fail_reason_ = MotionStatus::invalid_input;
    return false;
  }
  double s = 0;
  for (std::size_t i = 0; i < waypoints.size(); ++i) {
    if (!finite_pose(waypoints[i])) {
      buffer_.clear();
      status_ = MoveStatus::failed;
      fail_reason_ = MotionStatus::invalid_input;
      return false;
    }
    if (i > 0) s += (waypoints[i].translation() - waypoints[i - 1].translation()).norm();
    PathPoint p;
    p.s_mm = s;
    p.path = waypoints[i];
    p.target = waypoints[i];
    buffer_.push(p);
  }
  goal_ = waypoints.back();
  goal_s_ = s;
  cruise_.reset();
  settle_.reset();
  law_ = &cruise_;
  status_ = MoveStatus::moving;
  return true;
}

void WaypointMove::push_goal() noexcept {
  buffer_.clear();
  PathPoint p;
  p.s_mm = goal_s_;
  p.path = goal_;
  p.target = goal_;
  buffer_.push(p);
}

MoveStatus WaypointMove::step(const Transform& tool, double tool_t_s, double now_s, Twist& out) noexcept {
  out = Twist{};
  if (status_ != MoveStatus::moving && status_ != MoveStatus::settling) return status_;
  const MotionCommand c = law_->step(tool, tool_t_s, now_s, buffer_);
  if (c.status == MotionStatus::invalid_input) {
    status_ = MoveStatus::failed;
    fail_reason_ = c.status;
    return status_;
  }
  out = c.twist;
  if (c.status == MotionStatus::stale_state) {
    // An old pose says nothing of where the tool is: never at rest or in position on it.
    // The law decelerates; a state that stays stale fails the move.
    rest_ = 0;
    if (++stale_ >= rest_cycles_) {
      status_ = MoveStatus::failed;
      fail_reason_ = c.status;
    }
    return status_;
  }
  stale_ = 0;
  const Vec3 p = tool.translation();
  const bool still = have_last_ && (p - last_p_).norm() < rest_motion_mm_;
  last_p_ = p;
  have_last_ = true;
  rest_ = buffer_.empty() && c.standstill() && still ? rest_ + 1 : 0;
  if (rest_ < rest_cycles_) return status_;

  // At rest after the last waypoint: in position, or fly it again slowly.
  const bool in_position = (p - goal_.translation()).norm() <= cfg_.in_position_mm &&
                           rotation_angle_between(tool.linear(), goal_.linear()) <= cfg_.in_position_rad;
  if (in_position) {
    status_ = MoveStatus::arrived;
    return status_;
  }
  if (settles_ >= cfg_.max_settles) {
    status_ = MoveStatus::failed;
    fail_reason_ = MotionStatus::buffer_dry;
    return status_;
  }
  ++settles_;
  rest_ = 0;
  settle_.reset();
  law_ = &settle_;
  push_goal();
  status_ = MoveStatus::settling;
  return status_;
}

}  // namespace seamtrack
