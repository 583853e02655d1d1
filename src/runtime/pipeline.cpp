#include "seamtrack/runtime/pipeline.hpp"

#include "seamtrack/runtime/extraction.hpp"
#include "seamtrack/runtime/lockstep_clock.hpp"
#include "seamtrack/runtime/periodic.hpp"
#include "seamtrack/runtime/rt_thread.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <thread>
#include <cmath>
#include <optional>
#include <span>
#include <stdexcept>

namespace seamtrack::runtime {
namespace {

std::int64_t steady_ns() noexcept {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

bool finite(const Twist& t) noexcept { return t.linear_mm_s.allFinite() && t.angular_rad_s.allFinite(); }

// A groove's plates parallel within 2 deg and offset by more than this at the groove: hi-lo.
constexpr double kParallelSin = 0.0349;
constexpr double kHiLoPx = 4.0;

Vec3 clamp_norm(const Vec3& v, double max) noexcept {
  const double n = v.norm();
  return n > max ? Vec3(v * (max / n)) : v;
}

}  // namespace

const char* to_string(PipelineState s) {
  switch (s) {
    case PipelineState::idle: return "IDLE";
    case PipelineState::approach: return "APPROACH";
    case PipelineState::tracking: return "TRACKING";
    case PipelineState::finishing: return "FINISHING";
    case PipelineState::finished: return "FINISHED";
    case PipelineState::fault: return "FAULT";
    case PipelineState::moving: return "MOVING";
    case PipelineState::searching: return "SEARCHING";
  }
  return "?";
}

const char* to_string(PipelineFault f) {
  switch (f) {
    case PipelineFault::none: return "none";
    case PipelineFault::camera_disconnected: return "camera_disconnected";
    case PipelineFault::robot_link_lost: return "robot_link_lost";
    case PipelineFault::no_seam_found: return "no_seam_found";
    case PipelineFault::seam_lost: return "seam_lost";
    case PipelineFault::rt_setup_failed: return "rt_setup_failed";
    case PipelineFault::safety_stop: return "safety_stop";
    case PipelineFault::move_failed: return "move_failed";
    case PipelineFault::start_not_found: return "start_not_found";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------

static SensorModel roi_sensor(const config::CellConfig& cell) {
  Intrinsics in = cell.calibration.intrinsics;
  in.cx_px -= cell.camera.roi.x_px;
  in.cy_px -= cell.camera.roi.y_px;
  return SensorModel(CameraModel(in, cell.calibration.distortion), cell.calibration.laser_plane,
                     cell.calibration.tool_T_camera);
}

PipelineConfig PipelineConfig::from_cell(const config::CellConfig& cell) {
  PipelineConfig c;
  c.cell = cell;
  c.joint = to_extract_joint(cell.joint.type);
  c.extractor = extractor_params(cell);
  const config::TrackingConfig& t = cell.tracking;
  c.pauta.window = t.pauta_window;
  c.pauta.k_sigma = t.pauta_k_sigma;
  c.path.downsample_mm = t.downsample_distance_mm;
  c.path.fit_neighbours = t.fit_neighbours;
  c.path.torch = TorchAngles{t.travel_angle_rad, t.work_angle_rad, t.pitch_mm};
  c.law.travel_speed_mm_s = t.travel_speed_mm_s;
  c.law.control_rate_hz = t.control_rate_hz;
  c.law.max_speed_mm_s = cell.robot.max_linear_speed_mm_s;
  c.law.max_accel_mm_s2 = cell.robot.max_linear_accel_mm_s2;
  c.law.max_angular_speed_rad_s = cell.robot.max_angular_speed_rad_s;
  c.law.max_state_age_s = cell.robot.state_timeout_s;
  // Path staleness is checked by MotionStage itself (off after the seam's end); the law's
  // own check stays off.
  c.law.max_path_age_s = 0;
  c.frame_timeout_s = cell.camera.frame_timeout_s;
  c.frame_buffers = static_cast<std::size_t>(std::max(2, cell.camera.buffer_count));
  c.supervisor = SupervisorConfig::from_cell(cell);
  return c;
}

/// How old the newest path point may be before the motion stage stops: the planner's
/// latency (Pauta's half window of frames, the fit's m kept points), the time the planner
/// needs to see the seam's end (end_invalid_s spanning end_gap_mm), and half a second.
static double max_path_age_s(const PipelineConfig& c) {
  const double fps = c.cell.camera.frame_rate_hz > 0 ? c.cell.camera.frame_rate_hz : 30;
  const double v = c.law.travel_speed_mm_s > 0 ? c.law.travel_speed_mm_s : 8;
  return (c.pauta.window / 2 + 2) / fps + c.end_invalid_s +
         ((c.path.fit_neighbours + 2) * c.path.downsample_mm + c.end_gap_mm + 2) / v + 0.5;
}

// ---------------------------------------------------------------------------------------
// Extraction

ExtractionStage::ExtractionStage(const PipelineConfig& cfg, int width, int height)
    : sensor_(roi_sensor(cfg.cell)),
      extractor_(cfg.joint, width, height, cfg.extractor, sensor_),
      max_extrapolation_s_(cfg.pose_extrapolation_s),
      auto_exposure_(cfg.cell.camera.auto_exposure.enabled),
      // Beside the stripe: clear of its core and of a halo 3x as wide.
      beside_px_(std::max(8, static_cast<int>(std::lround(2.0f * cfg.extractor.line.expected_fwhm_px)) + 4)),
      exposure_(extract::ExposureParams{cfg.cell.camera.exposure_s, cfg.cell.camera.auto_exposure.min_exposure_s,
                                        cfg.cell.camera.auto_exposure.target_gray}) {}

bool ExtractionStage::lit_where_stripe_was(const GrayView& view, const extract::CenterLine* line) const noexcept {
  if (stripe_sample_count_ == 0 || view.data == nullptr) return false;
  int lit = 0, missing = 0;
  for (int i = 0; i < stripe_sample_count_; ++i) {
    const auto [u, v] = stripe_samples_[static_cast<std::size_t>(i)];
    if (u < 0 || u >= view.width) continue;
    // Only where the stripe is missing now: a stripe that ends at the plates' end is dark there.
    if (line != nullptr && u < line->width && line->ok(u)) continue;
    ++missing;
    int best = 0;
    for (int y = std::max(0, v - kBlindRows); y <= std::min(view.height - 1, v + kBlindRows); ++y)
      best = std::max(best, static_cast<int>(view.data[static_cast<std::size_t>(y) * static_cast<std::size_t>(view.stride) +
                                                        static_cast<std::size_t>(u)]));
    lit += best >= kBlindGray ? 1 : 0;
  }
  return 2 * missing >= stripe_sample_count_ && lit >= kBlindLitShare * missing;
}

std::optional<Vec3> ExtractionStage::expected_joint_mm(const LaserPlane& laser) const noexcept {
  Vec3 c, t;
  if (!joint_mm_.fit_line(kJointFitMm, c, t)) return std::nullopt;
  const std::optional<double> u = laser.line_parameter(c, t);
  if (!u || std::abs(*u - (joint_mm_.at(0) - c).dot(t)) > kJointAheadMm) return std::nullopt;
  return c + *u * t;
}

SeamMsg ExtractionStage::process(const Frame& frame, PoseHistory& poses) noexcept {
  const std::int64_t t0 = steady_ns();
  SeamMsg m;
  m.sequence = frame.sequence;
  m.t_s = frame.t_s;
  const GrayView view{frame.image.data(), frame.image.width, frame.image.height, frame.image.stride};
  const extract::ExtractResult& r = extractor_.process(view);
  last_ = &r;
  m.stripe_length_px = static_cast<double>(r.features.total_length_px);
  m.extracted = r.valid;
  if (!r.valid && r.line != nullptr && r.line->width > 0) {
    int corrupt = 0;
    for (const extract::ColumnState c : r.line->state) corrupt += c == extract::ColumnState::corrupt ? 1 : 0;
    m.unreadable = 2 * corrupt >= r.line->width;
  }
  if (!r.valid) {
    m.blinded = lit_where_stripe_was(view, r.line);
  } else if (r.line != nullptr && r.line->valid_count > 0) {
    // Remember where this stripe lies: kBlindSamples of its columns, evenly spread.
    const extract::CenterLine& l = *r.line;
    int n = 0;
    const int span = l.u_max - l.u_min + 1;
    for (int i = 0; i < kBlindSamples && span > 0; ++i) {
      const int u = l.u_min + static_cast<int>(static_cast<long>(span) * i / kBlindSamples);
      if (!l.ok(u)) continue;
      stripe_samples_[static_cast<std::size_t>(n++)] = {u, static_cast<int>(std::lround(l.v[static_cast<std::size_t>(u)]))};
    }
    stripe_sample_count_ = n;
  }
  bool new_seam_px = false;
  if (r.valid && r.seam_px.allFinite()) {
    // Where the stripe lies at the joint: a groove's bottom (its seam point Te_c is on the
    // line between the top edges, where no stripe is), the seam point otherwise.
    const Vec2* bottom = extractor_.joint() == extract::Joint::v_groove ? r.features.points.find("Te_b") : nullptr;
    last_seam_px_ = bottom != nullptr && bottom->allFinite() ? *bottom : r.seam_px;
    have_seam_px_ = true;
    new_seam_px = true;
  }
  // Where this frame's stripe is, or the last good one was; a garbage frame says nothing.
  if (auto_exposure_) {
    const int level = m.unreadable ? -1
                                   : extract::ExposureControl::level_beside(view, stripe_samples_.data(),
                                                                            stripe_sample_count_, beside_px_);
    (void)exposure_.update(level);
  }
  const std::optional<Transform> pose = poses.pose_at(frame.t_s, max_extrapolation_s_);
  if (pose) {
    const Transform base_T_cam = *pose * sensor_.tool_T_camera();
    m.has_pose = true;
    m.camera_mm = base_T_cam.translation();
    if (new_seam_px) {
      // The joint's point in the base frame (the ring expected_joint_mm continues).
      const Triangulated j = sensor_.pixel_to_camera(last_seam_px_);
      if (j.ok() && j.p.allFinite()) {
        m.joint_mm = base_T_cam * j.p;
        m.has_joint = true;
        joint_mm_.push(m.joint_mm, kJointSpacingMm);
        if (const std::optional<Vec3> x = expected_joint_mm(plane_in_base(sensor_.plane(), base_T_cam))) m.joint_mm = *x;
      }
    } else if (!r.valid && have_seam_px_ && r.line != nullptr && r.line->width > 0) {
      // Is the joint still under the laser line? The stripe near where the joint would be now
      // (it moves in the image as the torch turns: the last frame's pixel drifts off it).
      Vec2 c = last_seam_px_;
      if (const std::optional<Vec3> x = expected_joint_mm(plane_in_base(sensor_.plane(), base_T_cam))) {
        m.joint_mm = *x;
        m.has_joint = true;
        if (const std::optional<Vec2> px = sensor_.camera().project(base_T_cam.inverse() * *x)) c = *px;
      }
      const extract::CenterLine& l = *r.line;
      const int u0 = static_cast<int>(std::lround(c.x()));
      for (int u = std::max(0, u0 - kSeamCols); u <= std::min(l.width - 1, u0 + kSeamCols) && !m.stripe_at_seam; ++u)
        m.stripe_at_seam = l.ok(u) && std::abs(static_cast<double>(l.v[static_cast<std::size_t>(u)]) - c.y()) <= kSeamRows;
    }
    if (r.valid && r.has_3d && r.seam_cam_mm.allFinite()) {
      SeamPoint& p = m.point;
      p.t_s = frame.t_s;
      p.p_mm = base_T_cam * r.seam_cam_mm;
      p.camera_mm = m.camera_mm;
      p.has_camera = true;
      const bool groove = extractor_.joint() == extract::Joint::v_groove;
      const Vec2* a = r.features.points.find(groove ? "Te_l" : "p1");
      const Vec2* b = r.features.points.find(groove ? "Te_r" : "p2");
      // The sides give the surfaces' directions (MULTI eq. 13). A lap's p1 lies on the upper
      // sheet: its direction is taken from the sheet's edge, not from the root p0 (the face's
      // height would tilt the torch toward the upper sheet).
      const Vec2* a_from = extractor_.joint() == extract::Joint::lap ? r.features.points.find("edge") : nullptr;
      const Vec2* b_from = nullptr;
      // A groove's sides are the line between its two top edges, unless the plates are
      // parallel but offset at the groove (a hi-lo step, more than kHiLoPx): then that line
      // tilts (2 mm: 9 deg, the tool point 2.35 mm off at the 15 mm pitch) and the plates' own
      // direction is taken, either way from the groove centre.
      Vec2 a_out, b_out;
      if (groove && a != nullptr && b != nullptr) {
        const extract::FittedLine* f1 = r.features.lines.find("f1");
        const extract::FittedLine* f4 = r.features.lines.find("f4");
        const Vec2* c0 = r.features.points.find("Te_c");
        if (f1 != nullptr && f4 != nullptr && c0 != nullptr &&
            std::abs(f1->dir.x() * f4->dir.y() - f1->dir.y() * f4->dir.x()) < kParallelSin) {
          auto v_at = [](const extract::FittedLine& f, double u) {
            return std::abs(f.dir.x()) > 1e-9 ? f.point.y() + (u - f.point.x()) * f.dir.y() / f.dir.x() : f.point.y();
          };
          if (std::abs(v_at(*f1, c0->x()) - v_at(*f4, c0->x())) > kHiLoPx) {
            const Vec2 d = (f1->dir + f4->dir).normalized();
            a_out = *c0 - 50.0 * d;
            b_out = *c0 + 50.0 * d;
            a_from = b_from = c0;
            a = &a_out;
            b = &b_out;
          }
        }
      }
      auto side = [&](const Vec2* to, const Vec2* from, Vec3& out) {
        if (to == nullptr) return;
        const Triangulated t = sensor_.pixel_to_camera(*to);
        const Triangulated o = from != nullptr ? sensor_.pixel_to_camera(*from) : Triangulated{};
        if (t.ok() && from == nullptr) out = base_T_cam * t.p - p.p_mm;
        if (t.ok() && from != nullptr && o.ok()) out = base_T_cam.linear() * (t.p - o.p);
      };
      side(a, a_from, p.side_l);
      side(b, b_from, p.side_r);
      m.valid = true;
    }
  }
  m.proc_ns = steady_ns() - t0;
  return m;
}

// ---------------------------------------------------------------------------------------
// Planner

PlannerStage::PlannerStage(const PipelineConfig& cfg)
    : search_(cfg.search.has_value() && cfg.move_waypoints.empty()),
      gamma_(cfg.search ? cfg.search->gamma.normalized() : Vec3::UnitX()),
      pauta_(cfg.pauta),
      builder_(cfg.path),
      end_invalid_frames_(std::max(2, static_cast<int>(std::ceil(
                                          cfg.end_invalid_s * (cfg.cell.camera.frame_rate_hz > 0 ? cfg.cell.camera.frame_rate_hz : 30.0) -
                                          1e-9)))),
      end_gap_mm_(cfg.end_gap_mm),
      end_stripe_ratio_(cfg.end_stripe_ratio),
      shortening_ratio_(cfg.shortening_stripe_ratio),
      end_extend_max_mm_(std::max(0.0, cfg.end_extend_max_mm)),
      downsample_mm_(cfg.path.downsample_mm) {
  if (cfg.weld_end && !search_ && cfg.move_waypoints.empty()) {
    const PipelineConfig::WeldEnd& e = *cfg.weld_end;
    if (!e.at_mm.allFinite() || !e.direction.allFinite() || !(e.direction.norm() > 1e-9))
      throw std::invalid_argument("weld_end: the end point or its direction is zero or not finite");
    weld_end_ = PipelineConfig::WeldEnd{e.at_mm, e.direction.normalized()};
  }
}

int PlannerStage::drain(SpscQueue<PathMsg>& out, std::int64_t proc_ns) noexcept {
  int n = 0;
  SeamPoint f;
  while (pauta_.pop(f)) builder_.push(f);
  PathPoint p;
  while (builder_.pop(p)) {
    last_emitted_ = p;
    have_emitted_ = true;
    recent_.push(p.path.translation());
    PathMsg msg;
    msg.kind = PathMsg::kPoint;
    msg.point = p;
    msg.proc_ns = proc_ns;
    if (out.try_push(msg)) ++n;
  }
  return n;
}

int PlannerStage::process(const SeamMsg& m, SpscQueue<PathMsg>& out, std::int64_t proc_ns) noexcept {
  if (ended_) return 0;
  const std::int64_t t0 = steady_ns();
  if (search_) {
    // The start-point search: every frame placed by a measured pose is a sample (valid or
    // not: the stripe's length is what is watched); the motion stage runs the search.
    if (!m.has_pose) return 0;
    PathMsg msg;
    msg.kind = PathMsg::kSample;
    msg.s_mm = m.camera_mm.dot(gamma_);
    msg.length_px = m.unreadable ? -1.0 : m.stripe_length_px;
    msg.seam_valid = m.valid && m.point.p_mm.allFinite();
    if (msg.seam_valid) msg.seam_mm = m.point.p_mm;
    msg.proc_ns = proc_ns + (steady_ns() - t0);
    return out.try_push(msg) ? 1 : 0;
  }
  if (m.valid && weld_end_) {
    // Past the weld's end (x1): the path ends on the crossing, between the last seam point
    // and this one.
    const double past = (m.point.p_mm - weld_end_->at_mm).dot(weld_end_->direction);
    if (past >= 0) {
      if (have_valid_) {
        const double before = (last_point_.p_mm - weld_end_->at_mm).dot(weld_end_->direction);
        if (before < 0) {
          const double u = -before / (past - before);
          SeamPoint x = m.point;
          x.t_s = last_point_.t_s + u * (m.point.t_s - last_point_.t_s);
          x.p_mm = last_point_.p_mm + u * (m.point.p_mm - last_point_.p_mm);
          x.camera_mm = last_point_.camera_mm + u * (m.point.camera_mm - last_point_.camera_mm);
          pauta_.push(x);
        }
      }
      return finish(out, proc_ns + (steady_ns() - t0));
    }
  }
  if (m.valid) {
    last_point_ = m.point;
    invalid_all_ = 0;
    // The usual stripe length: the longest recent one (slowly forgetting), so that a stripe
    // that shortens toward the plates' end is measured against the full one.
    stripe_px_ = std::max(0.998 * stripe_px_, m.stripe_length_px);
    have_valid_ = true;
    invalid_run_ = 0;
    last_valid_camera_ = m.camera_mm;
    if (m.has_joint) {
      last_long_joint_ = m.joint_mm;  // the stripe crosses the joint here, by definition
      have_long_joint_ = true;
    }
    have_first_short_ = false;
    pauta_.push(m.point);
    return drain(out, proc_ns + (steady_ns() - t0));
  }
  // A stripe hidden by light (glare, a white-out) is not a short one: the plates go on.
  const bool short_stripe = !m.blinded && m.stripe_length_px < end_stripe_ratio_ * stripe_px_;
  // Extraction failures count toward the supervisor's limit, except a stripe that is
  // shortening (maybe the plates' end, judged below) and, before the seam's first point, any
  // readable frame (the torch placed before the plates' start sees no joint yet: the approach's
  // distance bound, no_seam_found, ends a search that finds none); a frame without a robot
  // pose is not the camera's failure.
  if (!m.extracted &&
      (m.unreadable || (have_valid_ && !(m.stripe_length_px < shortening_ratio_ * stripe_px_)))) {
    ++invalid_all_;
  } else if (!have_valid_) {
    invalid_all_ = 0;  // a readable frame ends a run of unreadable ones (no seam seen yet)
  }
  if (!have_valid_) return 0;
  // Where the laser line left the plates at the seam (measured_end): the last frame whose
  // stripe still crossed the joint, once a frame after it has not.
  if (m.has_pose && !m.unreadable && !m.blinded) {
    if (m.stripe_at_seam) {
      if (m.has_joint) {
        last_long_joint_ = m.joint_mm;
        have_long_joint_ = true;
      }
      have_first_short_ = false;
    } else if (!have_first_short_ && m.has_joint) {
      first_short_t_s_ = m.t_s;
      have_first_short_ = true;
    }
  }
  // The seam ends where the plates do: the stripe shortens and vanishes. An invalid frame
  // with a full stripe (spatter, a corrupt frame, a groove the extractor does not accept)
  // is not the end: the path then goes stale and the motion stage stops (seam_lost).
  if (!short_stripe) {
    invalid_run_ = 0;
    return 0;
  }
  ++invalid_run_;
  if (invalid_run_ >= end_invalid_frames_ && m.has_pose && (m.camera_mm - last_valid_camera_).norm() >= end_gap_mm_) {
    return end(out, proc_ns + (steady_ns() - t0), true);
  }
  return 0;
}

bool PlannerStage::measured_end(EndLine& c) const noexcept {
  if (!have_valid_ || !have_long_joint_ || !have_first_short_ || !(end_extend_max_mm_ > 0)) return false;
  // The tangent over the last 3 mm or more (all the points if they span less). A straight
  // continuation: a bend fitted to the last 10 mm (and the posture turned with it) was worse
  // on the bent V-groove (0.40 against 0.30 mm): the frames nearest the plates' end, half
  // off them, bias the last points.
  const std::optional<Vec3> dir = recent_.end_direction(3.0);
  if (!dir) return false;
  const Vec3& p0 = recent_.at(0);
  const Vec3 a = *dir;
  // The laser plane left the joint's line (a groove's bottom, the seam otherwise) after the
  // last frame whose stripe crossed it. The plates' end there is taken square to the seam: the
  // seam ends as far along it as that frame's joint point. (Not the midpoint to the first frame
  // without it: a groove's bottom is where its walls' lines cross, found a frame after the true
  // bottom has gone (docs/pipeline.md). Not the camera's travel: on a curved seam the camera,
  // 50 mm back and turning with the torch, moves at an angle to the seam's end; and a groove's
  // bottom leaves the tilted laser plane a plate-thickness-dependent distance from where its
  // top does.)
  const double d = std::min((last_long_joint_ - p0).dot(a), end_extend_max_mm_);
  if (!(d > 0.1)) return false;
  c.from = p0;
  c.direction = a;
  c.length_mm = d;
  c.t_s = std::max(last_emitted_.t_s, first_short_t_s_);
  return std::isfinite(c.t_s);
}

int PlannerStage::finish(SpscQueue<PathMsg>& out, std::int64_t proc_ns) noexcept {
  return end(out, proc_ns, false);
}

int PlannerStage::end(SpscQueue<PathMsg>& out, std::int64_t proc_ns, bool to_measured_end) noexcept {
  if (ended_) return 0;
  const std::int64_t t0 = steady_ns();
  ended_ = true;
  pauta_.flush();
  int n = drain(out, proc_ns);
  builder_.flush();
  n += drain(out, proc_ns + (steady_ns() - t0));
  // The plates' end: on from the path's last point to the measured end along its tangent,
  // with its posture (over at most end_extend_max_mm), in steps of the down-sampling distance.
  EndLine ec;
  if (to_measured_end && have_emitted_ && measured_end(ec)) {
    const Vec3 x_axis = last_emitted_.path.rotation().col(0);
    if (ec.direction.dot(x_axis) > 0.5) {
      const int steps = std::max(1, static_cast<int>(std::ceil(ec.length_mm / std::max(0.1, downsample_mm_))));
      const PathPoint from = last_emitted_;
      for (int i = 1; i <= steps; ++i) {
        const double u = static_cast<double>(i) / steps;
        const double sd = u * ec.length_mm;
        const Vec3 q = ec.from + sd * ec.direction;
        PathMsg msg;
        msg.kind = PathMsg::kPoint;
        msg.point = from;
        msg.point.s_mm = from.s_mm + sd;
        msg.point.t_s = from.t_s + u * (ec.t_s - from.t_s);
        msg.point.target.translation() = from.target.translation() + (q - from.path.translation());
        msg.point.path.translation() = q;
        msg.proc_ns = proc_ns + (steady_ns() - t0);
        if (out.try_push(msg)) ++n;
      }
    }
  }
  PathMsg end;
  end.kind = PathMsg::kEnd;
  end.proc_ns = proc_ns + (steady_ns() - t0);
  if (out.try_push(end)) ++n;
  return n;
}

// ---------------------------------------------------------------------------------------
// Motion

MotionStage::MotionStage(const PipelineConfig& cfg)
    : law_(cfg.law),
      buffer_(cfg.lookahead_capacity),
      travel_speed_(cfg.law.travel_speed_mm_s),
      max_v_(cfg.law.max_speed_mm_s),
      max_w_(cfg.law.max_angular_speed_rad_s),
      dv_(cfg.law.max_accel_mm_s2 / cfg.law.control_rate_hz),
      dw_(cfg.law.max_angular_accel_rad_s2 / cfg.law.control_rate_hz),
      start_points_(static_cast<std::size_t>(cfg.start_points > 0 ? cfg.start_points
                                                                  : 2 * cfg.path.fit_neighbours + 1)),
      approach_max_mm_(cfg.approach_max_mm),
      dry_fault_s_(cfg.dry_fault_s),
      state_timeout_s_(cfg.law.max_state_age_s),
      max_path_age_s_(max_path_age_s(cfg)) {
  if (!cfg.move_waypoints.empty()) {
    move_.emplace(cfg.law, cfg.move, cfg.move_waypoints.size());
    if (!move_->start(cfg.move_waypoints)) throw std::invalid_argument("pipeline: a move waypoint is not finite");
    state_ = PipelineState::moving;
  } else if (cfg.search) {
    const SearchPhaseConfig& sc = *cfg.search;
    if (!sc.gamma.allFinite() || !(sc.gamma.norm() > 1e-9))
      throw std::invalid_argument("pipeline: the search direction gamma is zero or not finite");
    if (!(sc.speed_mm_s > 0) || !(sc.speed_mm_s <= cfg.law.max_speed_mm_s))
      throw std::invalid_argument("pipeline: the search speed must be > 0 and within the robot's speed");
    if (!(sc.range_mm > 0) || !std::isfinite(sc.range_mm))
      throw std::invalid_argument("pipeline: the search range must be > 0");
    if (!(sc.fit_from_mm >= 0) || !(sc.fit_to_mm > sc.fit_from_mm) || !std::isfinite(sc.fit_to_mm))
      throw std::invalid_argument("pipeline: the search's fit span must satisfy 0 <= fit_from_mm < fit_to_mm");
    if (!(sc.max_time_s >= 0) || !std::isfinite(sc.max_time_s))
      throw std::invalid_argument("pipeline: the search's max_time_s must be >= 0");
    search_cfg_ = sc;
    search_.emplace(sc.search);  // throws on a bad StartSearchConfig
    WaypointMoveConfig mc = cfg.move;
    mc.speed_mm_s = sc.speed_mm_s;
    move_.emplace(cfg.law, mc, 1);
    gamma_ = sc.gamma.normalized();
    tool_T_camera_ = cfg.cell.calibration.tool_T_camera;
    // The laser's point on the tool's X axis at the standoff (the fallback start point):
    // the line (0, 0, h) + t X of the tool frame, cut with the laser plane (camera frame).
    const double h = cfg.path.torch.pitch_mm;
    const Transform cam_T_tool = tool_T_camera_.inverse();
    const Vec3 o_c = cam_T_tool * Vec3(0, 0, h);
    const Vec3 u_c = cam_T_tool.linear() * Vec3::UnitX();
    const double t = cfg.cell.calibration.laser_plane.line_parameter(o_c, u_c).value_or(0.0);
    laser_in_tool_ = Vec3(t, 0, h);
    search_limit_s_ = sc.max_time_s > 0 ? sc.max_time_s : 4 * (2 * sc.range_mm) / sc.speed_mm_s + 10;
    result_.status = search_->status();
    state_ = PipelineState::searching;
  }
}

Transform MotionStage::search_tool_at(double s_cam_mm) const noexcept {
  Transform t = search_start_;
  t.translation() += (s_cam_mm - search_s0_) * gamma_;
  return t;
}

void MotionStage::search_head_to(double s_cam_mm) noexcept {
  const Transform goal = search_tool_at(s_cam_mm);
  (void)move_->start(std::span<const Transform>(&goal, 1));
}

void MotionStage::search_sample(const PathMsg& m) noexcept {
  if (state_ != PipelineState::searching || search_t0_ < 0) return;
  ++result_.frames;
  const SearchPhaseConfig& sc = *search_cfg_;
  if (!search_found_) {
    const StartSearchStatus st = search_->update(m.s_mm, m.length_px >= 0, std::max(0.0, m.length_px));
    result_.status = st;
    if (st == StartSearchStatus::found) {
      search_found_ = true;
      result_.start_s_mm = search_->start_s_mm();
      // On past the crossing (the weld lies along +gamma from its start) for the seam line.
      search_head_to(result_.start_s_mm + sc.fit_to_mm + 0.5);
    } else if (search_->direction() == 0) {
      set_fault(PipelineFault::start_not_found);
    } else if (search_->direction() != search_dir_) {
      search_dir_ = search_->direction();
      search_head_to(search_s0_ + search_dir_ * sc.range_mm);
    }
    return;
  }
  const double x = m.s_mm - result_.start_s_mm;
  if (x >= sc.fit_from_mm && x <= sc.fit_to_mm && m.seam_valid) {
    fit_n_ += 1;
    fit_sx_ += x;
    fit_sxx_ += x * x;
    fit_sy_ += m.seam_mm;
    fit_sxy_ += x * m.seam_mm;
    ++result_.fit_frames;
  }
  if (x > sc.fit_to_mm) search_end();
}

void MotionStage::search_end() noexcept {
  // The seam line p(x) = a + b x per coordinate, least squares; its value at the crossing a.
  const double det = fit_n_ * fit_sxx_ - fit_sx_ * fit_sx_;
  const Vec3 a = (fit_sxx_ * fit_sy_ - fit_sx_ * fit_sxy_) / (std::abs(det) > 1e-9 ? det : 1.0);
  if (fit_n_ >= 3 && std::abs(det) > 1e-9 && a.allFinite()) {
    result_.start_mm = a;
    result_.fitted = true;
  } else {
    result_.start_mm = search_tool_at(result_.start_s_mm) * laser_in_tool_;
    result_.fitted = false;
  }
  result_.status = StartSearchStatus::found;
  result_.done = true;
  state_ = PipelineState::finished;
}

Twist MotionStage::guard(const Twist& want_in) noexcept {
  Twist want = finite(want_in) ? want_in : Twist{};
  want.linear_mm_s = clamp_norm(want.linear_mm_s, max_v_);
  want.angular_rad_s = clamp_norm(want.angular_rad_s, max_w_);
  Twist out;
  out.linear_mm_s = last_.linear_mm_s + clamp_norm(Vec3(want.linear_mm_s - last_.linear_mm_s), dv_);
  out.angular_rad_s = last_.angular_rad_s + clamp_norm(Vec3(want.angular_rad_s - last_.angular_rad_s), dw_);
  // Both ends lie inside the speed balls, so the result does too; rounding aside:
  out.linear_mm_s = clamp_norm(out.linear_mm_s, max_v_);
  out.angular_rad_s = clamp_norm(out.angular_rad_s, max_w_);
  if (!finite(out)) out = Twist{};
  last_ = out;
  return out;
}

Twist MotionStage::brake() noexcept {
  Twist out;
  const double v = last_.linear_mm_s.norm(), w = last_.angular_rad_s.norm();
  out.linear_mm_s = v > dv_ ? Vec3(last_.linear_mm_s * ((v - dv_) / v)) : Vec3::Zero();
  out.angular_rad_s = w > dw_ ? Vec3(last_.angular_rad_s * ((w - dw_) / w)) : Vec3::Zero();
  if (!finite(out)) out = Twist{};
  last_ = out;
  return out;
}

void MotionStage::set_fault(PipelineFault f) noexcept {
  if (state_ == PipelineState::fault || state_ == PipelineState::finished || f == PipelineFault::none) return;
  fault_ = f;
  state_ = PipelineState::fault;
  if (search_) {
    result_.done = true;
    if (result_.status == StartSearchStatus::found) result_.status = StartSearchStatus::not_found;  // not measured
  }
}

Twist MotionStage::cycle(double now_s, const hal::RobotState* st, SpscQueue<PathMsg>& in, CycleSample& s,
                         std::int64_t& proc_ns_out) noexcept {
  proc_ns_out = -1;
  int pushed = 0;
  PathMsg m;
  while (in.try_pop(m)) {
    proc_ns_out = m.proc_ns;
    if (m.kind == PathMsg::kSample) {
      search_sample(m);
      continue;
    }
    if (m.kind == PathMsg::kEnd) {
      end_seen_ = true;
      continue;
    }
    if (move_) continue;  // a move follows its waypoints, not the seam
    if (buffer_.push(m.point) == BufferPush::ok) {
      ++pushed;
    } else {
      ++buffer_refused_;
    }
  }
  s = CycleSample{};
  s.t_s = now_s;
  s.pushed = pushed;
  s.status = MotionStatus::buffer_dry;

  Twist out;
  if (st != nullptr && st->link != hal::RobotLink::connected) set_fault(PipelineFault::robot_link_lost);
  if (state_ == PipelineState::fault || state_ == PipelineState::finished || st == nullptr) {
    out = brake();
  } else {
    const Transform& tool = st->base_T_tool;
    s.have_state = true;
    s.tool = tool;
    if (!have_start_) {
      start_mm_ = tool.translation();
      have_start_ = true;
    }
    if (state_ == PipelineState::moving) {
      Twist want;
      const MoveStatus ms = move_->step(tool, st->t_s, now_s, want);
      s.status = ms == MoveStatus::moving || ms == MoveStatus::settling ? MotionStatus::tracking
                                                                         : move_->fail_reason();
      out = guard(want);
      if (ms == MoveStatus::arrived) state_ = PipelineState::finished;
      if (ms == MoveStatus::failed) set_fault(PipelineFault::move_failed);
    }
    if (state_ == PipelineState::searching) {
      if (search_t0_ < 0) {  // the phase starts from the robot's pose now
        search_t0_ = now_s;
        search_start_ = tool;
        search_s0_ = (tool * tool_T_camera_).translation().dot(gamma_);
        search_dir_ = search_->direction();
        search_head_to(search_s0_ + search_dir_ * search_cfg_->range_mm);
      }
      Twist want;
      const MoveStatus ms = move_->step(tool, st->t_s, now_s, want);
      s.status = ms == MoveStatus::moving || ms == MoveStatus::settling || ms == MoveStatus::arrived
                     ? MotionStatus::tracking
                     : move_->fail_reason();
      out = guard(want);
      if (ms == MoveStatus::failed) {
        set_fault(PipelineFault::move_failed);
      } else if (search_found_ && ms == MoveStatus::arrived) {
        search_end();  // in position past the crossing before the fit's last frame came
      } else if (!search_found_ && now_s - search_t0_ > search_limit_s_) {
        result_.status = StartSearchStatus::not_found;
        set_fault(PipelineFault::start_not_found);
      }
    }
    if (state_ == PipelineState::approach && !law_active_) {
      if (buffer_.size() >= start_points_ || (end_seen_ && !buffer_.empty())) {
        law_active_ = true;
        law_.reset();
      } else if ((tool.translation() - start_mm_).norm() > approach_max_mm_) {
        set_fault(PipelineFault::no_seam_found);
        out = brake();
      } else if (!(now_s - st->t_s <= state_timeout_s_)) {
        s.status = MotionStatus::stale_state;
        out = brake();
      } else {
        // Creep forward along the torch's travel axis while the sensor fills the buffer.
        Twist want;
        want.linear_mm_s = travel_speed_ * tool.linear().col(0);
        s.status = MotionStatus::tracking;
        out = guard(want);
      }
    }
    if (law_active_ && state_ != PipelineState::fault) {
      const bool path_stale = !end_seen_ && !buffer_.empty() && !(now_s - buffer_.newest_t_s() <= max_path_age_s_);
      bool moving_target = false;
      if (path_stale) {
        s.status = MotionStatus::stale_path;
        law_.reset();
        out = brake();
      } else {
        const MotionCommand c = law_.step(tool, st->t_s, now_s, buffer_);
        s.status = c.status;
        s.limits = c.limits;
        s.popped = c.popped;
        if (state_ == PipelineState::approach && c.popped > 0) state_ = PipelineState::tracking;
        out = guard(c.twist);
        moving_target = c.status == MotionStatus::tracking;
      }
      if (end_seen_ && state_ == PipelineState::tracking) state_ = PipelineState::finishing;
      const bool still = out.linear_mm_s.isZero(0) && out.angular_rad_s.isZero(0);
      if (moving_target) {
        still_since_s_ = -1;
      } else if (still) {
        if (end_seen_ && buffer_.empty()) {
          state_ = PipelineState::finished;
        } else if (still_since_s_ < 0) {
          still_since_s_ = now_s;
        } else if (now_s - still_since_s_ >= dry_fault_s_) {
          set_fault(PipelineFault::seam_lost);
        }
      }
    }
  }
  s.state = state_;
  s.command = out;
  if (const PathPoint* f = buffer_.front()) {
    s.have_target = true;
    s.target = f->target;
  }
  if (pushed > 0) {
    if (const PathPoint* b = buffer_.back()) s.newest_target_mm = b->target.translation();
  }
  s.buffer_size = buffer_.size();
  s.lookahead_mm = s.have_state ? buffer_.lookahead_mm(s.tool.translation()) : 0;
  return out;
}

// ---------------------------------------------------------------------------------------
// Thread binders

namespace {
class NoBinding final : public ThreadBinding {
 public:
  void enter() override {}
};

class LockstepBinding final : public ThreadBinding {
 public:
  explicit LockstepBinding(LockstepClock::Reservation r) : r_(std::move(r)) {}
  void enter() override { p_.emplace(std::move(r_)); }

 private:
  LockstepClock::Reservation r_;
  std::optional<ScopedParticipant> p_;
};
/// Stores the calling thread's CPU time (CLOCK_THREAD_CPUTIME_ID, a vDSO read) into `out`
/// when it is destroyed: at the end of a pipeline thread's main function.
class CpuTimeAtExit {
 public:
  explicit CpuTimeAtExit(std::atomic<double>& out) : out_(out) {}
  ~CpuTimeAtExit() {
    timespec ts{};
    if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) == 0)
      out_.store(static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9, std::memory_order_relaxed);
  }
  CpuTimeAtExit(const CpuTimeAtExit&) = delete;
  CpuTimeAtExit& operator=(const CpuTimeAtExit&) = delete;

 private:
  std::atomic<double>& out_;
};
}  // namespace

std::unique_ptr<ThreadBinding> FreeThreads::reserve(std::string_view) { return std::make_unique<NoBinding>(); }

std::unique_ptr<ThreadBinding> LockstepThreads::reserve(std::string_view name) {
  return std::make_unique<LockstepBinding>(clock_.reserve(std::string(name)));
}

// ---------------------------------------------------------------------------------------
// Pipeline

Pipeline::Pipeline(const PipelineConfig& cfg, hal::Clock& clock, hal::Camera& camera, hal::Robot& robot,
                   hal::Welder& welder)
    : cfg_(cfg),
      clock_(clock),
      camera_(camera),
      robot_(robot),
      welder_(welder),
      pool_(cfg.frame_buffers, camera.width(), camera.height()),
      spare_(camera.width(), camera.height()),
      seam_q_(cfg.seam_queue),
      path_q_(cfg.path_queue),
      telemetry_(cfg.telemetry_queue),
      poses_(cfg.pose_history),
      extraction_(cfg, camera.width(), camera.height()),
      planner_(cfg),
      motion_(cfg),
      logic_(cfg.supervisor) {
  if (camera.width() <= 0 || camera.height() <= 0) throw std::invalid_argument("pipeline: the camera is not open");
  if (cfg.cell.camera.auto_exposure.enabled && !camera.has_exposure_control())
    throw std::invalid_argument("camera.auto_exposure.enabled: this camera backend (camera.backend " +
                                std::string(config::to_string(cfg.cell.camera.backend)) +
                                ") cannot change its exposure while streaming");
  exposure_want_s_.store(cfg.cell.camera.exposure_s, std::memory_order_relaxed);
  exposure_min_s_.store(cfg.cell.camera.exposure_s, std::memory_order_relaxed);
  latency_ns_.reserve(cfg.latency_samples);
  for (auto& b : beats_) b.store(-1, std::memory_order_relaxed);
}

Pipeline::~Pipeline() { stop(); }

void Pipeline::start(ThreadBinder& binder) {
  if (!threads_.empty()) return;
  state_.store(motion_.state(), std::memory_order_release);  // APPROACH, or MOVING for a move
  auto b_cap = binder.reserve("capture");
  auto b_ext = binder.reserve("extraction");
  auto b_pln = binder.reserve("planner");
  auto b_mot = binder.reserve("motion");
  auto b_sup = binder.reserve("supervisor");
  threads_running_.store(true, std::memory_order_release);
  threads_.emplace_back([this, b = std::move(b_cap)]() mutable { capture_main(std::move(b)); });
  threads_.emplace_back([this, b = std::move(b_ext)]() mutable { extraction_main(std::move(b)); });
  threads_.emplace_back([this, b = std::move(b_pln)]() mutable { planner_main(std::move(b)); });
  threads_.emplace_back([this, b = std::move(b_mot)]() mutable { motion_main(std::move(b)); });
  threads_.emplace_back([this, b = std::move(b_sup)]() mutable { supervisor_main(std::move(b)); });
}

void Pipeline::stop() {
  if (threads_running_.exchange(false, std::memory_order_acq_rel)) {
    // Arc off and robot stopped first, by the supervisor; if it does not answer in time
    // (wedged), from here.
    stop_request_.store(true, std::memory_order_release);
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(cfg_.stop_ack_timeout_s);
    while (latched_.load(std::memory_order_acquire) == 0 && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    if (latched_.load(std::memory_order_acquire) == 0) {
      react(SafetyFault::stop_requested, clock_.now_s(), steady_ns(), false);
      if (latched_.load(std::memory_order_acquire) == 0) {  // the supervisor is stuck inside its reaction
        (void)welder_.arc_off(clock_.now_s());
        halt_.store(true, std::memory_order_release);
        (void)robot_.stop(clock_.now_s());
      }
    }
  }
  stop_.store(true, std::memory_order_release);
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
}

const char* FaultInfo::name() const {
  return reason == SafetyFault::tracking_fault ? to_string(tracking) : to_string(reason);
}

std::string FaultInfo::detail() const {
  std::string d = std::string(flag_of(reason)) + ": " + name();
  if (reason == SafetyFault::heartbeat_missed) {
    d += std::string(" (the ") + (supervisor_thread ? "supervisor" : to_string(thread)) + " thread)";
  }
  if (!by_supervisor) d += " [stopped from outside the supervisor]";
  return d;
}

FaultInfo Pipeline::fault_info() const noexcept {
  if (latched_.load(std::memory_order_acquire) == 0) return FaultInfo{};
  return info_;
}

SafetyStatus Pipeline::safety() const noexcept {
  SafetyStatus s;
  s.arc_on = arc_on_.load(std::memory_order_acquire);
  s.latched = fault_latched();
  s.last_beat_s = sup_beat_.load(std::memory_order_acquire);
  s.deviation_mm = dev_mm_.load(std::memory_order_relaxed);
  s.deviation_deg = dev_deg_.load(std::memory_order_relaxed);
  s.cycles = sup_cycles_.load(std::memory_order_relaxed);
  return s;
}

std::vector<FlightRecord> Pipeline::flight_record() const {
  // The supervisor no longer writes the ring once a reaction has latched (or it has stopped).
  if (latched_.load(std::memory_order_acquire) == 0 && threads_running_.load(std::memory_order_acquire)) return {};
  return logic_.flight_record();
}

SearchResult Pipeline::search_result() const noexcept {
  const PipelineState s = state_.load(std::memory_order_acquire);
  if (s == PipelineState::finished || s == PipelineState::fault) {
    // Written by the motion thread before it published the terminal state; not after. (A
    // fault latched by the supervisor alone leaves the motion stage's state, and `done`, as
    // they were until the motion thread sees the halt.)
    if (search_result_.done || !cfg_.search) return search_result_;
  }
  SearchResult r;
  r.status = static_cast<StartSearchStatus>(search_status_.load(std::memory_order_relaxed));
  return r;
}

bool Pipeline::last_seam_point(Vec3& out) const noexcept {
  if (!have_seam_.load(std::memory_order_acquire)) return false;
  for (int i = 0; i < 3; ++i) out[i] = seam_xyz_[i].load(std::memory_order_relaxed);
  return true;
}

double Pipeline::last_latency_ms() const noexcept {
  return static_cast<double>(last_latency_ns_.load(std::memory_order_relaxed)) * 1e-6;
}

double Pipeline::max_latency_ms() const noexcept {
  return static_cast<double>(max_latency_ns_.load(std::memory_order_relaxed)) * 1e-6;
}

bool Pipeline::supervisor_alive(double now_s) const noexcept {
  const double beat = sup_beat_.load(std::memory_order_acquire);
  return beat < 0 || now_s - beat <= cfg_.supervisor.heartbeat_timeout_s;
}

bool Pipeline::emergency_stop(double now_s) noexcept {
  if (latched_.load(std::memory_order_acquire) != 0 || supervisor_alive(now_s)) return false;
  const bool was = reacting_.load(std::memory_order_acquire);
  react(SafetyFault::heartbeat_missed, now_s, steady_ns(), false, true);
  if (was || latched_.load(std::memory_order_acquire) == 0) {
    // The supervisor is stuck inside its own reaction: do it again, without the record.
    (void)welder_.arc_off(clock_.now_s());
    halt_.store(true, std::memory_order_release);
    (void)robot_.stop(clock_.now_s());
    return false;
  }
  return true;
}

bool Pipeline::setup_rt(const char* name, const config::ThreadConfig& t) {
  const RtSetupResult r = setup_current_thread(name, t, cfg_.cell.realtime);
  if (r.ok()) return true;
  if (r.fatal()) {
    spdlog::error("{}", r.message);
    external_fault(PipelineFault::rt_setup_failed);
    return false;
  }
  spdlog::warn("{}", r.message);
  return true;
}

void Pipeline::external_fault(PipelineFault f) noexcept {
  PipelineFault expected = PipelineFault::none;
  external_fault_.compare_exchange_strong(expected, f, std::memory_order_acq_rel);
}

void Pipeline::beat(WatchedThread t) noexcept {
  beats_[static_cast<std::size_t>(t)].store(clock_.now_s(), std::memory_order_release);
}

void Pipeline::maybe_stall(int thread) noexcept {
  if (!cfg_.stall_until) return;
  const double until = cfg_.stall_until(thread, clock_.now_s());
  // In slices, so that stop() still ends a stalled thread.
  while (clock_.now_s() < until && !stop_.load(std::memory_order_acquire)) {
    clock_.sleep_until(std::min(until, clock_.now_s() + 0.05));
  }
}

void Pipeline::capture_main(std::unique_ptr<ThreadBinding> b) {
  b->enter();
  const CpuTimeAtExit cpu(thread_cpu_s_[0]);
  setup_rt("st-capture", cfg_.cell.realtime.capture);
  FramePool::Handle h = 0;
  bool held = false;
  int errors_in_a_row = 0;
  const bool auto_exposure = cfg_.cell.camera.auto_exposure.enabled;
  double exposure_set_s = cfg_.cell.camera.exposure_s;  // what the camera was opened with
  while (!stop_.load(std::memory_order_acquire)) {
    beat(WatchedThread::capture);
    maybe_stall(static_cast<int>(WatchedThread::capture));
    if (!held) held = pool_.acquire(h);
    hal::Image8& dst = held ? pool_.frame(h).image : spare_;
    hal::FrameMeta meta;
    if (auto_exposure) {
      const double want = exposure_want_s_.load(std::memory_order_acquire);
      if (want != exposure_set_s) {  // a new request (a refused one waits for the next request)
        if (camera_.set_exposure(want)) {
          exposure_changes_.fetch_add(1, std::memory_order_relaxed);
          if (want < exposure_min_s_.load(std::memory_order_relaxed))
            exposure_min_s_.store(want, std::memory_order_relaxed);
        } else {
          exposure_errors_.fetch_add(1, std::memory_order_relaxed);
        }
        exposure_set_s = want;  // a refused value is not tried again: never once per frame
      }
    }
    const double now = clock_.now_s();
    const hal::CameraStatus st = camera_.grab(now + cfg_.frame_timeout_s, dst, meta);
    if (st == hal::CameraStatus::ok) {
      errors_in_a_row = 0;
      camera_errors_.store(0, std::memory_order_relaxed);
      last_frame_s_.store(clock_.now_s(), std::memory_order_release);
      frames_.fetch_add(1, std::memory_order_relaxed);
      if (held) {
        Frame& f = pool_.frame(h);
        f.t_s = meta.t_s;
        f.sequence = meta.sequence;
        if (pool_.publish(h)) held = false;
      } else {
        pool_exhausted_.fetch_add(1, std::memory_order_relaxed);
      }
    } else if (st == hal::CameraStatus::timeout) {
      grab_timeouts_.fetch_add(1, std::memory_order_relaxed);
    } else {
      if (st == hal::CameraStatus::disconnected) {
        camera_gone_.store(true, std::memory_order_release);
        external_fault(PipelineFault::camera_disconnected);
      }
      camera_errors_.store(++errors_in_a_row, std::memory_order_release);
      grab_errors_.fetch_add(1, std::memory_order_relaxed);
      // Never spin: a failing camera is retried on the frame timeout.
      clock_.sleep_until(now + cfg_.frame_timeout_s);
    }
  }
}

void Pipeline::extraction_main(std::unique_ptr<ThreadBinding> b) {
  b->enter();
  const CpuTimeAtExit cpu(thread_cpu_s_[1]);
  setup_rt("st-extract", cfg_.cell.realtime.extraction);
  PeriodicLoop loop(clock_, cfg_.extraction_poll_s);
  loop.start();
  std::uint64_t valid = 0, no_pose = 0;
  while (!stop_.load(std::memory_order_acquire)) {
    beat(WatchedThread::extraction);
    maybe_stall(static_cast<int>(WatchedThread::extraction));
    FramePool::Handle h = 0;
    while (pool_.next_ready(h)) {
      const SeamMsg m = extraction_.process(pool_.frame(h), poses_);
      pool_.release(h);
      if (extraction_.auto_exposure()) exposure_want_s_.store(extraction_.exposure_s(), std::memory_order_release);
      if (m.valid) {
        frames_valid_.store(++valid, std::memory_order_relaxed);
        for (int i = 0; i < 3; ++i) seam_xyz_[i].store(m.point.p_mm[i], std::memory_order_relaxed);
        have_seam_.store(true, std::memory_order_release);
      }
      if (!m.has_pose && extraction_.last().valid) frames_no_pose_.store(++no_pose, std::memory_order_relaxed);
      (void)seam_q_.try_push(m);  // full: dropped and counted by the queue
    }
    loop.wait_next();
  }
}

void Pipeline::planner_main(std::unique_ptr<ThreadBinding> b) {
  b->enter();
  const CpuTimeAtExit cpu(thread_cpu_s_[2]);
  setup_rt("st-planner", cfg_.cell.realtime.planner);
  PeriodicLoop loop(clock_, cfg_.planner_poll_s);
  loop.start();
  while (!stop_.load(std::memory_order_acquire)) {
    beat(WatchedThread::planner);
    maybe_stall(static_cast<int>(WatchedThread::planner));
    SeamMsg m;
    while (seam_q_.try_pop(m)) {
      (void)planner_.process(m, path_q_, m.proc_ns);
      invalid_run_.store(planner_.invalid_in_a_row(), std::memory_order_release);
      outliers_.store(planner_.pauta_stats().rejected, std::memory_order_relaxed);
      accepted_.store(planner_.pauta_stats().accepted, std::memory_order_relaxed);
      path_points_.store(planner_.path_stats().emitted, std::memory_order_relaxed);
    }
    loop.wait_next();
  }
}

void Pipeline::motion_main(std::unique_ptr<ThreadBinding> b) {
  b->enter();
  const CpuTimeAtExit cpu(thread_cpu_s_[3]);
  setup_rt("st-motion", cfg_.cell.realtime.motion);
  PeriodicLoop loop(clock_, 1.0 / cfg_.law.control_rate_hz);
  loop.start();
  hal::RobotState st;
  bool have = false;
  std::uint64_t last_seq = 0, commands = 0, errors = 0, cycle = 0;
  bool search_published = false;
  PathPoint first_target;
  Vec3 last_tool = Vec3::Zero();
  bool have_first_target = false, arc_seen = false;
  double welded = 0;
  while (!stop_.load(std::memory_order_acquire)) {
    beat(WatchedThread::motion);
    maybe_stall(static_cast<int>(WatchedThread::motion));
    const std::int64_t t0 = steady_ns();
    const double now = clock_.now_s();
    hal::RobotState cur;
    if (robot_.latest_state(cur)) {
      if (!have || cur.sequence != last_seq) {
        robot_slot_.write(cur);
        (void)poses_.push(StampedPose{cur.t_s, cur.base_T_tool});
        last_seq = cur.sequence;
      }
      st = cur;
      have = true;
    }
    const PipelineFault ef = external_fault_.load(std::memory_order_acquire);
    if (ef != PipelineFault::none) motion_.set_fault(ef);
    const bool halted = halt_.load(std::memory_order_acquire);
    if (halted && latched_.load(std::memory_order_acquire) == 1) motion_.set_fault(PipelineFault::safety_stop);
    CycleSample sample;
    std::int64_t proc = -1;
    Twist cmd = motion_.cycle(now, have ? &st : nullptr, path_q_, sample, proc);
    if (halted) {  // the supervisor has stopped the robot: zero from now on
      cmd = Twist{};
      sample.command = cmd;
    }
    const hal::Twist out{cmd.linear_mm_s, cmd.angular_rad_s};
    const hal::CommandStatus cs = robot_.send_twist(out, now);
    if (cs != hal::CommandStatus::ok) command_errors_.store(++errors, std::memory_order_relaxed);
    commands_.store(++commands, std::memory_order_relaxed);
    CommandSnapshot snap;
    snap.t_s = now;
    for (int i = 0; i < 3; ++i) {
      snap.v[i] = out.linear_mm_s[i];
      snap.w[i] = out.angular_rad_s[i];
    }
    snap.status = static_cast<std::uint8_t>(cs);
    snap.state = static_cast<std::uint8_t>(motion_.state());
    snap.buffer = static_cast<std::uint32_t>(std::min<std::size_t>(motion_.buffer().size(), 0xffffffffu));
    snap.cycle = ++cycle;
    snap.halted = halted;
    command_slot_.write(snap);
    const std::int64_t t1 = steady_ns();
    if (proc >= 0) {
      const std::int64_t lat = proc + (t1 - t0);
      if (latency_ns_.size() < latency_ns_.capacity()) latency_ns_.push_back(lat);
      last_latency_ns_.store(lat, std::memory_order_relaxed);
      if (lat > max_latency_ns_.load(std::memory_order_relaxed)) max_latency_ns_.store(lat, std::memory_order_relaxed);
    }
    // Where the arc burns along the measured path (WeldProgress).
    if (!have_first_target && motion_.buffer().front() != nullptr) {
      first_target = *motion_.buffer().front();
      have_first_target = true;
    }
    const bool arc = arc_on_.load(std::memory_order_acquire);
    if (arc && have) {
      const Vec3 tool = st.base_T_tool.translation();
      if (!arc_seen) {
        arc_seen = true;
        last_tool = tool;
        // Along the path's travel direction at its first target.
        const double gap = have_first_target ? (tool - first_target.target.translation()).dot(
                                                   first_target.target.rotation().col(0))
                                             : 0.0;
        weld_start_gap_mm_.store(gap, std::memory_order_relaxed);
        weld_started_.store(true, std::memory_order_release);
      }
      // The travel in steps of at least 1 mm: the measured pose's noise summed over every
      // control cycle would lengthen it.
      const double step = (tool - last_tool).norm();
      if (step >= 1.0) {
        welded += step;
        last_tool = tool;
      }
      welded_mm_.store(welded + step, std::memory_order_relaxed);
      weld_end_gap_mm_.store(sample.lookahead_mm, std::memory_order_relaxed);
    } else if (arc_seen && !arc) {
      weld_ended_.store(true, std::memory_order_release);
    }
    buffer_refused_.store(motion_.buffer_refused(), std::memory_order_relaxed);
    fault_.store(motion_.fault(), std::memory_order_release);
    const PipelineState ms = motion_.state();
    if (cfg_.search && !search_published && (ms == PipelineState::finished || ms == PipelineState::fault)) {
      search_result_ = motion_.search_result();  // once, before the terminal state is published
      search_published = true;
    }
    search_status_.store(static_cast<std::uint8_t>(motion_.search_result().status), std::memory_order_relaxed);
    state_.store(ms, std::memory_order_release);
    (void)telemetry_.try_push(sample);
    const PeriodicLoop::Tick tick = loop.wait_next();
    (void)tick;
    overruns_.store(loop.overruns(), std::memory_order_relaxed);
    skipped_.store(loop.skipped(), std::memory_order_relaxed);
    max_late_s_.store(loop.max_late_s(), std::memory_order_relaxed);
  }
  (void)robot_.stop(clock_.now_s());
}

static JobPhase phase_of(PipelineState s) {
  switch (s) {
    case PipelineState::idle: return JobPhase::idle;
    case PipelineState::approach: return JobPhase::approach;
    case PipelineState::tracking: return JobPhase::tracking;
    case PipelineState::finishing: return JobPhase::finishing;
    case PipelineState::finished: return JobPhase::finished;
    case PipelineState::fault: return JobPhase::fault;
    case PipelineState::moving: return JobPhase::moving;
    case PipelineState::searching: return JobPhase::moving;  // camera and robot watched, no seam expected
  }
  return JobPhase::idle;
}

void Pipeline::react(SafetyFault reason, double detected_s, std::int64_t detected_ns, bool by_supervisor,
                     bool supervisor_thread) noexcept {
  bool expected = false;
  if (!reacting_.compare_exchange_strong(expected, true, std::memory_order_acq_rel)) return;
  FaultInfo& i = info_;
  i.reason = reason;
  i.tracking = reason == SafetyFault::tracking_fault ? fault_.load(std::memory_order_acquire) : PipelineFault::none;
  i.thread = by_supervisor ? logic_.missed_thread() : WatchedThread::capture;  // logic_ is the supervisor's
  i.supervisor_thread = supervisor_thread;
  i.detected_s = detected_s;
  i.arc_was_on = arc_on_.load(std::memory_order_acquire);
  i.by_supervisor = by_supervisor;
  // 1. Arc off: first, always (idempotent; also when we never switched it on).
  (void)welder_.arc_off(clock_.now_s());
  i.arc_off_s = clock_.now_s();
  i.arc_off_after_ms = static_cast<double>(steady_ns() - detected_ns) * 1e-6;
  arc_on_.store(false, std::memory_order_release);
  // 2. The robot: the motion thread sends zero from its next cycle; the backend's stop now.
  halt_.store(true, std::memory_order_release);
  (void)robot_.stop(clock_.now_s());
  i.robot_stop_s = clock_.now_s();
  i.robot_stop_after_ms = static_cast<double>(steady_ns() - detected_ns) * 1e-6;
  // 3. Latch.
  latched_.store(reason == SafetyFault::stop_requested ? 2 : 1, std::memory_order_release);
}

void Pipeline::supervisor_main(std::unique_ptr<ThreadBinding> b) {
  b->enter();
  const CpuTimeAtExit cpu(thread_cpu_s_[4]);
  setup_rt("st-supervisor", cfg_.cell.realtime.supervisor);
  PeriodicLoop loop(clock_, cfg_.supervisor.period_s);
  loop.start();
  std::uint64_t cycles = 0, seen_cmd_gen = 0;
  bool stop_confirmed = false;
  while (!stop_.load(std::memory_order_acquire)) {
    maybe_stall(static_cast<int>(WatchedThread::count));
    const double now = clock_.now_s();
    sup_beat_.store(now, std::memory_order_release);
    sup_cycles_.store(++cycles, std::memory_order_relaxed);
    CommandSnapshot cmd;
    std::uint64_t gen = 0;
    const bool have_cmd = command_slot_.read(cmd, gen);
    if (latched_.load(std::memory_order_acquire) == 0) {
      SupervisorInputs in;
      in.now_s = now;
      const PipelineState ps = state_.load(std::memory_order_acquire);
      in.phase = phase_of(ps);
      in.arc_on = arc_on_.load(std::memory_order_relaxed);
      const double lf = last_frame_s_.load(std::memory_order_acquire);
      in.have_frame = lf >= 0;
      in.last_frame_s = lf;
      in.camera_disconnected = camera_gone_.load(std::memory_order_acquire);
      in.camera_errors_in_a_row = camera_errors_.load(std::memory_order_acquire);
      in.invalid_in_a_row = invalid_run_.load(std::memory_order_acquire);
      hal::RobotState rs;
      in.have_state = robot_.latest_state(rs);
      if (in.have_state) {
        in.state_sequence = rs.sequence;
        in.state_t_s = rs.t_s;
        in.tool = rs.base_T_tool;
      }
      in.link_up = robot_.link() == hal::RobotLink::connected && (!in.have_state || rs.link == hal::RobotLink::connected);
      if (have_cmd) {
        in.have_command = true;
        in.cmd_linear_mm_s = Vec3(cmd.v[0], cmd.v[1], cmd.v[2]);
        in.cmd_angular_rad_s = Vec3(cmd.w[0], cmd.w[1], cmd.w[2]);
        in.buffer_size = cmd.buffer;
        if (gen != seen_cmd_gen) {
          in.command_rejected = cmd.status == static_cast<std::uint8_t>(hal::CommandStatus::rejected);
          in.command_link_down = cmd.status == static_cast<std::uint8_t>(hal::CommandStatus::link_down);
          seen_cmd_gen = gen;
        }
      }
      for (std::size_t t = 0; t < beats_.size(); ++t) in.beat_s[t] = beats_[t].load(std::memory_order_acquire);
      in.welder_fault = welder_.state(now).arc == hal::ArcState::fault;
      in.tracking_fault = ps == PipelineState::fault && fault_.load(std::memory_order_acquire) != PipelineFault::safety_stop;
      const SafetyFault f = logic_.step(in);
      const std::int64_t detected_ns = steady_ns();
      dev_mm_.store(logic_.deviation_mm(), std::memory_order_relaxed);
      dev_deg_.store(logic_.deviation_rad() * 57.29577951308232, std::memory_order_relaxed);
      if (f != SafetyFault::none) {
        react(f, now, detected_ns, true);
      } else if (stop_request_.load(std::memory_order_acquire)) {
        react(SafetyFault::stop_requested, now, detected_ns, true);
      } else if (ps == PipelineState::tracking && !in.arc_on) {
        if (welder_.arc_on(now) == hal::WelderCommandStatus::ok) {
          arc_on_.store(true, std::memory_order_release);
        } else {
          react(SafetyFault::welder_fault, now, steady_ns(), true);  // the welder refused: stop
        }
      } else if (ps == PipelineState::finished && in.arc_on) {
        (void)welder_.arc_off(now);
        arc_on_.store(false, std::memory_order_release);
      }
    } else if (!stop_confirmed && have_cmd && cmd.halted) {
      // The motion thread has seen the halt and sends zero: the backend's stop once more,
      // after the last command it may have sent before it saw the halt.
      (void)robot_.stop(now);
      stop_confirmed = true;
    }
    loop.wait_next();
  }
}

WeldProgress Pipeline::weld_progress() const noexcept {
  WeldProgress w;
  w.started = weld_started_.load(std::memory_order_acquire);
  w.ended = w.started && weld_ended_.load(std::memory_order_acquire);
  w.start_gap_mm = weld_start_gap_mm_.load(std::memory_order_relaxed);
  w.end_gap_mm = weld_end_gap_mm_.load(std::memory_order_relaxed);
  w.welded_mm = welded_mm_.load(std::memory_order_relaxed);
  return w;
}

PipelineMetrics Pipeline::metrics() const {
  PipelineMetrics m;
  m.frames = frames_.load(std::memory_order_relaxed);
  m.frames_valid = frames_valid_.load(std::memory_order_relaxed);
  m.frames_no_pose = frames_no_pose_.load(std::memory_order_relaxed);
  m.grab_timeouts = grab_timeouts_.load(std::memory_order_relaxed);
  m.grab_errors = grab_errors_.load(std::memory_order_relaxed);
  m.pool_exhausted = pool_exhausted_.load(std::memory_order_relaxed);
  m.seam_queue_drops = seam_q_.dropped();
  m.path_queue_drops = path_q_.dropped();
  m.telemetry_drops = telemetry_.dropped();
  m.buffer_refused = buffer_refused_.load(std::memory_order_relaxed);
  m.outliers_rejected = outliers_.load(std::memory_order_relaxed);
  m.seam_points_accepted = accepted_.load(std::memory_order_relaxed);
  m.path_points = path_points_.load(std::memory_order_relaxed);
  m.commands = commands_.load(std::memory_order_relaxed);
  m.command_errors = command_errors_.load(std::memory_order_relaxed);
  m.control_overruns = overruns_.load(std::memory_order_relaxed);
  m.control_skipped = skipped_.load(std::memory_order_relaxed);
  m.control_max_late_s = max_late_s_.load(std::memory_order_relaxed);
  m.exposure_changes = exposure_changes_.load(std::memory_order_relaxed);
  m.exposure_errors = exposure_errors_.load(std::memory_order_relaxed);
  m.exposure_min_s = exposure_min_s_.load(std::memory_order_relaxed);
  for (std::size_t i = 0; i < m.thread_cpu_s.size(); ++i) m.thread_cpu_s[i] = thread_cpu_s_[i].load(std::memory_order_relaxed);
  return m;
}

std::vector<std::int64_t> Pipeline::latency_samples_ns() const { return latency_ns_; }

LatencySummary Pipeline::latency() const { return summarise_latency(latency_ns_); }

LatencySummary summarise_latency(std::vector<std::int64_t> v) {
  LatencySummary s;
  s.samples = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto at = [&v](double q) {
    const auto i = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size())));
    return static_cast<double>(v[std::min(v.size() - 1, std::max<std::size_t>(i, 1) - 1)]) * 1e-6;
  };
  s.p50_ms = at(0.50);
  s.p99_ms = at(0.99);
  s.max_ms = static_cast<double>(v.back()) * 1e-6;
  return s;
}

}  // namespace seamtrack::runtime
