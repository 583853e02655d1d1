#include "seamtrack/sim/sim_robot.hpp"

#include "seamtrack/sim/random.hpp"

#include <algorithm>
#include <cmath>

namespace seamtrack::sim {
namespace {

Vec3 clamp_norm(const Vec3& v, double max) {
  const double n = v.norm();
  return (n > max && n > 0) ? Vec3(v * (max / n)) : v;
}

bool finite(const hal::Twist& t) { return t.linear_mm_s.allFinite() && t.angular_rad_s.allFinite(); }

constexpr std::uint64_t kNoiseStream = 0x726f626f74ULL;  // "robot"

}  // namespace

SimRobotParams SimRobotParams::from_config(const config::RobotConfig& rc, std::uint64_t seed) {
  SimRobotParams p;
  if (rc.sim) {
    p.lag_s = rc.sim->lag_s;
    p.dead_time_s = rc.sim->dead_time_s;
    p.state_rate_hz = rc.sim->state_rate_hz;
    p.pose_noise_mm = rc.sim->pose_noise_mm;
  }
  p.max_linear_speed_mm_s = rc.max_linear_speed_mm_s;
  p.max_angular_speed_rad_s = rc.max_angular_speed_rad_s;
  p.max_linear_accel_mm_s2 = rc.max_linear_accel_mm_s2;
  p.seed = seed;
  return p;
}

SimRobot::SimRobot(const SimRobotParams& p, hal::Clock& clock, const FaultSchedule& faults,
                   const Transform& start_pose)
    : p_(p), clock_(clock), faults_(faults), t_(clock.now_s()), pose_(start_pose) {
  next_publish_s_ = t_;
}

hal::StartupStatus SimRobot::connect() {
  std::lock_guard lk(m_);
  connected_ = true;
  return hal::StartupStatus::success();
}

hal::Twist SimRobot::command_at_locked(double t_eff) const noexcept {
  while (cmd_count_ > 0 && cmds_[cmd_head_].t_s <= t_eff) {
    active_ = cmds_[cmd_head_];
    has_active_ = true;
    cmd_head_ = (cmd_head_ + 1) % kCmdRing;
    --cmd_count_;
  }
  if (has_active_ && t_eff - active_.t_s <= p_.command_hold_s) return active_.twist;
  return hal::Twist{};
}

void SimRobot::publish_locked(double t_tick) const noexcept {
  if (!connected_ || faults_.active(FaultType::robot_link_loss, t_tick)) return;
  Transform measured = pose_;
  if (p_.pose_noise_mm > 0) {
    const std::uint64_t i = publish_count_ * 3;
    measured.translation() += p_.pose_noise_mm * Vec3(gaussian(p_.seed, kNoiseStream, i),
                                                      gaussian(p_.seed, kNoiseStream, i + 1),
                                                      gaussian(p_.seed, kNoiseStream, i + 2));
  }
  published_.sequence = ++publish_count_;
  published_.t_s = t_tick;
  published_.base_T_tool = measured;
  published_.link = hal::RobotLink::connected;
  has_published_ = true;
}

void SimRobot::advance_locked(double t) const noexcept {
  const double step = p_.step_s;
  while (t_ + step <= t + 1e-12) {
    // Publish every tick that falls in this step, with the pose at its start.
    while (p_.state_rate_hz > 0 && next_publish_s_ <= t_ + 1e-12) {
      publish_locked(next_publish_s_);
      next_publish_s_ += 1.0 / p_.state_rate_hz;
    }
    const hal::Twist c = command_at_locked(t_ - p_.dead_time_s);
    const double k = p_.lag_s > 0 ? std::min(1.0, step / p_.lag_s) : 1.0;
    const Vec3 dv = clamp_norm((c.linear_mm_s - vel_.linear_mm_s) * k, p_.max_linear_accel_mm_s2 * step);
    const Vec3 dw = clamp_norm((c.angular_rad_s - vel_.angular_rad_s) * k, p_.max_angular_accel_rad_s2 * step);
    vel_.linear_mm_s = clamp_norm(vel_.linear_mm_s + dv, p_.max_linear_speed_mm_s);
    vel_.angular_rad_s = clamp_norm(vel_.angular_rad_s + dw, p_.max_angular_speed_rad_s);
    pose_.translation() += vel_.linear_mm_s * step;
    const Vec3 rv = vel_.angular_rad_s * step;
    if (rv.squaredNorm() > 0) pose_.linear() = (matrix_from_rotation_vector(rv) * pose_.linear()).eval();
    t_ += step;
    if (!deviation_applied_) {
      if (const Fault* f = faults_.active(FaultType::robot_deviation, t_)) {
        // Off the commanded path: sideways, along the tool's Y axis.
        pose_.translation() += f->mm * pose_.linear().col(1);
        deviation_applied_ = true;
      }
    }
  }
}

bool SimRobot::latest_state(hal::RobotState& out) const noexcept {
  std::lock_guard lk(m_);
  advance_locked(clock_.now_s());
  if (!has_published_) return false;
  out = published_;
  if (faults_.active(FaultType::robot_link_loss, clock_.now_s())) out.link = hal::RobotLink::disconnected;
  return true;
}

hal::CommandStatus SimRobot::send_twist(const hal::Twist& cmd, double t_s) noexcept {
  if (!finite(cmd) || !std::isfinite(t_s)) return hal::CommandStatus::rejected;
  if (cmd.linear_mm_s.norm() > p_.max_linear_speed_mm_s * (1 + 1e-9) ||
      cmd.angular_rad_s.norm() > p_.max_angular_speed_rad_s * (1 + 1e-9)) {
    return hal::CommandStatus::rejected;
  }
  std::lock_guard lk(m_);
  if (!connected_ || faults_.active(FaultType::robot_link_loss, t_s)) return hal::CommandStatus::link_down;
  advance_locked(t_s);
  if (cmd_count_ == kCmdRing) {  // drop the oldest waiting command
    cmd_head_ = (cmd_head_ + 1) % kCmdRing;
    --cmd_count_;
  }
  cmds_[(cmd_head_ + cmd_count_) % kCmdRing] = Cmd{t_s, cmd};
  ++cmd_count_;
  return hal::CommandStatus::ok;
}

hal::CommandStatus SimRobot::stop(double t_s) noexcept { return send_twist(hal::Twist{}, t_s); }

hal::RobotLink SimRobot::link() const noexcept {
  std::lock_guard lk(m_);
  if (!connected_) return hal::RobotLink::disconnected;
  return faults_.active(FaultType::robot_link_loss, clock_.now_s()) ? hal::RobotLink::disconnected
                                                                    : hal::RobotLink::connected;
}

Transform SimRobot::true_pose_at(double t) const noexcept {
  std::lock_guard lk(m_);
  advance_locked(t);
  Transform p = pose_;
  const double dt = t - t_;  // less than one step
  if (dt > 0) p.translation() += vel_.linear_mm_s * dt;
  return p;
}

Transform SimRobot::true_pose_now() const noexcept { return true_pose_at(clock_.now_s()); }

hal::Twist SimRobot::velocity() const noexcept {
  std::lock_guard lk(m_);
  advance_locked(clock_.now_s());
  return vel_;
}

}  // namespace seamtrack::sim
