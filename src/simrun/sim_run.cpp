#include "seamtrack/simrun/sim_run.hpp"

#include "seamtrack/core/job_motion.hpp"
#include "seamtrack/core/posture.hpp"
#include "seamtrack/hal/factory.hpp"
#include "seamtrack/runtime/extraction.hpp"
#include "seamtrack/runtime/lockstep_clock.hpp"
#include "seamtrack/runtime/periodic.hpp"
#include "seamtrack/sim/sim_cell.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <thread>

namespace seamtrack::simrun {

using namespace runtime;  // the pipeline this drives
namespace {

constexpr double kTruthStepMm = 0.1;
constexpr double kRadToDeg = 57.29577951308232;

/// The true tracking target curve, sampled densely, with a local nearest-point search.
class TargetCurve {
 public:
  /// The torch angles of `path` along the seam: path.torch, or with a posture change
  /// (change_at_mm >= 0) the same schedule as the path builder's, s from the true seam start.
  TargetCurve(const sim::SimCell& cell, const PathBuilderConfig& path)
      : path_(path),
        change_s_(path.change_point_mm ? cell.workpiece().curve().closest_arc_length(*path.change_point_mm)
                                       : path.change_at_mm) {
    const double len = cell.workpiece().curve().length();
    const auto n = static_cast<std::size_t>(std::ceil(len / kTruthStepMm)) + 1;
    s_.reserve(n);
    q_.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      const double s = std::min(len, static_cast<double>(i) * kTruthStepMm);
      s_.push_back(s);
      q_.push_back(tracking_target(cell.tool_pose_on_seam(s), torch_at(s)));
    }
  }

  /// The torch angles at arc length s of the true seam: change_at_mm from the seam's start,
  /// or at change_point_mm's arc length on it.
  TorchAngles torch_at(double s_mm) const {
    if (change_s_ < 0) return path_.torch;
    return torch_angles_at(path_.torch, path_.torch_after, s_mm, change_s_, path_.change_blend_mm);
  }

  struct Nearest {
    std::size_t index = 0;
    double s_mm = 0, distance_mm = 0;
    Vec3 point = Vec3::Zero();
  };

  /// Nearest point of the polyline to p; searches +-window_mm around `hint` (or
  /// everywhere when hint is npos).
  Nearest nearest(const Vec3& p, std::size_t hint, double window_mm = 20) const {
    std::size_t lo = 0, hi = q_.size();
    if (hint != kNone) {
      const auto w = static_cast<std::size_t>(window_mm / kTruthStepMm);
      lo = hint > w ? hint - w : 0;
      hi = std::min(q_.size(), hint + w + 1);
    }
    std::size_t best = lo;
    double best_d = std::numeric_limits<double>::infinity();
    for (std::size_t j = lo; j < hi; ++j) {
      const double d = (q_[j].translation() - p).squaredNorm();
      if (d < best_d) {
        best_d = d;
        best = j;
      }
    }
    Nearest r;
    r.index = best;
    r.s_mm = s_[best];
    r.point = q_[best].translation();
    r.distance_mm = std::sqrt(best_d);
    // Refine on the two segments next to the sample.
    for (int side = -1; side <= 1; side += 2) {
      if ((side < 0 && best == 0) || (side > 0 && best + 1 >= q_.size())) continue;
      const std::size_t o = side < 0 ? best - 1 : best + 1;
      const Vec3 a = q_[best].translation(), b = q_[o].translation();
      const Vec3 ab = b - a;
      const double l2 = ab.squaredNorm();
      if (l2 <= 0) continue;
      const double u = std::clamp((p - a).dot(ab) / l2, 0.0, 1.0);
      const Vec3 x = a + u * ab;
      const double d = (p - x).norm();
      if (d < r.distance_mm) {
        r.distance_mm = d;
        r.point = x;
        r.s_mm = s_[best] + u * (s_[o] - s_[best]);
      }
    }
    return r;
  }

  /// The distance from p to the curve continued straight past its ends (a torch just before
  /// the start or past the end is off the seam by its lateral distance only).
  double distance_extended(const Vec3& p, const Nearest& n) const {
    if (q_.size() < 2 || (n.index != 0 && n.index + 1 != q_.size())) return n.distance_mm;
    const std::size_t a = n.index == 0 ? 0 : q_.size() - 1, b = n.index == 0 ? 1 : q_.size() - 2;
    const Vec3 t = (q_[a].translation() - q_[b].translation()).normalized();  // outward
    const Vec3 d = p - q_[a].translation();
    if (d.dot(t) <= 0) return n.distance_mm;
    return (d - d.dot(t) * t).norm();
  }

  /// Arc length along the seam of the point nearest p, continued along the curve's tangent
  /// past either end (negative before the start, above the length past the end).
  double along(const Vec3& p) const {
    const Nearest n = nearest(p, kNone);
    if (q_.size() < 2) return n.s_mm;
    if (n.index == 0) {
      const Vec3 t = (q_[1].translation() - q_[0].translation()).normalized();
      return std::min(n.s_mm, (p - q_[0].translation()).dot(t));
    }
    if (n.index + 1 == q_.size()) {
      const std::size_t e = q_.size() - 1;
      const Vec3 t = (q_[e].translation() - q_[e - 1].translation()).normalized();
      return std::max(n.s_mm, s_[e] + (p - q_[e].translation()).dot(t));
    }
    return n.s_mm;
  }

  const Transform& at(std::size_t i) const { return q_[i]; }
  std::size_t size() const { return q_.size(); }
  static constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();

 private:
  PathBuilderConfig path_;
  double change_s_ = -1;
  std::vector<double> s_;
  std::vector<Transform> q_;
};

struct Accum {
  double sum = 0, sum2 = 0, max = 0;
  std::uint64_t n = 0;
  void add(double x) {
    sum += x;
    sum2 += x * x;
    max = std::max(max, x);
    ++n;
  }
  ErrorStats stats() const {
    ErrorStats e;
    e.n = n;
    if (n == 0) return e;
    e.mean = sum / static_cast<double>(n);
    e.rmse = std::sqrt(sum2 / static_cast<double>(n));
    e.max = max;
    return e;
  }
};

}  // namespace

bool run_sim(const config::CellConfig& cell_in, const sim::Scenario& scenario, const SimRunOptions& opt,
             SimReport& rep, std::string& error) {
  rep = SimReport{};
  config::CellConfig cell = cell_in;
  // The scenario's workpiece is what the camera sees: the extractor follows its joint.
  cell.joint.type = scenario.workpiece.joint;

  LockstepClock clock(0.0);
  std::unique_ptr<sim::SimCell> simcell = sim::SimCell::create(cell, scenario, clock, error);
  if (!simcell) return false;
  hal::Camera& camera = simcell->camera();
  sim::SimRobot& robot = simcell->robot();
  sim::SimWelder& welder = simcell->welder();
  if (const hal::StartupStatus s = welder.connect(); !s) {
    error = s.message;
    return false;
  }
  if (const hal::StartupStatus s = camera.open(hal::camera_settings(cell.camera)); !s) {
    error = s.message;
    return false;
  }
  if (const hal::StartupStatus s = robot.connect(); !s) {
    error = s.message;
    return false;
  }
  if (const hal::StartupStatus s = camera.start(); !s) {
    error = s.message;
    return false;
  }

  PipelineConfig pc = PipelineConfig::from_cell(cell);
  // The scenario's thread_stall faults: the pipeline's threads ask the fault script.
  pc.stall_until = simcell->faults().stall_hook();
  if (opt.tweak) opt.tweak(pc);
  const TargetCurve truth(*simcell, pc.path);
  rep.seam_length_mm = simcell->workpiece().curve().length();
  for (double s = 0;; s += 1.0) {
    const double ss = std::min(s, rep.seam_length_mm);
    rep.seam_mm.push_back(simcell->workpiece().curve().point(ss));
    rep.target_mm.push_back(tracking_target(simcell->tool_pose_on_seam(ss), truth.torch_at(ss)).translation());
    if (ss >= rep.seam_length_mm) break;
  }
  const double dt = 1.0 / pc.law.control_rate_hz;
  rep.limit_speed_mm_s = pc.law.max_speed_mm_s;
  rep.limit_angular_rad_s = pc.law.max_angular_speed_rad_s;
  rep.limit_speed_step_mm_s = pc.law.max_accel_mm_s2 * dt;
  rep.limit_angular_step_rad_s = pc.law.max_angular_accel_rad_s2 * dt;

  std::unique_ptr<Pipeline> pipeline;
  try {
    pipeline = std::make_unique<Pipeline>(pc, clock, camera, robot, welder);
  } catch (const std::exception& e) {
    error = std::string("pipeline: ") + e.what();
    return false;
  }

  LockstepWatchdog watchdog(clock, std::chrono::duration<double>(opt.watchdog_s));
  // The gate holds time at 0 until the evaluator is reserved after the pipeline's threads.
  LockstepClock::Reservation gate = clock.reserve("gate");
  LockstepThreads binder(clock);
  pipeline->start(binder);
  LockstepClock::Reservation eval_r = clock.reserve("evaluator");

  std::atomic<bool> eval_stop{false};
  // The end of the run is decided by the evaluator (a participant), at a deterministic
  // point: the first cycle that is done (finished or fault) or past duration_s. What the
  // report says about the run is taken there, so a run is repeatable.
  std::atomic<bool> ended{false}, post_done{false};
  double end_t = 0;
  PipelineState end_state = PipelineState::idle;
  PipelineFault end_fault = PipelineFault::none;
  PipelineMetrics end_metrics;
  double last_eval_t = -1;
  Accum err, ang;
  bool tracking_started = false;
  double s_first = 0, s_last = 0;
  std::size_t hint = TargetCurve::kNone, target_hint = TargetCurve::kNone;
  Twist prev_cmd;
  bool have_prev = false;
  SpscQueue<CycleSample>& telemetry = pipeline->telemetry();

  auto end_run = [&](double t, PipelineState st) {
    end_t = t;
    end_state = st;
    end_fault = pipeline->fault();
    end_metrics = pipeline->metrics();
    rep.robot_speed_at_end_mm_s = robot.velocity().linear_mm_s.norm();
    ended.store(true, std::memory_order_release);
  };
  // The arc as the welder reports it, once per control cycle.
  auto watch_arc = [&](double t) {
    if (last_eval_t >= 0 && welder.state(t).arc == hal::ArcState::on) {
      if (rep.arc_on_s < 0) rep.arc_on_s = t;
      rep.arc_burn_s += t - last_eval_t;
    }
    last_eval_t = t;
  };
  // Where along the seam the arc went on (first) and off (last), from the true tool pose at
  // the cycle the welder's state changed (also after the run's end, while the robot stops).
  bool arc_was_on = false;
  double s_arc_on = 0, s_arc_off = 0;
  auto watch_weld = [&](double t) {
    const bool on = welder.state(t).arc == hal::ArcState::on;
    if (on == arc_was_on) return;
    const double s = truth.along(robot.true_pose_now().translation());
    if (on && !rep.weld) {
      rep.weld.emplace();
      s_arc_on = s;
    }
    if (!on) {
      s_arc_off = s;
      rep.weld->off_seen = true;
    }
    arc_was_on = on;
  };

  auto evaluate = [&](const CycleSample& c) {
    if (ended.load(std::memory_order_relaxed)) return;
    if (c.state == PipelineState::finished || c.state == PipelineState::fault || c.t_s >= scenario.duration_s) {
      end_run(c.t_s, c.state);
    }
    const Twist& cmd = c.command;
    if (!cmd.linear_mm_s.allFinite() || !cmd.angular_rad_s.allFinite()) rep.commands_finite = false;
    rep.max_speed_mm_s = std::max(rep.max_speed_mm_s, cmd.linear_mm_s.norm());
    rep.max_angular_rad_s = std::max(rep.max_angular_rad_s, cmd.angular_rad_s.norm());
    if (have_prev) {
      rep.max_speed_step_mm_s = std::max(rep.max_speed_step_mm_s, (cmd.linear_mm_s - prev_cmd.linear_mm_s).norm());
      rep.max_angular_step_rad_s =
          std::max(rep.max_angular_step_rad_s, (cmd.angular_rad_s - prev_cmd.angular_rad_s).norm());
    }
    prev_cmd = cmd;
    have_prev = true;
    if (c.pushed > 0) {
      const auto n = truth.nearest(c.newest_target_mm, target_hint, 60);
      target_hint = n.index;
      rep.max_target_error_mm = std::max(rep.max_target_error_mm, n.distance_mm);
      ++rep.targets_checked;
    }
    // The true pose is available at the current simulated time only (the evaluator runs
    // right after the motion thread at the same deadline).
    const bool now = c.t_s == clock.now_s();
    const Transform tool = now ? robot.true_pose_now() : c.tool;
    const auto n = truth.nearest(tool.translation(), hint, hint == TargetCurve::kNone ? 0 : 20);
    hint = n.index;
    const double ang_deg = rotation_angle_between(tool.linear(), truth.at(n.index).linear()) * kRadToDeg;
    const bool tracking = c.state == PipelineState::tracking || c.state == PipelineState::finishing;
    const double err_mm = truth.distance_extended(tool.translation(), n);
    if (tracking) {
      err.add(err_mm);
      ang.add(ang_deg);
      if (!tracking_started) s_first = n.s_mm;
      tracking_started = true;
      s_last = n.s_mm;
    }
    if (opt.keep_trace) {
      SimTraceRow row;
      row.t_s = c.t_s;
      row.state = c.state;
      row.status = c.status;
      row.evaluated = tracking;
      row.s_mm = n.s_mm;
      row.error_mm = err_mm;
      row.orientation_deg = ang_deg;
      row.tool_mm = tool.translation();
      row.truth_mm = n.point;
      row.speed_mm_s = cmd.linear_mm_s.norm();
      row.angular_deg_s = cmd.angular_rad_s.norm() * kRadToDeg;
      row.buffer = c.buffer_size;
      row.lookahead_mm = c.lookahead_mm;
      rep.trace.push_back(row);
    }
  };

  std::thread evaluator([&, r = std::move(eval_r)]() mutable {
    ScopedParticipant me(std::move(r));
    PeriodicLoop loop(clock, dt);
    loop.start();
    while (!eval_stop.load(std::memory_order_acquire) && !clock.stopped()) {
      CycleSample c;
      while (telemetry.try_pop(c)) evaluate(c);
      const double t = clock.now_s();
      if (ended.load(std::memory_order_relaxed) && !post_done.load(std::memory_order_relaxed) &&
          end_state != PipelineState::fault && end_state != PipelineState::finished) {
        post_done.store(true, std::memory_order_release);  // duration_exceeded: nothing to watch
      } else if (ended.load(std::memory_order_relaxed) && !post_done.load(std::memory_order_relaxed)) {
        // After the end: watch the robot come to a stop (and the arc stay off).
        (void)robot.true_pose_now();
        if (welder.state(t).arc == hal::ArcState::on && t - end_t > 0.02) rep.arc_on_at_end = true;
        if (robot.velocity().linear_mm_s.norm() < 1e-3) {
          rep.robot_stopped_after_ms = (t - end_t) * 1e3;
          post_done.store(true, std::memory_order_release);
        } else if (t - end_t > 1.0) {
          post_done.store(true, std::memory_order_release);
        }
      }
      if (!post_done.load(std::memory_order_relaxed)) watch_weld(t);
      if (!ended.load(std::memory_order_relaxed)) {
        watch_arc(t);
        // The supervisor latched in this cycle (it runs after the motion thread, before us):
        // the run ends here even when the motion thread is the one that stalled.
        // The daemon's main loop watches the supervisor itself; here the evaluator does.
        (void)pipeline->emergency_stop(t);
        if (pipeline->fault_latched()) end_run(t, PipelineState::fault);
      }
      loop.wait_next();
    }
    CycleSample c;
    while (telemetry.try_pop(c)) evaluate(c);
  });
  gate = LockstepClock::Reservation();  // release the gate: time may run

  // Observe (not a participant): wait until the pipeline is done or the duration ends.
  while (!post_done.load(std::memory_order_acquire) && !watchdog.tripped() && !clock.stopped()) {
    clock.sleep_until(clock.now_s() + 0.05);
  }
  eval_stop.store(true, std::memory_order_release);
  pipeline->stop();
  evaluator.join();
  if (watchdog.tripped()) rep.watchdog_report = watchdog.report();

  if (!ended.load(std::memory_order_acquire)) {  // the watchdog stopped it
    end_t = clock.now_s();
    end_state = pipeline->state();
    end_fault = pipeline->fault();
    end_metrics = pipeline->metrics();
  }
  const PipelineState st = end_state;
  const bool done = st == PipelineState::finished || st == PipelineState::fault;
  rep.state = to_string(st);
  rep.completed = st == PipelineState::finished;
  rep.sim_time_s = end_t;
  rep.metrics = end_metrics;
  // The threads' CPU times are read as each thread ends: after the stop, not at the run's end.
  rep.metrics.thread_cpu_s = pipeline->metrics().thread_cpu_s;
  rep.measured_weld = pipeline->weld_progress();
  rep.frames = rep.metrics.frames;
  rep.frames_valid = rep.metrics.frames_valid;
  rep.outliers_rejected = rep.metrics.outliers_rejected;
  rep.queue_drops = rep.metrics.queue_drops();
  rep.tracking_error_mm = err.stats();
  rep.orientation_error_deg = ang.stats();
  rep.tracked_length_mm = tracking_started ? std::max(0.0, s_last - s_first) : 0;
  const LatencySummary lat = pipeline->latency();
  rep.latency_samples = lat.samples;
  rep.latency_p50_ms = lat.p50_ms;
  rep.latency_p99_ms = lat.p99_ms;
  rep.latency_max_ms = lat.max_ms;
  const FaultInfo info = pipeline->fault_info();
  const bool latched = info.reason != SafetyFault::none && info.reason != SafetyFault::stop_requested;
  if (st == PipelineState::fault) rep.faults.emplace_back(latched ? info.name() : to_string(end_fault));
  if (!rep.watchdog_report.empty()) rep.faults.emplace_back("lockstep_stall");
  if (!done && rep.watchdog_report.empty()) rep.faults.emplace_back("duration_exceeded");
  const double detected = latched ? info.detected_s : end_t;
  const sim::Fault* cause = nullptr;
  for (const sim::Fault& f : scenario.faults) {
    if (f.at_s <= detected && (cause == nullptr || f.at_s > cause->at_s)) cause = &f;
  }
  for (std::size_t k = 0; k < rep.faults.size(); ++k) {
    FaultRecord fr;
    fr.type = rep.faults[k];
    fr.detected_s = detected;
    fr.at_s = detected;
    if (cause != nullptr) {
      fr.cause = sim::to_string(cause->type);
      fr.at_s = cause->at_s;
      fr.detected_after_ms = (detected - cause->at_s) * 1e3;
    }
    if (k == 0 && latched) {
      fr.arc_off_after_ms = info.arc_off_after_ms;
      fr.arc_was_on = info.arc_was_on;
    }
    rep.fault_records.push_back(fr);
  }
  if (rep.weld) {
    // An arc still on when the run stopped: it "went off" where the torch is now.
    if (arc_was_on) s_arc_off = truth.along(robot.true_pose_now().translation());
    rep.weld->start_gap_mm = s_arc_on;
    rep.weld->end_gap_mm = rep.seam_length_mm - s_arc_off;
    rep.weld->welded_mm = s_arc_off - s_arc_on;
  }
  const hal::WelderState ws_end = welder.state(clock.now_s());
  // What was commanded last (the simulated arc takes arc_off_delay to die out, and time
  // stops with the pipeline's threads).
  if (ws_end.arc_requested) rep.arc_on_at_end = true;
  return true;
}

}  // namespace seamtrack::simrun
