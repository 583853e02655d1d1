#pragma once
// seamtrackd's life cycle (docs/safety.md, "The daemon"): the cell's control socket, jobs
// (the HAL backends and the tracking pipeline with its supervisor, on the wall clock) started
// and stopped on request, systemd notifications (READY=1, STATUS=, WATCHDOG=1 only while the
// supervisor is healthy), SIGTERM / SIGINT (arc off and robot stopped first, then the threads
// joined), SIGHUP (the config re-read, only when idle).
//
// States: IDLE (no job) -> APPROACH -> TRACKING (arc on) -> FINISHING -> FINISHED, and FAULT
// (latched until `seamtrack ctl reset`). Start-up errors are logged with what was wrong.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/runtime/job_runner.hpp"

#include <atomic>
#include <optional>
#include <string>
#include <vector>

namespace seamtrack::runtime {

/// A multi-weld job (issue 9): its welds where the localisation put them (seamtrackd --job
/// FILE --cloud FILE localises at start-up); each start runs them all (JobRunner).
struct DaemonJob {
  std::string name;
  std::vector<JobWeldPlan> welds;
  JobRunnerConfig runner;
};

/// One seam as a job of one weld: moved to its scan pose, its start searched along its
/// direction (or not: `search`), tracked from there with the arc on to its end (or the
/// plates'). The moves cross clearance_mm above the plane through the start, square to the
/// seam frame's -Z. seamtrackd --weld FILE (a taught seam), and the simulated cell's seam
/// when no job is given (hal::Backends::seam).
struct SingleSeam {
  std::string name = "seam";
  Vec3 start_mm = Vec3::Zero();
  Mat3 frame = Mat3::Identity();  // X along the seam, Z into the work (JobWeldPlan::start_posture)
  std::optional<Vec3> end_mm;     // nullopt: the plates' end
  bool search = true;
  double clearance_mm = 30;
};
DaemonJob single_seam_job(const SingleSeam& seam, config::JointType joint);

struct DaemonOptions {
  /// The simulated cell's scenario, instead of camera.sim.scenario (empty: the config's).
  std::string scenario;
  /// Stop after this long (wall seconds, from start-up; 0: until asked to stop).
  double max_run_s = 0;
  /// Start a job at once, as `seamtrack ctl start` would.
  bool start = false;
  /// Exit when the first job ends: 0 finished or stopped, 3 fault (after the reaction and the
  /// flight recorder are in the log).
  bool once = false;
  /// The config file, re-read on SIGHUP (empty: SIGHUP is ignored with a warning).
  std::string config_path;
  /// Log a status line this often while a job runs (0: only state changes).
  double status_log_s = 5;
  /// A job: several localised welds (--job) or one taught seam (--weld). Without one, the
  /// simulated cell runs its workpiece's seam as a job of one weld (single_seam_job); real
  /// devices track the seam in front of the torch from where it stands.
  std::optional<DaemonJob> job;
};

/// Exit codes: 0 the run ended normally (stop asked, or --once and the seam finished), 1 the
/// cell could not be started (config, backends, control socket), 3 --once and the job faulted.
constexpr int kDaemonFinished = 0, kDaemonStartFailed = 1, kDaemonFault = 3;

/// Runs the daemon until `stop` (polled every 20 ms: set it from SIGTERM / SIGINT), max_run_s,
/// or the end of the job with `once`. `reload` is set by SIGHUP and cleared here.
int run_daemon(const config::CellConfig& cell, const DaemonOptions& options, const std::atomic<bool>& stop,
               std::atomic<bool>& reload);

}  // namespace seamtrack::runtime
