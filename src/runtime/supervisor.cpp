#include "seamtrack/runtime/supervisor.hpp"

#include <algorithm>
#include <cmath>

namespace seamtrack::runtime {
namespace {
constexpr double kRadToDeg = 57.29577951308232;
}

const char* to_string(SafetyFault f) {
  switch (f) {
    case SafetyFault::none: return "none";
    case SafetyFault::camera_timeout: return "camera_timeout";
    case SafetyFault::camera_error: return "camera_error";
    case SafetyFault::camera_disconnected: return "camera_disconnected";
    case SafetyFault::invalid_frames: return "invalid_frames";
    case SafetyFault::buffer_empty: return "buffer_empty";
    case SafetyFault::robot_deviation: return "robot_deviation";
    case SafetyFault::robot_state_stale: return "robot_state_stale";
    case SafetyFault::robot_link_lost: return "robot_link_lost";
    case SafetyFault::heartbeat_missed: return "heartbeat_missed";
    case SafetyFault::welder_fault: return "welder_fault";
    case SafetyFault::command_invalid: return "command_invalid";
    case SafetyFault::command_rejected: return "command_rejected";
    case SafetyFault::tracking_fault: return "tracking_fault";
    case SafetyFault::stop_requested: return "stop_requested";
  }
  return "?";
}

const char* flag_of(SafetyFault f) {
  switch (f) {
    case SafetyFault::camera_timeout:
    case SafetyFault::camera_error:
    case SafetyFault::camera_disconnected:
    case SafetyFault::invalid_frames:
    case SafetyFault::buffer_empty: return "Flag_cam";
    case SafetyFault::robot_deviation:
    case SafetyFault::robot_state_stale:
    case SafetyFault::robot_link_lost: return "Flag_R";
    default: return "other";
  }
}

const char* to_string(WatchedThread t) {
  switch (t) {
    case WatchedThread::capture: return "capture";
    case WatchedThread::extraction: return "extraction";
    case WatchedThread::planner: return "planner";
    case WatchedThread::motion: return "motion";
    case WatchedThread::count: break;
  }
  return "?";
}

SupervisorConfig SupervisorConfig::from_cell(const config::CellConfig& cell) {
  SupervisorConfig c;
  const config::SafetyConfig& s = cell.safety;
  if (cell.tracking.control_rate_hz > 0) c.period_s = 1.0 / cell.tracking.control_rate_hz;
  c.camera_timeout_s = s.camera_timeout_s;
  // The invalid frames' bound is a time in the config: its count of frames follows from the
  // camera's rate (at least one).
  const double fps = cell.camera.frame_rate_hz > 0 ? cell.camera.frame_rate_hz : 30;
  c.max_invalid_frames = std::max(1, static_cast<int>(std::ceil(s.max_invalid_s * fps - 1e-9)));
  c.max_deviation_mm = s.max_deviation_mm;
  c.max_deviation_rad = s.max_deviation_rad;
  c.robot_state_timeout_s = s.robot_state_timeout_s;
  c.heartbeat_timeout_s = s.heartbeat_timeout_s;
  c.max_speed_mm_s = cell.robot.max_linear_speed_mm_s;
  c.max_angular_rad_s = cell.robot.max_angular_speed_rad_s;
  c.flight_recorder_cycles = static_cast<std::size_t>(std::max(1, s.flight_recorder_cycles));
  return c;
}

SupervisorLogic::SupervisorLogic(const SupervisorConfig& cfg) : cfg_(cfg), ring_(std::max<std::size_t>(1, cfg.flight_recorder_cycles)) {}

void SupervisorLogic::reset() noexcept {
  have_expected_ = false;
  last_seq_ = 0;
  active_since_s_ = -1;
  dev_mm_ = dev_rad_ = 0;
}

void SupervisorLogic::update_expected(const SupervisorInputs& in) noexcept {
  if (!in.have_state || !in.tool.matrix().allFinite()) return;
  if (!have_expected_) {
    expected_ = in.tool;
    have_expected_ = true;
    last_seq_ = in.state_sequence;
    last_state_t_ = in.state_t_s;
    return;
  }
  if (in.state_sequence == last_seq_) return;
  const double dt = std::clamp(in.state_t_s - last_state_t_, 0.0, 0.1);
  last_seq_ = in.state_sequence;
  last_state_t_ = in.state_t_s;
  // Predict with the command in effect, then compare with what the robot says.
  Transform predicted = expected_;
  if (in.have_command && in.cmd_linear_mm_s.allFinite() && in.cmd_angular_rad_s.allFinite()) {
    predicted.translation() += in.cmd_linear_mm_s * dt;
    const Vec3 rv = in.cmd_angular_rad_s * dt;
    if (rv.squaredNorm() > 0) predicted.linear() = (matrix_from_rotation_vector(rv) * predicted.linear()).eval();
  }
  dev_mm_ = (in.tool.translation() - predicted.translation()).norm();
  dev_rad_ = rotation_angle_between(in.tool.linear(), predicted.linear());
  // Pull the expectation toward the measurement: the robot's lag and dead time never add up.
  const double k = cfg_.expected_time_constant_s > 0 ? std::min(1.0, dt / cfg_.expected_time_constant_s) : 1.0;
  expected_ = interpolate(predicted, in.tool, k);
}

SafetyFault SupervisorLogic::check(const SupervisorInputs& in) noexcept {
  // Watched from the start of the job until it has finished; a job that stopped on its own
  // fault (phase fault) is still watched, so that the specific reason wins.
  if (in.phase == JobPhase::idle || in.phase == JobPhase::finished) {
    active_since_s_ = -1;
    return SafetyFault::none;
  }
  if (active_since_s_ < 0) active_since_s_ = in.now_s;
  for (int i = 0; i < static_cast<int>(WatchedThread::count); ++i) {
    if (in.beat_s[i] >= 0 && !(in.now_s - in.beat_s[i] <= cfg_.heartbeat_timeout_s)) {
      missed_ = static_cast<WatchedThread>(i);
      return SafetyFault::heartbeat_missed;
    }
  }
  if (in.welder_fault) return SafetyFault::welder_fault;
  // Flag_R.
  if (!in.link_up || in.command_link_down) return SafetyFault::robot_link_lost;
  if (in.have_state ? !(in.now_s - in.state_t_s <= cfg_.robot_state_timeout_s)
                    : !(in.now_s - active_since_s_ <= cfg_.robot_state_timeout_s)) {
    return SafetyFault::robot_state_stale;  // no state at all counts from the job's start
  }
  if (have_expected_ && (dev_mm_ > cfg_.max_deviation_mm || dev_rad_ > cfg_.max_deviation_rad)) {
    return SafetyFault::robot_deviation;
  }
  if (in.have_command) {
    const bool finite = in.cmd_linear_mm_s.allFinite() && in.cmd_angular_rad_s.allFinite();
    if (!finite || in.cmd_linear_mm_s.norm() > cfg_.max_speed_mm_s * (1 + 1e-9) ||
        in.cmd_angular_rad_s.norm() > cfg_.max_angular_rad_s * (1 + 1e-9)) {
      return SafetyFault::command_invalid;
    }
  }
  if (in.command_rejected) return SafetyFault::command_rejected;
  // Flag_cam.
  if (in.camera_disconnected) return SafetyFault::camera_disconnected;
  if (in.camera_errors_in_a_row >= cfg_.camera_errors_in_a_row) return SafetyFault::camera_error;
  if (!(in.now_s - (in.have_frame ? std::max(in.last_frame_s, active_since_s_) : active_since_s_) <=
        cfg_.camera_timeout_s)) {
    return SafetyFault::camera_timeout;  // no frame at all counts from the job's start
  }
  // A move sees no seam: its frames are watched for coming (above), not for the joint.
  if (in.phase != JobPhase::moving && in.invalid_in_a_row > cfg_.max_invalid_frames) return SafetyFault::invalid_frames;
  if (in.arc_on && in.phase == JobPhase::tracking && in.buffer_size == 0) return SafetyFault::buffer_empty;
  if (in.tracking_fault) return SafetyFault::tracking_fault;
  return SafetyFault::none;
}

SafetyFault SupervisorLogic::step(const SupervisorInputs& in) noexcept {
  update_expected(in);
  const SafetyFault f = check(in);
  record(in, f);
  return f;
}

void SupervisorLogic::record(const SupervisorInputs& in, SafetyFault f) noexcept {
  FlightRecord& r = ring_[head_];
  r = FlightRecord{};
  r.t_s = in.now_s;
  r.phase = in.phase;
  r.arc_on = in.arc_on;
  r.frame_age_s = in.have_frame ? in.now_s - in.last_frame_s : -1;
  r.invalid_in_a_row = in.invalid_in_a_row;
  r.buffer_size = static_cast<std::uint32_t>(std::min<std::size_t>(in.buffer_size, 0xffffffffu));
  if (in.have_state) {
    for (int i = 0; i < 3; ++i) r.tool_mm[i] = in.tool.translation()[i];
    r.state_age_s = in.now_s - in.state_t_s;
  }
  r.deviation_mm = dev_mm_;
  r.deviation_deg = dev_rad_ * kRadToDeg;
  if (in.have_command) {
    r.cmd_speed_mm_s = in.cmd_linear_mm_s.norm();
    r.cmd_angular_deg_s = in.cmd_angular_rad_s.norm() * kRadToDeg;
  }
  r.fault = f;
  head_ = (head_ + 1) % ring_.size();
  count_ = std::min(count_ + 1, ring_.size());
}

std::vector<FlightRecord> SupervisorLogic::flight_record() const {
  std::vector<FlightRecord> out;
  out.reserve(count_);
  const std::size_t start = (head_ + ring_.size() - count_) % ring_.size();
  for (std::size_t i = 0; i < count_; ++i) out.push_back(ring_[(start + i) % ring_.size()]);
  return out;
}

}  // namespace seamtrack::runtime
