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
  /// A job: several localised welds (--job) or one taught seam (--weld), instead of the one
  /// seam in front of the torch.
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
