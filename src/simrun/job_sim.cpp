#include "seamtrack/simrun/job_sim.hpp"

#include "seamtrack/core/waypoint_move.hpp"
#include "seamtrack/extract/extractor.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/runtime/extraction.hpp"
#include "seamtrack/runtime/pose_history.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "seamtrack/sim/sim_robot.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <span>

namespace seamtrack::simrun {

using namespace runtime;  // the pipeline this drives

namespace {

/// The scan stands the tool point off the seam by the weld's pitch, as tracking will.
double standoff_mm(const config::CellConfig& cell, const SimJobWeld& weld) {
  return weld.torch ? weld.torch->pitch_mm : cell.tracking.pitch_mm;
}

/// Where the laser line cuts the seam in the tool frame at the weld's standoff.
Vec3 laser_point_in_tool(const config::CellConfig& cell, const SimJobWeld& weld) {
  const double h = standoff_mm(cell, weld);
  return Vec3(config::laser_look_ahead_mm(cell, h).value_or(0.0), 0, h);
}

struct SearchOutcome {
  StartSearchStatus status = StartSearchStatus::not_found;
  int frames = 0;
  Vec3 start_mm = Vec3::Zero();
};

/// The seam line p(x) = a + b x fitted by least squares per coordinate to seam points
/// measured at scan positions x; at_zero() is the intercept a (none below 3 points).
class SeamLineFit {
public:
  void add(double x, const Vec3& p) {
    n_ += 1;
    sx_ += x;
    sxx_ += x * x;
    sy_ += p;
    sxy_ += x * p;
  }
  std::optional<Vec3> at_zero() const {
    const double det = n_ * sxx_ - sx_ * sx_;
    if (n_ < 3 || std::abs(det) < 1e-9) return std::nullopt;
    return Vec3((sxx_ * sy_ - sx_ * sxy_) / det);
  }

private:
  double n_ = 0, sx_ = 0, sxx_ = 0;
  Vec3 sy_ = Vec3::Zero(), sxy_ = Vec3::Zero();
};

/// The search's camera: a frame rendered by the simulated cell at a tool pose (the hint: the
/// seam nearest the laser's point on the tool's X axis) and extracted as the pipeline does.
class SearchCamera {
public:
  SearchCamera(const config::CellConfig& cell, sim::SimCell& simcell, const SimJobWeld& weld)
      : simcell_(simcell),
        laser_in_tool_(laser_point_in_tool(cell, weld)),
        ex_(to_extract_joint(weld.truth.joint), cell.camera.width_px, cell.camera.height_px, extractor_params(cell),
            cell.calibration.sensor_model()),
        img_(cell.camera.width_px, cell.camera.height_px) {}

  const extract::ExtractResult& shoot(const Transform& base_T_tool) {
    sim::FrameTruth truth;
    simcell_.render_at(base_T_tool, frame_index_++,
                       simcell_.workpiece().curve().closest_arc_length(base_T_tool * laser_in_tool_), img_, truth);
    ++frames_;
    return ex_.process(GrayView{img_.data(), img_.width, img_.height, img_.stride});
  }
  const Vec3& laser_in_tool() const { return laser_in_tool_; }
  int frames() const { return frames_; }

private:
  sim::SimCell& simcell_;
  Vec3 laser_in_tool_;
  extract::Extractor ex_;
  hal::Image8 img_;
  std::uint64_t frame_index_ = 0;
  int frames_ = 0;
};

/// The cell's simulated robot (dead time, lag, noise, limits) on a manual clock from `from`,
/// driven by a WaypointMove one control cycle at a time.
class SimArm {
public:
  SimArm(const config::CellConfig& cell, std::uint64_t seed, const Transform& from)
      : clock_(0), robot_(sim::SimRobotParams::from_config(cell.robot, seed), clock_, no_faults_, from) {}
  bool connect() { return static_cast<bool>(robot_.connect()); }
  /// Advances to t; when a robot state is in, records it (if `poses`), steps the move and
  /// sends its command. False when no state was in.
  bool step(WaypointMove& move, double t, PoseHistory* poses = nullptr) {
    clock_.advance_to(t);
    hal::RobotState rs;
    if (!robot_.latest_state(rs)) return false;
    if (poses) poses->push({rs.t_s, rs.base_T_tool});
    Twist cmd;
    move.step(rs.base_T_tool, rs.t_s, t, cmd);
    robot_.send_twist(hal::Twist{cmd.linear_mm_s, cmd.angular_rad_s}, t);
    return true;
  }
  Transform true_pose() const { return robot_.true_pose_now(); }

private:
  hal::ManualClock clock_;
  const sim::FaultSchedule no_faults_;
  sim::SimRobot robot_;
};

/// One scan along Gamma from `origin` + s0 * Gamma, one rendered and extracted frame per step.
SearchOutcome scan(SearchCamera& camera, const SimJobWeld& weld, const StartSearchConfig& cfg,
                   const Transform& origin, double s0, double step_mm, double& start_s) {
  SearchOutcome out;
  const Vec3 gamma = weld.scan_direction.normalized();
  StartPointSearch search(cfg);
  const int max_frames = static_cast<int>(std::ceil(4.0 * cfg.max_travel_mm / step_mm)) +
                         4 * (cfg.confirm_samples + cfg.max_invalid_samples);
  double s = s0;
  while (search.direction() != 0 && out.frames < max_frames) {
    Transform pose = origin;
    pose.translation() += s * gamma;
    const extract::ExtractResult& r = camera.shoot(pose);
    // No stripe at all is a reading too: length 0 (before the plates begin).
    search.update(s, true, static_cast<double>(r.features.total_length_px));
    ++out.frames;
    s += step_mm * search.direction();
  }
  out.status = search.status();
  if (out.status != StartSearchStatus::found) return out;
  start_s = search.start_s_mm();
  return out;
}

/// The seam where the laser stood at s_star: measured past the crossing, where the whole
/// stripe is on the plates (a frame right at the plates' edge shows a part of it, and its seam
/// point can be far off), as a line fitted to the seam points over s and evaluated at s_star.
std::optional<Vec3> seam_point_at(const config::CellConfig& cell, SearchCamera& camera, const SimJobWeld& weld,
                                  const Transform& origin, double s_star, double direction) {
  const Vec3 gamma = weld.scan_direction.normalized();
  SeamLineFit fit;
  for (double d = 2.0; d <= 6.0 + 1e-9; d += 0.5) {
    const double s = s_star + direction * d;
    Transform pose = origin;
    pose.translation() += s * gamma;
    const extract::ExtractResult& r = camera.shoot(pose);
    if (!r.valid || !r.has_3d) continue;
    fit.add(s - s_star, pose * (cell.calibration.tool_T_camera * r.seam_cam_mm));
  }
  return fit.at_zero();
}

/// Step 2, in closed loop: the robot (the cell's model, from the scan pose) moves along
/// +-Gamma at search_speed_mm_s under a WaypointMove toward the end of the scan range; the
/// camera takes frames at its rate, each rendered at the robot's true pose at its time and
/// placed with the MEASURED pose at that time (PoseHistory, as the extraction thread does);
/// the search turns the robot round when it says so. Past the crossing the seam points of
/// the frames 2-6 mm on are fitted against s (the seam line) and carried back to it.
SearchOutcome search_start_closed_loop(const config::CellConfig& cell, sim::SimCell& simcell, const SimJobWeld& weld,
                                       const SimJobOptions& opt) {
  SearchOutcome out;
  const Vec3 gamma = weld.scan_direction.normalized();
  const Transform origin = scan_pose(cell, weld.start_posture, weld.planned_start_mm, standoff_mm(cell, weld));
  SearchCamera camera(cell, simcell, weld);
  StartPointSearch search(opt.search);
  const VelocityLawConfig law = PipelineConfig::from_cell(cell).law;
  WaypointMoveConfig mc;
  mc.speed_mm_s = opt.search_speed_mm_s;
  WaypointMove move(law, mc, 1);
  SimArm arm(cell, opt.seed, origin);
  if (!arm.connect()) return out;
  PoseHistory poses(64);
  const double dt = 1.0 / law.control_rate_hz, frame_dt = 1.0 / cell.camera.frame_rate_hz;
  const double range = opt.search.max_travel_mm + 8.0;  // the scan's ends; past the crossing for the fit
  auto head_to = [&](double s_end) {
    Transform end = origin;
    end.translation() += s_end * gamma;
    move.start(std::span<const Transform>(&end, 1));
  };
  int dir = search.direction();
  head_to(dir * range);
  SeamLineFit fit;  // the seam line past the crossing, over x = s - s_star
  double s_star = 0;
  bool found = false;
  const double limit_s = 4 * (2 * range) / std::min(opt.search_speed_mm_s, law.max_speed_mm_s) + 10;
  double next_frame = frame_dt;
  for (double t = dt; t < limit_s; t += dt) {
    arm.step(move, t, &poses);
    if (t + 1e-12 < next_frame) continue;
    // A frame now (the first control cycle at or after its time): exposed at the true pose,
    // placed with the measured pose interpolated to its time stamp.
    next_frame += frame_dt;
    const std::optional<Transform> measured = poses.pose_at(t, 0.03);
    if (!measured) continue;
    const extract::ExtractResult& r = camera.shoot(arm.true_pose());
    const double s = (measured->translation() - origin.translation()).dot(gamma);
    if (!found) {
      search.update(s, true, static_cast<double>(r.features.total_length_px));
      if (search.status() == StartSearchStatus::found) {
        found = true;
        s_star = search.start_s_mm();
        head_to(s_star + 6.5);  // on past the crossing for the seam line, then stop
      } else if (search.direction() == 0) {
        out.status = search.status();
        out.frames = camera.frames();
        return out;
      } else if (search.direction() != dir) {
        dir = search.direction();
        head_to(dir * range);
      }
      continue;
    }
    const double x = s - s_star;
    if (x >= 2.0 && x <= 6.0 && r.valid && r.has_3d)
      fit.add(x, *measured * (cell.calibration.tool_T_camera * r.seam_cam_mm));
    if (x > 6.0 || move.status() == MoveStatus::arrived) break;
  }
  out.frames = camera.frames();
  if (!found) {
    out.status = search.status() == StartSearchStatus::found ? StartSearchStatus::not_found : search.status();
    if (out.status == StartSearchStatus::forward || out.status == StartSearchStatus::backward)
      out.status = StartSearchStatus::not_found;  // the time bound ran out
    return out;
  }
  out.status = StartSearchStatus::found;
  if (const auto p = fit.at_zero()) {
    out.start_mm = *p;
  } else {
    Transform pose = origin;
    pose.translation() += s_star * gamma;
    out.start_mm = pose * camera.laser_in_tool();
  }
  return out;
}

/// Step 2: a coarse scan at search_step_mm finds the crossing within a step; a fine scan at a
/// tenth of it, from just before the crossing, places it within the fine step.
SearchOutcome search_start(const config::CellConfig& cell, sim::SimCell& simcell, const SimJobWeld& weld,
                           const SimJobOptions& opt) {
  const Transform origin = scan_pose(cell, weld.start_posture, weld.planned_start_mm, standoff_mm(cell, weld));
  SearchCamera camera(cell, simcell, weld);
  double s_coarse = 0;
  SearchOutcome coarse = scan(camera, weld, opt.search, origin, 0.0, opt.search_step_mm, s_coarse);
  if (coarse.status != StartSearchStatus::found) return coarse;
  StartSearchConfig fine_cfg = opt.search;
  fine_cfg.max_travel_mm = 3 * opt.search_step_mm;
  double s_fine = 0;
  SearchOutcome fine =
      scan(camera, weld, fine_cfg, origin, s_coarse - 1.5 * opt.search_step_mm, 0.1 * opt.search_step_mm, s_fine);
  SearchOutcome out = fine.status == StartSearchStatus::found ? fine : coarse;
  const double s_star = fine.status == StartSearchStatus::found ? s_fine : s_coarse;
  // The weld lies ahead along +Gamma from its start, whichever way the scan found it.
  if (const auto p = seam_point_at(cell, camera, weld, origin, s_star, 1.0)) {
    out.start_mm = *p;
  } else {
    // No seam measured past it: the laser's point on the tool's X axis at the crossing.
    Transform pose = origin;
    pose.translation() += s_star * weld.scan_direction.normalized();
    out.start_mm = pose * camera.laser_in_tool();
  }
  out.frames = camera.frames();
  return out;
}

}  // namespace

TransitFlight fly_transit(const config::CellConfig& cell, const Transform& from, const std::vector<Transform>& waypoints,
                          const SimJobOptions& opt) {
  TransitFlight f;
  if (waypoints.empty()) {
    f.reached = true;
    return f;
  }
  const VelocityLawConfig law = PipelineConfig::from_cell(cell).law;
  WaypointMoveConfig mc;
  mc.speed_mm_s = opt.transit_speed_mm_s;
  WaypointMove move(law, mc, waypoints.size());
  if (!move.start(waypoints)) return f;
  SimArm arm(cell, opt.seed, from);
  if (!arm.connect()) return f;
  const double dt = 1.0 / law.control_rate_hz;
  double path = 0;
  for (std::size_t k = 1; k < waypoints.size(); ++k)
    path += (waypoints[k].translation() - waypoints[k - 1].translation()).norm();
  path += (waypoints.front().translation() - from.translation()).norm();
  // Bounded: three times the path at the transit speed, plus time for the rotations, the
  // stops and the settling.
  const double limit_s = 3 * path / std::min(mc.speed_mm_s, law.max_speed_mm_s) + 10 +
                         2.0 * static_cast<double>(waypoints.size()) + 5.0 * mc.max_settles;
  f.min_clearance_mm = std::numeric_limits<double>::infinity();
  // The crossing: the segments between two waypoints at or above the clearance height.
  std::vector<char> high(waypoints.size());
  for (std::size_t k = 0; k < waypoints.size(); ++k)
    high[k] = transit_height_mm(waypoints[k].translation(), opt.transit) >= opt.transit.clearance_mm - 1e-6;
  Vec3 last = from.translation();
  double t = 0;
  MoveStatus st = move.status();
  while (t < limit_s && (st == MoveStatus::moving || st == MoveStatus::settling)) {
    t += dt;
    if (!arm.step(move, t)) continue;
    st = move.status();
    const Vec3 p = arm.true_pose().translation();
    f.path_mm += (p - last).norm();
    f.max_speed_mm_s = std::max(f.max_speed_mm_s, (p - last).norm() / dt);
    last = p;
    // Flying from waypoint k - 1 to k (k: the first one not reached).
    const std::size_t k = waypoints.size() - move.remaining();
    if (move.remaining() > 0 && k > 0 && high[k - 1] && high[k])
      f.min_clearance_mm = std::min(f.min_clearance_mm, transit_height_mm(p, opt.transit));
  }
  const Transform end = arm.true_pose();
  f.time_s = t;
  f.settles = move.settles();
  f.final_error_mm = (end.translation() - waypoints.back().translation()).norm();
  f.final_error_deg = rotation_angle_between(end.linear(), waypoints.back().linear()) * 180.0 / 3.141592653589793;
  f.reached = st == MoveStatus::arrived;
  if (!std::isfinite(f.min_clearance_mm)) f.min_clearance_mm = -1;  // no crossing at the clearance height
  return f;
}

bool run_job_sim(const config::CellConfig& cell_in, const std::vector<SimJobWeld>& welds, const SimJobOptions& opt,
                 SimJobReport& report, std::string& error) {
  report = SimJobReport{};
  if (welds.empty()) {
    error = "the job has no welds";
    return false;
  }
  const std::optional<double> look_ahead = config::laser_look_ahead_mm(cell_in);
  if (!look_ahead || *look_ahead <= 0) {
    error = "the laser plane does not cut the tool's X axis ahead of the torch: no look-ahead to scan with";
    return false;
  }
  bool all_ok = true;
  for (std::size_t i = 0; i < welds.size(); ++i) {
    const SimJobWeld& weld = welds[i];
    SimWeldReport wr;
    wr.name = weld.name.empty() ? "weld " + std::to_string(i + 1) : weld.name;
    if (!(weld.scan_direction.norm() > 0) || !weld.scan_direction.allFinite()) {
      error = wr.name + ": the scan direction is zero or not finite";
      return false;
    }

    config::CellConfig cell = cell_in;
    cell.joint.type = weld.truth.joint;
    sim::Scenario sc;
    sc.seed = opt.seed + i;
    sc.duration_s = opt.weld_duration_s;
    sc.workpiece = weld.truth;
    // The job's other welds are in the cell too: the camera sees whichever seam is nearest
    // its laser line (a neighbour 10 mm away, on the stiffener's other side, included).
    for (std::size_t j = 0; j < welds.size(); ++j)
      if (j != i) sc.more_workpieces.push_back(welds[j].truth);
    sc.imaging = opt.imaging;
    hal::ManualClock clock{0};
    std::string err;
    std::unique_ptr<sim::SimCell> simcell = sim::SimCell::create(cell, sc, clock, err);
    if (!simcell) {
      error = wr.name + ": " + err;
      return false;
    }
    const Vec3 x0_true = simcell->workpiece().curve().point(0);
    wr.planned_start_error_mm = (weld.planned_start_mm - x0_true).norm();

    const SearchOutcome found = opt.closed_loop_search ? search_start_closed_loop(cell, *simcell, weld, opt)
                                                       : search_start(cell, *simcell, weld, opt);
    wr.search = found.status;
    wr.search_frames = found.frames;
    if (found.status != StartSearchStatus::found) {
      report.welds.push_back(std::move(wr));
      all_ok = false;
      break;  // the start of this weld is unknown: the job stops here
    }
    wr.found_start_mm = found.start_mm;
    wr.start_error_mm = (found.start_mm - x0_true).norm();

    // Step 3: track from there, the laser on the found start, the torch look_ahead behind
    // it: the run's torch starts on the true seam's continuation, displaced by the error.
    sc.robot.start_s_mm = -*look_ahead;
    sc.robot.start_offset_mm = found.start_mm - x0_true;
    SimRunOptions run = opt.run;
    if (weld.posture_change) {
      // x_m's distance along the seam from the found start, as the path builder counts it.
      const Vec3 along = weld.scan_direction.normalized();
      wr.posture_change_s_mm = std::max(0.0, (weld.posture_change->at_mm - found.start_mm).dot(along));
    }
    PathBuilderConfig used_path;
    run.tweak = [&, user = opt.run.tweak](PipelineConfig& pc) {
      if (user) user(pc);
      apply_weld_tracking(pc, weld, opt.posture_blend_mm);  // as the daemon's job runner
      used_path = pc.path;
    };
    if (!run_sim(cell, sc, run, wr.tracking, error)) {
      error = wr.name + ": " + error;
      return false;
    }
    wr.tracked = true;
    const bool finished = wr.tracking.completed && wr.tracking.state == "FINISHED" && !wr.tracking.arc_on_at_end;
    all_ok = all_ok && finished;

    // Step 4: to the next weld's scan pose, the arc off.
    if (i + 1 < welds.size()) {
      wr.arc_off_for_transit = !wr.tracking.arc_on_at_end;
      const auto& curve = simcell->workpiece().curve();
      // Where the torch stopped: the tracking target at the seam's end.
      const double len = curve.length();
      const TorchAngles end_torch = used_path.change_point_mm ? used_path.torch_after : used_path.torch;
      const Transform end = tracking_target(simcell->tool_pose_on_seam(len), end_torch);
      const SimJobWeld& next = welds[i + 1];
      const Transform next_scan = scan_pose(cell_in, next.start_posture, next.planned_start_mm, standoff_mm(cell_in, next));
      // transit_waypoints ends on the approach point above next_scan (eq. 25); the scan
      // pose itself is reached from there along the torch axis.
      wr.transit = transit_waypoints(end, next_scan, opt.transit);
      wr.transit.push_back(next_scan);
      wr.flight = fly_transit(cell_in, end, wr.transit, opt);
      all_ok = all_ok && wr.arc_off_for_transit && wr.flight.reached;
    }
    report.welds.push_back(std::move(wr));
    if (!finished) break;  // a weld that faulted stops the job (the supervisor latched)
  }
  report.completed = all_ok && report.welds.size() == welds.size();
  return true;
}

}  // namespace seamtrack::simrun
