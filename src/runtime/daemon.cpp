#include "seamtrack/runtime/daemon.hpp"

#include "seamtrack/hal/factory.hpp"
#include "seamtrack/runtime/control_socket.hpp"
#include "seamtrack/runtime/extraction.hpp"
#include "seamtrack/runtime/pipeline.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#ifdef SEAMTRACK_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

namespace seamtrack::runtime {
namespace {

void notify(const std::string& state) {
#ifdef SEAMTRACK_HAVE_SYSTEMD
  sd_notify(0, state.c_str());  // no-op outside systemd (NOTIFY_SOCKET unset)
#else
  (void)state;
#endif
}

/// The watchdog interval systemd asked for (WatchdogSec; WATCHDOG_USEC), or 0.
double watchdog_interval_s() {
#ifdef SEAMTRACK_HAVE_SYSTEMD
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) return static_cast<double>(usec) * 1e-6;
#endif
  return 0;
}

/// The wall clock counted from the start of the job: the simulated cell's scenario times
/// (scripted faults at_s) are from the start, as in `seamtrack sim`.
class RunClock final : public hal::Clock {
 public:
  RunClock() : t0_(wall_.now_s()) {}
  double now_s() const noexcept override { return wall_.now_s() - t0_; }
  void sleep_until(double t_s) noexcept override { wall_.sleep_until(t_s + t0_); }

 private:
  hal::WallClock wall_;
  double t0_;
};

double r4(double x) { return std::round(x * 1e4) / 1e4; }

double mono_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// One job: the backends and the pipeline, on a clock from the job's start.
struct Job {
  RunClock clock;
  hal::Backends dev;
  std::unique_ptr<Pipeline> pipeline;      // one seam; or
  std::unique_ptr<JobRunner> runner;       // a multi-weld job: its current phase's pipeline
  PipelineState last = PipelineState::idle;
  std::size_t last_phase = 0;              // phases of the runner whose end is logged
  std::size_t logged_start = 0;            // phases of the runner whose start is logged
  bool fault_reported = false;
  bool emergency = false;
  Pipeline* current() const { return runner ? runner->pipeline() : pipeline.get(); }
  ~Job() {
    if (runner) runner->stop();
    if (pipeline) pipeline->stop();
    if (dev.camera) dev.camera->stop();
  }
};

class Daemon {
 public:
  Daemon(const config::CellConfig& cell, const DaemonOptions& opt) : cell_(cell), opt_(opt), t0_(mono_s()) {}

  int run(const std::atomic<bool>& stop, std::atomic<bool>& reload) {
    if (!apply_scenario(cell_)) return kDaemonStartFailed;
    std::unique_ptr<ControlServer> server;
    if (!cell_.control.socket_path.empty()) {
      try {
        server = std::make_unique<ControlServer>(cell_.control.socket_path,
                                                 [this](const std::string& c) { return handle(c); });
      } catch (const std::exception& e) {
        spdlog::error("control socket: {}", e.what());
        return kDaemonStartFailed;
      }
    }
    const double wd = watchdog_interval_s();
    if (wd > 0) spdlog::info("systemd watchdog every {:.3f} s: fed at half of it while the supervisor is healthy", wd);
    if (opt_.start) {
      std::string err;
      std::lock_guard lk(m_);
      if (!start_job(err)) {
        spdlog::error("{}", err);
        return kDaemonStartFailed;
      }
    }
    notify("READY=1");
    spdlog::info("ready: {}", opt_.start ? "the job runs" : "IDLE, waiting for `seamtrack ctl start`");
    int rc = kDaemonFinished;
    double last_ping = -1e9, next_status = 0, next_log = mono_s() + opt_.status_log_s;
    std::string last_status;
    bool reload_pending = false;
    while (!stop.load(std::memory_order_acquire)) {
      if (opt_.max_run_s > 0 && mono_s() - t0_ >= opt_.max_run_s) {
        spdlog::info("--run-for-s {} reached", opt_.max_run_s);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (reload.exchange(false)) reload_pending = true;
      bool healthy = true;
      bool done = false;
      {
        std::unique_lock lk(m_);
        serve_request(lk);
        if (job_) {
          healthy = watch_job(done, rc);
        }
        if (reload_pending && !job_running()) {
          reload_config();
          reload_pending = false;
        } else if (reload_pending && !reload_noted_) {
          spdlog::info("SIGHUP: the config is re-read when the job has ended (state {})", state_name());
          reload_noted_ = true;
        }
        // systemd.
        const double now = mono_s();
        if (healthy && wd > 0 && now - last_ping >= wd / 2) {
          notify("WATCHDOG=1");
          last_ping = now;
        }
        // STATUS= at once when the state, the arc or the fault changes, else once a second.
        const std::string key = status_key();
        if (key != last_status || now >= next_status) {
          notify("STATUS=" + status_line());
          last_status = key;
          next_status = now + 1;
        }
        if (job_running() && opt_.status_log_s > 0 && now >= next_log) {
          spdlog::info("{}", status_line());
          next_log = now + opt_.status_log_s;
        }
      }
      if (job_started_) {
        next_log = mono_s() + opt_.status_log_s;
        job_started_ = false;
      }
      if (done && opt_.once) break;
    }
    const bool asked = stop.load(std::memory_order_acquire);
    notify("STOPPING=1");
    {
      std::lock_guard lk(m_);
      if (job_) {
        const Pipeline* p = job_->current();
        const bool faulted = p != nullptr && p->state() == PipelineState::fault;
        end_job(asked ? "SIGTERM" : "the end of the run");
        if (faulted && opt_.once) rc = kDaemonFault;
      }
    }
    server.reset();
    spdlog::info("seamtrackd exits ({})", rc == kDaemonFault ? "fault" : "clean");
    return rc;
  }

 private:
  // ---- jobs (main thread, under m_) ----

  bool apply_scenario(config::CellConfig& cell) const {
    if (!opt_.scenario.empty()) {
      if (cell.camera.backend != config::CameraBackend::sim) {
        spdlog::error("--scenario is for the simulated cell only (camera.backend is '{}')",
                      config::to_string(cell.camera.backend));
        return false;
      }
      if (!cell.camera.sim) cell.camera.sim = config::SimCameraConfig{};
      cell.camera.sim->scenario = opt_.scenario;
    }
    // A simulated cell: its scenario must load and be the joint the cell is set up for.
    if (std::string err; !hal::check_backends(cell, err)) {
      spdlog::error("{}", err);
      return false;
    }
    return true;
  }

  bool start_job(std::string& err) {
    auto job = std::make_unique<Job>();
    job->dev = hal::create_backends(cell_, job->clock, err);
    if (!job->dev) return false;
    hal::Backends& d = job->dev;
    if (const hal::StartupStatus s = d.camera->open(hal::camera_settings(cell_.camera)); !s) {
      err = "camera: " + s.message;
      return false;
    }
    if (const hal::StartupStatus s = d.robot->connect(); !s) {
      err = "robot: " + s.message;
      return false;
    }
    if (const hal::StartupStatus s = d.welder->connect(); !s) {
      err = "welder: " + s.message;
      return false;
    }
    if (const hal::StartupStatus s = d.camera->start(); !s) {
      err = "camera: " + s.message;
      return false;
    }
    // The simulated cell's scripted thread_stall faults (the fault matrix, the watchdog test).
    const std::function<double(int, double)> stall = d.stall_hook;
    // The job: the one given (--job, --weld), else the simulated cell's seam as a job of one
    // weld (moved to, its start searched, tracked: the arc on from the start to the end);
    // else the seam in front of the torch (real devices without a taught seam).
    plan_ = opt_.job;
    if (!plan_ && d.seam.known) {
      SingleSeam ss;
      ss.name = std::filesystem::path(cell_.camera.sim ? cell_.camera.sim->scenario : std::string("seam"))
                    .stem()
                    .string();
      ss.start_mm = d.seam.start_mm;
      ss.frame = d.seam.frame;
      plan_ = single_seam_job(ss, cell_.joint.type);
    }
    if (plan_) {
      JobRunnerConfig rc = plan_->runner;
      rc.tweak = [stall, user = rc.tweak](PipelineConfig& pc) {
        if (user) user(pc);
        pc.stall_until = stall;
      };
      try {
        job->runner = std::make_unique<JobRunner>(cell_, job->clock, *d.camera, *d.robot, *d.welder,
                                                  plan_->welds, rc);
      } catch (const std::exception& e) {
        err = std::string("job: ") + e.what();
        return false;
      }
      if (job->runner->poll() == JobRunner::Status::failed) {
        err = "job: " + job->runner->error();
        return false;
      }
    } else {
      PipelineConfig pc = PipelineConfig::from_cell(cell_);
      pc.stall_until = stall;
      try {
        job->pipeline = std::make_unique<Pipeline>(pc, job->clock, *d.camera, *d.robot, *d.welder);
      } catch (const std::exception& e) {
        err = std::string("pipeline: ") + e.what();
        return false;
      }
      FreeThreads binder;
      job->pipeline->start(binder);
    }
    // A multi-weld job waiting for the robot's first state to fly from is MOVING already.
    job->last = job->current() ? job->current()->state()
                               : (job->runner ? PipelineState::moving : PipelineState::idle);
    job_ = std::move(job);
    job_start_ = mono_s();
    job_started_ = true;
    last_fault_.clear();
    last_fault_detail_.clear();
    ended_state_.clear();
    ended_job_.reset();
    if (plan_) {
      spdlog::info("job '{}' started: {} welds (camera {}, robot {}, welder {})", plan_->name, plan_->welds.size(),
                   config::to_string(cell_.camera.backend), config::to_string(cell_.robot.backend),
                   config::to_string(cell_.welder.backend));
      log_phases();
    } else {
      spdlog::info("job started: tracking a {} joint at {} mm/s (camera {}, robot {}, welder {})",
                   config::to_string(cell_.joint.type), cell_.tracking.travel_speed_mm_s,
                   config::to_string(cell_.camera.backend), config::to_string(cell_.robot.backend),
                   config::to_string(cell_.welder.backend));
    }
    spdlog::info("state IDLE -> {}", to_string(job_->last));
    return true;
  }

  /// A multi-weld job: one line per phase begun or ended since the last call (every phase
  /// but the current one has ended; the current one ends when it is closed by stop()).
  void log_phases() {
    Job& j = *job_;
    const auto& ph = j.runner->phases();
    for (; j.last_phase < ph.size() && ph[j.last_phase].ended_s >= 0; ++j.last_phase) {
      const JobPhaseReport& r = ph[j.last_phase];
      spdlog::info("job: weld {}/{} {}: {} {} after {:.1f} s ({} frames, {} valid)", r.weld + 1,
                   j.runner->weld_count(), j.runner->weld(r.weld).name, to_string(r.step), to_string(r.state),
                   r.ended_s - r.started_s, r.metrics.frames, r.metrics.frames_valid);
      if (r.step == JobStep::track) log_processing(r.latency, r.metrics);
      if (r.step == JobStep::track && r.weld_progress.started)
        spdlog::info("job: weld {}/{} {}: weld: {:.1f} mm welded; the arc went on {:.2f} mm from the measured path's "
                     "start and off {:.2f} mm before its measured end",
                     r.weld + 1, j.runner->weld_count(), j.runner->weld(r.weld).name, r.weld_progress.welded_mm,
                     r.weld_progress.start_gap_mm, r.weld_progress.end_gap_mm);
    }
    if (!ph.empty() && ph.back().ended_s < 0 && j.logged_start != ph.size()) {
      const JobPhaseReport& r = ph.back();
      const JobWeldPlan& w = j.runner->weld(r.weld);
      if (r.step == JobStep::move) {
        spdlog::info("job: weld {}/{} {}: move to the scan pose (laser on x0 [{:.1f}, {:.1f}, {:.1f}] mm), arc off",
                     r.weld + 1, j.runner->weld_count(), w.name, w.planned_start_mm.x(), w.planned_start_mm.y(),
                     w.planned_start_mm.z());
      } else if (r.step == JobStep::search) {
        spdlog::info("job: weld {}/{} {}: search the start along the scan direction, arc off", r.weld + 1,
                     j.runner->weld_count(), w.name);
      } else if (r.step == JobStep::to_start) {
        const Vec3 f = j.runner->found_start(r.weld).value_or(w.planned_start_mm);
        spdlog::info("job: weld {}/{} {}: start found at [{:.2f}, {:.2f}, {:.2f}] mm, {:.2f} mm from the planned x0; "
                     "back onto it, arc off",
                     r.weld + 1, j.runner->weld_count(), w.name, f.x(), f.y(), f.z(), (f - w.planned_start_mm).norm());
      } else {
        spdlog::info("job: weld {}/{} {}: track, arc on once on the seam", r.weld + 1, j.runner->weld_count(), w.name);
      }
      j.logged_start = ph.size();
    }
  }

  /// The frame -> command processing time (the stages' own time for the frames that reached a
  /// command, not the waits in the queues or for the next control cycle) and each thread's
  /// CPU time per frame grabbed: after the pipeline's stop (docs/benchmarks.md).
  static void log_processing(const LatencySummary& lat, const PipelineMetrics& m) {
    if (lat.samples > 0) {
      spdlog::info("frame -> command: p50 {:.3f} ms, p99 {:.3f} ms, max {:.3f} ms over {} frames", lat.p50_ms,
                   lat.p99_ms, lat.max_ms, lat.samples);
    }
    if (m.frames > 0) {
      const double f = static_cast<double>(m.frames);
      const auto& c = m.thread_cpu_s;
      spdlog::info("CPU per frame: capture {:.1f} us, extraction {:.1f} us, planner {:.1f} us, motion {:.1f} us, "
                   "supervisor {:.1f} us; {} frames dropped (pool {}, seam queue {}, path queue {})",
                   c[0] / f * 1e6, c[1] / f * 1e6, c[2] / f * 1e6, c[3] / f * 1e6, c[4] / f * 1e6, m.queue_drops(),
                   m.pool_exhausted, m.seam_queue_drops, m.path_queue_drops);
    }
  }

  /// Stops the job (arc off and robot stopped first, by the supervisor), joins its threads,
  /// logs the summary and closes the backends.
  void end_job(const char* why) {
    if (!job_) return;
    const PipelineState before = job_state();
    const double t = job_->clock.now_s();
    Pipeline* pp = job_->current();
    if (pp != nullptr) {
      Pipeline& p = *pp;
      p.stop();
      const PipelineMetrics m = p.metrics();
      const FaultInfo fi = p.fault_info();
      if (before != PipelineState::fault && before != PipelineState::finished) {
        spdlog::info("stopped by {} in {}: arc off {:.3f} ms and robot stop {:.3f} ms after the request{}", why,
                     to_string(before), fi.arc_off_after_ms, fi.robot_stop_after_ms,
                     fi.by_supervisor ? "" : " (from the main thread: the supervisor did not answer)");
      }
      spdlog::info("{} after {:.1f} s: {} frames ({} valid), {} outliers rejected, {} queue drops, {} commands",
                   before == PipelineState::fault || before == PipelineState::finished ? to_string(before) : "stopped",
                   t, m.frames, m.frames_valid, m.outliers_rejected, m.queue_drops(), m.commands);
      log_processing(p.latency(), m);
      const WeldProgress w = p.weld_progress();
      if (w.started)
        spdlog::info("weld: {:.1f} mm welded; the arc went on {:.2f} mm from the measured path's start and off {:.2f} mm "
                     "before its measured end",
                     w.welded_mm, w.start_gap_mm, w.end_gap_mm);
    }
    if (job_->runner) {
      job_->runner->stop();
      log_phases();
      const JobRunner& r = *job_->runner;
      ended_job_ = progress_of(r);
      spdlog::info("job '{}' {} after {:.1f} s: {} of {} welds finished", plan_->name,
                   before == PipelineState::finished ? "FINISHED" : to_string(before), t, r.welds_finished(),
                   r.weld_count());
    }
    ended_state_ = before == PipelineState::finished ? "FINISHED" : "IDLE";
    job_.reset();
    if (ended_state_ != to_string(before)) spdlog::info("state {} -> {}", to_string(before), ended_state_);
  }

  /// Once per main-loop turn with a job: state changes, the fault report, the supervisor's
  /// heartbeat. Returns false when the supervisor is not healthy (the watchdog is not fed).
  bool watch_job(bool& done, int& rc) {
    Job& j = *job_;
    if (j.runner) {
      const JobRunner::Status st = j.runner->poll();  // the next phase when one has finished
      log_phases();
      if (st == JobRunner::Status::finished) {
        spdlog::info("state {} -> FINISHED", to_string(j.last));
        spdlog::info("the job is finished: {} welds, arc off", j.runner->weld_count());
        end_job("the job's end");
        done = true;
        rc = kDaemonFinished;
        return true;
      }
      if (st == JobRunner::Status::failed && j.runner->pipeline() == nullptr && !j.fault_reported) {
        j.fault_reported = true;  // a phase could not be built: nothing moves, the arc is off
        last_fault_ = "job_failed";
        last_fault_detail_ = j.runner->error();
        spdlog::error("FAULT job_failed: {}; latched until `seamtrack ctl reset`", last_fault_detail_);
        done = true;
        rc = opt_.once ? kDaemonFault : kDaemonFinished;
      }
    }
    Pipeline* pp = j.current();
    if (pp == nullptr) return true;
    Pipeline& p = *pp;
    const double now = j.clock.now_s();
    bool healthy = p.supervisor_alive(now);
    if (!healthy && !j.emergency) {
      j.emergency = true;
      const bool latched = p.emergency_stop(now);
      spdlog::critical("the supervisor has not run for over {:.0f} ms: arc off and robot stopped from the main "
                       "thread{}; the systemd watchdog is no longer fed",
                       cell_.safety.heartbeat_timeout_s * 1e3, latched ? "" : " (again)");
    }
    const PipelineState s = p.state();
    if (s != j.last) {
      spdlog::info("state {} -> {}", to_string(j.last), to_string(s));
      if (s == PipelineState::tracking) spdlog::info("arc on (the supervisor switched it on)");
      j.last = s;
    }
    if (s == PipelineState::fault && p.fault_latched() && !j.fault_reported) {
      j.fault_reported = true;
      report_fault(p);
      done = true;
      rc = opt_.once ? kDaemonFault : kDaemonFinished;
    }
    if (s == PipelineState::finished && !j.runner) {
      spdlog::info("the seam is finished: arc off");
      end_job("the seam's end");
      done = true;
      rc = kDaemonFinished;
    }
    return healthy;
  }

  void report_fault(const Pipeline& p) {
    const FaultInfo fi = p.fault_info();
    last_fault_ = fi.name();
    last_fault_detail_ = fi.detail();
    spdlog::error("FAULT {} at {:.3f} s: arc off {:.4f} ms after detection (it was {}), robot stop sent {:.4f} ms "
                  "after; latched until `seamtrack ctl reset`",
                  last_fault_detail_, fi.detected_s, fi.arc_off_after_ms, fi.arc_was_on ? "on" : "off",
                  fi.robot_stop_after_ms);
    const std::vector<FlightRecord> rec = p.flight_record();
    spdlog::warn("flight recorder: the last {} supervisor cycles (t_s phase arc frame_age_ms invalid_in_a_row "
                 "buffer tool_mm[3] deviation_mm deviation_deg cmd_mm_s cmd_deg_s state_age_ms fault)",
                 rec.size());
    static const char* phases[] = {"idle", "approach", "tracking", "finishing", "finished", "fault", "moving"};
    std::size_t n = 0;
    for (const FlightRecord& r : rec) {
      spdlog::warn("flight {:.4f} {} {} {:.1f} {} {} {:.3f} {:.3f} {:.3f} {:.4f} {:.3f} {:.3f} {:.3f} {:.1f} {}", r.t_s,
                   phases[static_cast<int>(r.phase)], r.arc_on ? "on" : "off",
                   r.frame_age_s < 0 ? -1.0 : r.frame_age_s * 1e3, r.invalid_in_a_row, r.buffer_size, r.tool_mm[0],
                   r.tool_mm[1], r.tool_mm[2], r.deviation_mm, r.deviation_deg, r.cmd_speed_mm_s,
                   r.cmd_angular_deg_s, r.state_age_s < 0 ? -1.0 : r.state_age_s * 1e3, to_string(r.fault));
      // Paced, so that the asynchronous logger's queue never overruns (nothing is lost).
      if (++n % 256 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    spdlog::warn("flight recorder: end");
  }

  void reload_config() {
    reload_noted_ = false;
    if (opt_.config_path.empty()) {
      spdlog::warn("SIGHUP: no config file to re-read");
      return;
    }
    const config::LoadResult r = config::load_cell_config(opt_.config_path);
    if (!r.ok()) {
      spdlog::error("SIGHUP: {} is not valid; the config in use is kept:", opt_.config_path);
      for (const config::ConfigError& e : r.errors) spdlog::error("  {}", e.to_string());
      return;
    }
    config::CellConfig c = *r.config;
    if (!apply_scenario(c)) {
      spdlog::error("SIGHUP: the config in use is kept");
      return;
    }
    if (c.control.socket_path != cell_.control.socket_path) {
      spdlog::warn("SIGHUP: control.socket_path changed to {}: it takes effect at the next start of seamtrackd",
                   c.control.socket_path);
      c.control.socket_path = cell_.control.socket_path;
    }
    cell_ = c;
    spdlog::info("SIGHUP: {} re-read: {}", opt_.config_path, config::summary(cell_));
  }

  // ---- state ----

  /// The job's state: its (current phase's) pipeline's; a multi-weld job between phases
  /// (waiting for a robot state to fly from) is MOVING, one that could not build a phase FAULT.
  PipelineState job_state() const {
    if (const Pipeline* p = job_->current()) {
      const PipelineState s = p->state();
      // A job's phase has finished but its runner has not taken that in yet (the main loop's
      // next turn does): the job is not finished; status must not say FINISHED beside
      // job_running true and the weld not yet counted.
      if (s == PipelineState::finished && job_->runner && job_->runner->status() == JobRunner::Status::running)
        return PipelineState::finishing;
      return s;
    }
    if (!job_->runner) return PipelineState::idle;
    switch (job_->runner->status()) {
      case JobRunner::Status::finished: return PipelineState::finished;
      case JobRunner::Status::failed: return PipelineState::fault;
      case JobRunner::Status::running: break;
    }
    return PipelineState::moving;
  }

  /// A job runs: not faulted and not finished (a seam that has finished, before the main
  /// loop's next turn ends its job, is no longer running).
  bool job_running() const {
    if (job_ == nullptr) return false;
    const PipelineState s = job_state();
    return s != PipelineState::fault && s != PipelineState::finished;
  }

  std::string state_name() const {
    if (job_) return to_string(job_state());
    return ended_state_.empty() ? "IDLE" : ended_state_;
  }

  std::string status_key() const {
    const Pipeline* p = job_ ? job_->current() : nullptr;
    if (p == nullptr) return state_name();
    std::string key = state_name() + (p->safety().arc_on ? " on" : " off") + (p->fault_latched() ? " fault" : "");
    if (job_->runner) key += fmt::format(" {} {}", job_->runner->weld_index(), to_string(job_->runner->step()));
    return key;
  }

  std::string status_line() const {
    std::string s = state_name();
    if (!job_ || job_->current() == nullptr) return s;
    const Pipeline& p = *job_->current();
    if (job_->runner) {
      const JobRunner& r = *job_->runner;
      s += fmt::format(" (weld {}/{} {}: {})", r.weld_index() + 1, r.weld_count(), r.weld(r.weld_index()).name,
                       to_string(r.step()));
    }
    const PipelineMetrics m = p.metrics();
    s += fmt::format(": {:.1f} s, {} frames ({} valid), arc {}", job_->clock.now_s(), m.frames, m.frames_valid,
                     p.safety().arc_on ? "on" : "off");
    Vec3 q;
    if (p.last_seam_point(q)) s += fmt::format(", seam at [{:.1f}, {:.1f}, {:.1f}] mm", q[0], q[1], q[2]);
    if (p.fault_latched()) s += ", fault " + p.fault_info().detail();
    return s;
  }

  std::string status_json() const {
    nlohmann::ordered_json j;
    j["ok"] = true;
    j["state"] = state_name();
    j["cell"] = cell_.cell.name;
    const Pipeline* p = job_ ? job_->current() : nullptr;
    const bool latched = p != nullptr && p->fault_latched();
    const std::string fault = latched ? std::string(p->fault_info().name()) : last_fault_;
    const std::string detail = latched ? p->fault_info().detail() : last_fault_detail_;
    j["fault"] = fault.empty() ? nullptr : nlohmann::ordered_json(fault);
    j["fault_detail"] = detail.empty() ? nullptr : nlohmann::ordered_json(detail);
    j["job_running"] = job_running();
    j["arc"] = p != nullptr && p->safety().arc_on ? "on" : "off";
    const PipelineMetrics m = p != nullptr ? p->metrics() : PipelineMetrics{};
    j["counters"] = {{"frames", m.frames},
                     {"frames_valid", m.frames_valid},
                     {"outliers_rejected", m.outliers_rejected},
                     {"queue_drops", m.queue_drops()},
                     {"commands", m.commands},
                     {"command_errors", m.command_errors}};
    Vec3 q;
    if (p != nullptr && p->last_seam_point(q)) {
      j["last_seam_mm"] = {std::round(q[0] * 1e3) / 1e3, std::round(q[1] * 1e3) / 1e3, std::round(q[2] * 1e3) / 1e3};
    } else {
      j["last_seam_mm"] = nullptr;
    }
    j["latency_ms"] = {{"last", r4(p != nullptr ? p->last_latency_ms() : 0.0)},
                       {"max", r4(p != nullptr ? p->max_latency_ms() : 0.0)}};
    j["deviation_mm"] = r4(p != nullptr ? p->safety().deviation_mm : 0.0);
    // Where the arc burned along the measured path (null until it goes on).
    const WeldProgress w = p != nullptr ? p->weld_progress() : WeldProgress{};
    if (w.started) {
      j["weld"] = {{"start_gap_mm", r4(w.start_gap_mm)},
                   {"end_gap_mm", r4(w.end_gap_mm)},
                   {"welded_mm", r4(w.welded_mm)},
                   {"arc_off", w.ended}};
    } else {
      j["weld"] = nullptr;
    }
    j["job_time_s"] = r4(job_ ? job_->clock.now_s() : 0.0);
    j["uptime_s"] = r4(mono_s() - t0_);
    // A job (--job, --weld, the simulated cell's seam): which weld, which step; the job the
    // last start ran, or before any start the one given (null: real devices tracking the
    // seam in front of the torch, or the simulated cell before its first start).
    if (const std::optional<DaemonJob>& plan = plan_ ? plan_ : opt_.job; plan) {
      nlohmann::ordered_json jj;
      jj["name"] = plan->name;
      jj["welds"] = plan->welds.size();
      // The running job's progress; after it, where the last one ended (until the next start).
      const JobRunner* r = job_ ? job_->runner.get() : nullptr;
      const std::optional<JobProgress> at = r != nullptr ? progress_of(*r) : ended_job_;
      jj["weld"] = at ? nlohmann::ordered_json(at->weld) : nlohmann::ordered_json(nullptr);
      jj["weld_name"] = at ? nlohmann::ordered_json(at->weld_name) : nlohmann::ordered_json(nullptr);
      jj["step"] = at ? nlohmann::ordered_json(at->step) : nlohmann::ordered_json(nullptr);
      jj["welds_finished"] = at ? at->welds_finished : 0;
      j["job"] = jj;
    } else {
      j["job"] = nullptr;
    }
    return j.dump();
  }

  // ---- control requests: the server thread asks, the main loop does ----

  enum class Request { none, start, stop, reset };

  static std::string reply_error(const std::string& what) {
    nlohmann::ordered_json j;
    j["ok"] = false;
    j["error"] = what;
    return j.dump();
  }

  std::string handle(const std::string& cmd) {
    std::unique_lock lk(m_);
    if (cmd == "status") return status_json();
    Request r = Request::none;
    if (cmd == "start") r = Request::start;
    if (cmd == "stop") r = Request::stop;
    if (cmd == "reset") r = Request::reset;
    if (r == Request::none) return reply_error("unknown command '" + cmd + "' (expected status, start, stop or reset)");
    if (pending_ != Request::none) return reply_error("busy with another request");
    pending_ = r;
    answer_.reset();
    // The main loop serves it within one turn (20 ms); starting a job may take a little longer.
    if (!cv_.wait_for(lk, std::chrono::seconds(10), [this] { return answer_.has_value(); })) {
      pending_ = Request::none;
      return reply_error("the daemon did not answer within 10 s");
    }
    std::string a = *answer_;
    answer_.reset();
    return a;
  }

  void serve_request(std::unique_lock<std::mutex>&) {
    if (pending_ == Request::none) return;
    const Request r = pending_;
    pending_ = Request::none;
    const std::string st = state_name();
    std::string answer;
    if (r == Request::start) {
      if (job_) {
        answer = reply_error(job_state() == PipelineState::fault
                                 ? "in FAULT (" + last_fault_detail_ + "): `seamtrack ctl reset` first"
                                 : "a job is already running (state " + st + ")");
      } else {
        spdlog::info("control: start");
        std::string err;
        if (start_job(err)) {
          answer = status_json();
        } else {
          spdlog::error("start refused: {}", err);
          answer = reply_error("cannot start: " + err);
        }
      }
    } else if (r == Request::stop) {
      if (job_ && job_state() != PipelineState::fault) {
        spdlog::info("control: stop");
        end_job("`seamtrack ctl stop`");
      }
      answer = status_json();  // stopping when nothing runs is not an error
    } else {
      if (job_ && job_state() == PipelineState::fault) {
        spdlog::info("control: reset of FAULT {}", last_fault_detail_);
        end_job("reset");
        ended_state_ = "IDLE";
        last_fault_.clear();
        last_fault_detail_.clear();
        answer = status_json();
      } else {
        answer = reply_error("nothing to reset (state " + st + ")");
      }
    }
    answer_ = answer;
    cv_.notify_all();
  }

  std::mutex m_;
  std::condition_variable cv_;
  config::CellConfig cell_;
  DaemonOptions opt_;
  double t0_ = 0, job_start_ = 0;
  std::unique_ptr<Job> job_;
  std::optional<DaemonJob> plan_;  // the job the last start ran (opt_.job, or the simulated seam's)
  std::string ended_state_;  // after a job: FINISHED or IDLE
  /// Where a multi-weld job is (ctl status): its weld (from 1), the weld's name, the step, the
  /// welds finished so far. Kept after the job ends, until the next start.
  struct JobProgress {
    std::size_t weld = 0;
    std::string weld_name, step;
    std::size_t welds_finished = 0;
  };
  std::optional<JobProgress> ended_job_;
  static JobProgress progress_of(const JobRunner& r) {
    return {r.weld_index() + 1, r.weld(r.weld_index()).name, to_string(r.step()), r.welds_finished()};
  }
  std::string last_fault_, last_fault_detail_;
  Request pending_ = Request::none;
  std::optional<std::string> answer_;
  bool reload_noted_ = false;
  bool job_started_ = false;  // the main loop restarts its progress log
};

}  // namespace

DaemonJob single_seam_job(const SingleSeam& seam, config::JointType joint) {
  JobWeldPlan p;
  p.name = seam.name;
  p.joint = joint;
  p.planned_start_mm = seam.start_mm;
  p.planned_end_mm = seam.end_mm;
  p.scan_direction = seam.frame.col(0);
  p.start_posture = seam.frame;
  DaemonJob j;
  j.name = seam.name;
  j.welds = {p};
  j.runner.search = seam.search;
  j.runner.transit.up = -seam.frame.col(2);
  j.runner.transit.plane_point_mm = seam.start_mm;
  j.runner.transit.clearance_mm = seam.clearance_mm;
  return j;
}

int run_daemon(const config::CellConfig& cell, const DaemonOptions& opt, const std::atomic<bool>& stop,
               std::atomic<bool>& reload) {
  Daemon d(cell, opt);
  return d.run(stop, reload);
}

}  // namespace seamtrack::runtime
