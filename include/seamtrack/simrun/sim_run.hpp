#pragma once
// A closed-loop run of the tracking pipeline against the simulated cell, in lockstep, with
// the errors measured against the simulator's ground truth (docs/pipeline.md). Used by
// `seamtrack sim` and the closed-loop tests. Not a real-time path: it allocates freely.
//
// The pipeline's four threads and one evaluator thread are participants of one
// LockstepClock (reserved in that order, so a run is repeatable): the evaluator wakes right
// after the motion thread at every control cycle, reads the cycle's telemetry sample and
// compares the simulated robot's TRUE tool pose with the true tracking target curve
// Q(s) = tool_pose_on_seam(s) * T(alpha, beta, d).
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/runtime/pipeline.hpp"
#include "seamtrack/sim/scenario.hpp"

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace seamtrack::simrun {

struct SimRunOptions {
  bool keep_trace = false;      // fill SimReport::trace (one row per control cycle)
  double watchdog_s = 20;       // wall seconds without simulated progress: abort the run
  /// Called on the pipeline's configuration before the pipeline is built (tests).
  std::function<void(runtime::PipelineConfig&)> tweak;
};

struct ErrorStats {
  double mean = 0, max = 0, rmse = 0;
  std::uint64_t n = 0;
};

struct SimTraceRow {
  double t_s = 0;
  runtime::PipelineState state = runtime::PipelineState::idle;
  MotionStatus status = MotionStatus::buffer_dry;
  bool evaluated = false;     // a tracking sample (counted in the error statistics)
  double s_mm = 0;            // arc length of the nearest true target
  double error_mm = 0;        // tool point -> nearest point of the true target curve
  double orientation_deg = 0; // tool orientation vs the true tracking posture there
  Vec3 tool_mm = Vec3::Zero();   // true tool point
  Vec3 truth_mm = Vec3::Zero();  // nearest point of the true target curve
  double speed_mm_s = 0;         // commanded
  double angular_deg_s = 0;      // commanded
  std::size_t buffer = 0;
  double lookahead_mm = 0;
};

/// A fault that ended a run. type: what the supervisor latched (camera_timeout, ...; for the
/// pipeline's own faults their name: seam_lost, ...). cause: the scenario's scripted fault
/// that caused it (the latest one at or before the detection; empty when none was scripted:
/// the pipeline found the fault itself). at_s: the cause's onset, or the detection time when
/// there is no cause. detected_after_ms: from the cause's onset to the supervisor cycle that
/// latched it (empty without a cause). arc_off_after_ms: from that detection to the arc-off
/// command returned, measured on the steady clock (the CPU time of the reaction; empty when
/// the supervisor did not latch, e.g. duration_exceeded). detected_s: simulated detection time.
struct FaultRecord {
  std::string type;
  std::string cause;
  double at_s = 0;
  double detected_s = 0;
  std::optional<double> detected_after_ms;
  std::optional<double> arc_off_after_ms;
  bool arc_was_on = false;
};

struct SimReport {
  bool completed = false;
  std::string state;          // to_string(PipelineState)
  double sim_time_s = 0;
  std::uint64_t frames = 0, frames_valid = 0, outliers_rejected = 0, queue_drops = 0;
  ErrorStats tracking_error_mm;
  ErrorStats orientation_error_deg;
  double seam_length_mm = 0, tracked_length_mm = 0;
  double latency_p50_ms = 0, latency_p99_ms = 0, latency_max_ms = 0;
  std::uint64_t latency_samples = 0;
  std::vector<std::string> faults;        // the faults' types (fault_records in the same order)
  std::vector<FaultRecord> fault_records;
  runtime::PipelineMetrics metrics;
  runtime::WeldProgress measured_weld;  // the pipeline's own account (what the daemon's status says)
  // Checks on every command sent (all cycles, not only while tracking).
  bool commands_finite = true;
  double max_speed_mm_s = 0, max_angular_rad_s = 0;
  double max_speed_step_mm_s = 0, max_angular_step_rad_s = 0;  // change per control cycle
  // The limits they are checked against.
  double limit_speed_mm_s = 0, limit_angular_rad_s = 0, limit_speed_step_mm_s = 0, limit_angular_step_rad_s = 0;
  // Every target that entered the look-ahead buffer, against the true target curve.
  double max_target_error_mm = 0;
  std::uint64_t targets_checked = 0;
  std::vector<SimTraceRow> trace;        // keep_trace
  std::vector<Vec3> seam_mm, target_mm;  // the true seam and target curve every 1 mm (plots)
  std::string watchdog_report;           // non-empty when the lockstep watchdog stopped the run
  // The arc, as the simulated welder saw it.
  double arc_on_s = -1;          // first time the arc burned (-1: never)
  double arc_burn_s = 0;         // total time it burned
  bool arc_on_at_end = false;    // must be false whatever happened
  /// Where the arc burned, along the true seam (the torch's tool point projected on the true
  /// target curve, continued straight past its ends): from the seam's start to where the arc
  /// first went on, from where it last went off to the seam's end (negative: burning before
  /// the start or past the end), and the length between (empty: the arc never burned).
  struct Weld {
    double start_gap_mm = 0, end_gap_mm = 0, welded_mm = 0;
    bool off_seen = false;  // the arc went off before the run's end (else end_gap is where the torch was)
  };
  std::optional<Weld> weld;
  /// After a latched fault or the end, the run goes on (up to 1 s of simulated time) until the
  /// robot's true speed is below 0.001 mm/s: how long that took (empty: it did not stop).
  std::optional<double> robot_stopped_after_ms;
  double robot_speed_at_end_mm_s = 0;  // true speed when the run ended
};

/// Builds the simulated cell for `scenario` (the extractor's joint comes from the
/// scenario's workpiece), runs the pipeline until it finishes, faults, or the scenario's
/// duration_s ends, and measures it. False with `error` when the cell or the pipeline
/// cannot be built (a message naming what is wrong).
bool run_sim(const config::CellConfig& cell, const sim::Scenario& scenario, const SimRunOptions& options,
             SimReport& report, std::string& error);

}  // namespace seamtrack::simrun
