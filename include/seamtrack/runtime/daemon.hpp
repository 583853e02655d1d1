#pragma once
// seamtrackd's main job (docs/pipeline.md, "The daemon"): the cell's HAL backends, the
// tracking pipeline on the wall clock, until the seam is finished, a fault latches, a stop
// is asked (SIGTERM / SIGINT) or max_run_s has passed. Start-up errors are logged with what
// was wrong; the same pipeline code runs in `seamtrack sim` on the lockstep clock.
#include "seamtrack/config/cell_config.hpp"

#include <atomic>
#include <string>

namespace seamtrack::runtime {

struct DaemonOptions {
  /// The simulated cell's scenario, instead of camera.sim.scenario (empty: the config's).
  std::string scenario;
  /// Stop after this long (wall seconds; 0: run until finished, fault or stop).
  double max_run_s = 0;
};

/// Exit codes of seamtrackd's run: 0 the seam finished (or a stop was asked), 3 the run
/// ended in a fault, 1 the cell could not be started.
constexpr int kDaemonFinished = 0, kDaemonStartFailed = 1, kDaemonFault = 3;

/// Runs the cell. `stop` is polled every 50 ms (set it from a signal handler).
int run_cell(const config::CellConfig& cell, const DaemonOptions& options, const std::atomic<bool>& stop);

}  // namespace seamtrack::runtime
