#include "seamtrack/sim/sim_cell.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>

namespace seamtrack::sim {

ImagingParams imaging_params(const config::CellConfig& cell, const Scenario& sc) {
  ImagingParams p;
  const ImagingSpec& im = sc.imaging;
  p.seed = sc.seed;
  p.stripe_fwhm_px = im.stripe_width_px > 0 ? im.stripe_width_px
                     : (cell.camera.sim && cell.camera.sim->stripe_width_px > 0) ? cell.camera.sim->stripe_width_px
                                                                                 : 6.0;
  p.peak_gray = im.peak_gray;
  p.background_gray = im.background_gray;
  p.pixel_noise = im.pixel_noise;
  p.speckle = im.speckle;
  p.arc_glare = im.arc_glare;
  p.spatter = im.spatter;
  p.reflections = im.reflections;
  p.hole_probability = im.holes;
  p.jump_probability = im.jumps;
  p.corrupt_frame_ratio = im.corrupt_frame_ratio;
  p.stripe_profile = im.stripe_profile;
  p.stripe_halo = im.stripe_halo;
  p.stripe_width_variation = im.stripe_width_variation;
  p.stripe_skew = im.stripe_skew;
  p.speckle_contrast = im.speckle_contrast;
  p.speckle_length_px = im.speckle_length_px;
  p.speckle_grain = im.speckle_grain;
  p.ghost_line = im.ghost_line;
  p.ghost_offset_px = im.ghost_offset_px;
  p.ghost_width_px = im.ghost_width_px;
  return p;
}

// The simulated laser camera: frames at the configured rate, rendered with the robot's true
// pose at each frame's time, cropped to the ROI; stalls and disconnects from the fault script.
class SimCamera final : public hal::Camera {
 public:
  explicit SimCamera(SimCell& cell) : cell_(cell) {}

  hal::StartupStatus open(const hal::CameraSettings& s) override {
    const auto& cam = cell_.cell_.camera;
    if (s.roi_width_px <= 0 || s.roi_height_px <= 0 || s.roi_x_px < 0 || s.roi_y_px < 0 ||
        s.roi_x_px + s.roi_width_px > cam.width_px || s.roi_y_px + s.roi_height_px > cam.height_px) {
      return hal::StartupStatus::failure("sim camera: ROI " + std::to_string(s.roi_width_px) + "x" +
                                         std::to_string(s.roi_height_px) + "+" + std::to_string(s.roi_x_px) +
                                         "+" + std::to_string(s.roi_y_px) + " does not fit the " +
                                         std::to_string(cam.width_px) + "x" + std::to_string(cam.height_px) +
                                         " sensor");
    }
    if (!(s.frame_rate_hz > 0) || !std::isfinite(s.frame_rate_hz)) {
      return hal::StartupStatus::failure("sim camera: frame rate must be a positive number of Hz");
    }
    settings_ = s;
    full_roi_ = s.roi_x_px == 0 && s.roi_y_px == 0 && s.roi_width_px == cam.width_px &&
                s.roi_height_px == cam.height_px;
    if (!full_roi_) full_.allocate(cam.width_px, cam.height_px);
    opened_ = true;
    return hal::StartupStatus::success();
  }

  hal::StartupStatus start() override {
    if (!opened_) return hal::StartupStatus::failure("sim camera: start() before open()");
    t0_ = cell_.clock_.now_s();
    next_index_ = 0;
    streaming_ = true;
    return hal::StartupStatus::success();
  }

  void stop() noexcept override { streaming_ = false; }
  int width() const noexcept override { return settings_.roi_width_px; }
  int height() const noexcept override { return settings_.roi_height_px; }
  const char* last_error() const noexcept override { return error_; }
  bool has_exposure_control() const noexcept override { return true; }
  /// The scenario's gray levels are for the exposure the camera was opened with
  /// (camera.exposure_us): the renderer's light scales with the ratio.
  bool set_exposure(double exposure_s) noexcept override {
    if (!(exposure_s > 0) || !std::isfinite(exposure_s)) {
      error_ = "sim camera: exposure must be a positive number of seconds";
      return false;
    }
    gain_ = settings_.exposure_s > 0 ? exposure_s / settings_.exposure_s : 1.0;
    return true;
  }

  hal::CameraStatus grab(double deadline_s, hal::Image8& dst, hal::FrameMeta& meta) noexcept override {
    hal::Clock& clock = cell_.clock_;
    if (!streaming_) return fail(hal::CameraStatus::not_streaming, "sim camera: not streaming");
    if (dst.width != width() || dst.height != height()) {
      return fail(hal::CameraStatus::error, "sim camera: destination buffer has the wrong size");
    }
    if (cell_.faults_.active(FaultType::camera_disconnect, clock.now_s())) {
      return fail(hal::CameraStatus::disconnected, "sim camera: disconnected (scripted camera_disconnect)");
    }
    double t_k = frame_time(next_index_);
    // Frames that fall in a stall are never delivered: the sequence numbers show the gap.
    while (t_k <= deadline_s && cell_.faults_.active(FaultType::camera_stall, t_k)) t_k = frame_time(++next_index_);
    if (t_k > deadline_s) {
      clock.sleep_until(deadline_s);
      if (cell_.faults_.active(FaultType::camera_disconnect, deadline_s)) {
        return fail(hal::CameraStatus::disconnected, "sim camera: disconnected (scripted camera_disconnect)");
      }
      return fail(hal::CameraStatus::timeout, "sim camera: no frame before the deadline");
    }
    clock.sleep_until(t_k);
    if (cell_.faults_.active(FaultType::camera_disconnect, t_k)) {
      return fail(hal::CameraStatus::disconnected, "sim camera: disconnected (scripted camera_disconnect)");
    }
    const Transform pose = cell_.robot_->true_pose_at(t_k);
    // Glare and spatter come from the arc: seen while it burns (or always, if the scenario
    // says so).
    cell_.renderer_.set_arc_light(cell_.scenario_.imaging.arc_light == ArcLight::always ||
                                  cell_.welder_->state(t_k).arc == hal::ArcState::on);
    cell_.renderer_.set_light_gain(gain_);
    // Only the ROI's rows are composed (the columns are cropped below).
    cell_.renderer_.set_row_window(full_roi_ ? 0 : settings_.roi_y_px, full_roi_ ? 0 : settings_.roi_height_px);
    hal::Image8& target = full_roi_ ? dst : full_;
    cell_.render_at(pose, next_index_, s_hint_, target, truth_);
    cell_.renderer_.set_row_window(0, 0);
    if (truth_.stripe_status == StripeStatus::ok) s_hint_ = truth_.s_mm;
    if (cell_.faults_.active(FaultType::camera_garbage, t_k)) {
      cell_.renderer_.garbage_frame(next_index_, target);
      truth_.corrupt = true;
      truth_.corrupt_kind = CorruptKind::noise;
    }
    if (!full_roi_) crop(dst);
    truth_.frame_index = next_index_;
    cell_.store_truth(truth_);
    meta.sequence = next_index_;
    meta.t_s = t_k;
    meta.status = hal::CameraStatus::ok;
    ++next_index_;
    return hal::CameraStatus::ok;
  }

 private:
  double frame_time(std::uint64_t k) const { return t0_ + static_cast<double>(k) / settings_.frame_rate_hz; }
  hal::CameraStatus fail(hal::CameraStatus s, const char* why) noexcept {
    error_ = why;
    return s;
  }
  void crop(hal::Image8& dst) const noexcept {
    for (int y = 0; y < dst.height; ++y) {
      std::memcpy(dst.row(y), full_.row(y + settings_.roi_y_px) + settings_.roi_x_px,
                  static_cast<std::size_t>(dst.width));
    }
  }

  SimCell& cell_;
  hal::CameraSettings settings_{};
  bool opened_ = false, streaming_ = false, full_roi_ = true;
  double t0_ = 0;
  std::uint64_t next_index_ = 0;
  double s_hint_ = 0;
  double gain_ = 1.0;  // exposure / settings_.exposure_s
  hal::Image8 full_;
  FrameTruth truth_{};
  const char* error_ = "";
};

namespace {

/// One workpiece of a scenario; `what` names it in the error.
std::optional<Workpiece> build_workpiece(const WorkpieceSpec& w, const std::string& what, std::string& error) {
  SeamCurveResult curve = SeamCurve::create(w.seam_points_mm);
  if (!curve.ok()) {
    error = what + ".seam.points_mm: " + curve.error;
    return std::nullopt;
  }
  JointSpec js;
  js.type = w.joint;
  js.groove_angle_rad = w.groove_angle_rad;
  js.root_gap_mm = w.root_gap_mm;
  js.thickness_mm = w.thickness_mm;
  js.hi_lo_mm = w.hi_lo_mm;
  js.plate_half_width_mm = w.plate_width_mm;
  WorkpieceResult wp = Workpiece::create(std::move(*curve.curve), js, w.up);
  if (!wp.ok()) {
    error = what + ": " + wp.error;
    return std::nullopt;
  }
  return std::move(*wp.workpiece);
}

}  // namespace

std::unique_ptr<SimCell> SimCell::create(const config::CellConfig& cell, const Scenario& sc, hal::Clock& clock,
                                         std::string& error) {
  std::optional<Workpiece> first = build_workpiece(sc.workpiece, "workpiece", error);
  if (!first) return nullptr;
  std::vector<Workpiece> others;
  for (std::size_t k = 0; k < sc.more_workpieces.size(); ++k) {
    std::optional<Workpiece> w = build_workpiece(sc.more_workpieces[k], "more_workpieces[" + std::to_string(k) + "]", error);
    if (!w) return nullptr;
    others.push_back(std::move(*w));
  }
  return std::unique_ptr<SimCell>(new SimCell(cell, sc, clock, std::move(*first), std::move(others)));
}

SimCell::SimCell(const config::CellConfig& cell, const Scenario& sc, hal::Clock& clock, Workpiece wp,
                 std::vector<Workpiece> others)
    : cell_(cell),
      scenario_(sc),
      clock_(clock),
      faults_(sc.faults),
      workpiece_(std::move(wp)),
      others_(std::move(others)),
      renderer_(cell.calibration.camera_model(), cell.camera.width_px, cell.camera.height_px,
                imaging_params(cell, sc)),
      truth_(kTruthRing),
      truth_valid_(kTruthRing, false) {
  robot_ = std::make_unique<SimRobot>(SimRobotParams::from_config(cell.robot, sc.seed), clock_, faults_, start_pose());
  SimWelderParams wpar;
  if (cell.welder.sim) {
    wpar.arc_on_delay_s = cell.welder.sim->arc_on_delay_s;
    wpar.arc_off_delay_s = cell.welder.sim->arc_off_delay_s;
  }
  welder_ = std::make_unique<SimWelder>(wpar, faults_);
  camera_ = std::make_unique<SimCamera>(*this);
}

SimCell::~SimCell() = default;

hal::Camera& SimCell::camera() { return *camera_; }

Transform SimCell::start_pose() const {
  // Where an integrator teaches the start: on the seam's normal at the working pitch (the
  // torch's stand-off, tracking.pitch_mm) above the seam at start_s_mm, then the scenario's
  // offset. By default the torch stands before the seam, on its start tangent's continuation,
  // far enough back that the camera sees the start kStartMarginMm before the torch gets there.
  const double s0 = scenario_.robot.start_s_mm.value_or(
      -(std::max(0.0, config::laser_look_ahead_mm(cell_, cell_.tracking.pitch_mm).value_or(0.0)) + kStartMarginMm));
  Transform p = workpiece_.tool_pose_on_seam(s0);
  p.translation() -= cell_.tracking.pitch_mm * p.linear().col(2);
  p.translation() += scenario_.robot.start_offset_mm;
  return p;
}

void SimCell::render_at(const Transform& base_T_tool, std::uint64_t frame_index, double s_hint_mm, hal::Image8& out,
                        FrameTruth& truth) {
  const Transform base_T_cam = base_T_tool * cell_.calibration.tool_T_camera;
  const LaserPlane plane = plane_in_base(cell_.calibration.laser_plane, base_T_cam);
  std::size_t k = 0;
  if (!others_.empty()) {
    // Where the laser plane cuts the tool's X axis (the tool point when it does not).
    const Vec3 o = base_T_tool.translation(), u = base_T_tool.linear().col(0);
    const Vec3 laser = o + plane.line_parameter(o, u).value_or(0.0) * u;
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < workpiece_count(); ++j) {
      const SeamCurve& c = workpiece(j).curve();
      const double d = (c.point(c.closest_arc_length(laser)) - laser).norm();
      if (d < best) {
        best = d;
        k = j;
      }
    }
    if (k != last_workpiece_) s_hint_mm = workpiece(k).curve().closest_arc_length(laser);
    last_workpiece_ = k;
  }
  workpiece(k).intersect(plane, s_hint_mm, stripe_);
  renderer_.render(stripe_, base_T_cam, frame_index, out, truth, Vec3(base_T_tool.translation()));
  truth.workpiece = static_cast<int>(k);
}

void SimCell::store_truth(const FrameTruth& t) {
  std::lock_guard lk(truth_m_);
  const std::size_t i = static_cast<std::size_t>(t.frame_index % kTruthRing);
  truth_[i] = t;
  truth_valid_[i] = true;
}

bool SimCell::truth_of(std::uint64_t seq, FrameTruth& out) const {
  std::lock_guard lk(truth_m_);
  const std::size_t i = static_cast<std::size_t>(seq % kTruthRing);
  if (!truth_valid_[i] || truth_[i].frame_index != seq) return false;
  out = truth_[i];
  return true;
}

}  // namespace seamtrack::sim
