#pragma once
// The daemon's multi-weld job (issue 9, MULTI §3.2; docs/jobs.md "The daemon runs a job"):
// the welds as the localisation placed them, run one after another as supervised phases of
// the tracking pipeline on the cell's own backends:
//   for each weld
//     move   the robot from where it is to the weld's scan pose (the laser on the planned
//            start x0, the torch at the start posture B_R_t, the tool point the weld's pitch
//            off the seam): transit_waypoints (lift, across above the workpiece's top at the
//            clearance height, down to the approach point on the sphere of eq. 25) and the
//            scan pose, flown by a move pipeline (PipelineConfig::move_waypoints, MOVING,
//            the arc off, camera and robot watched by the supervisor);
//     search the exact start (MULTI Fig. 11): a search pipeline (PipelineConfig::search,
//            SEARCHING) moves the robot along +-Gamma at 3 mm/s until the stripe's length
//            passes the threshold; the start is the seam line measured past the crossing;
//     to_start back to the scan pose at the found start (a move, as above);
//     track  a tracking pipeline with the weld's torch angles (alpha, beta, d) and its
//            posture change at x_m: APPROACH (creeping along the seam until the look-ahead
//            buffer holds the start), TRACKING with the arc on, FINISHING, FINISHED with
//            the arc off where the plates end.
// Each phase is one Pipeline on the same camera, robot and welder; the next is built and
// started when the current one is FINISHED and stopped. The first FAULT ends the job: it
// stays latched in that phase's pipeline (arc off, robot stopped) until the owner stops
// the runner.
//
// Not a real-time path: poll() is called by the owner's thread (the daemon's main loop, a
// test's observer; never a lockstep participant), and building a phase allocates, between
// phases, with the robot at rest. The phases' own threads are the real-time ones.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/core/job_motion.hpp"
#include "seamtrack/core/trajectory.hpp"
#include "seamtrack/runtime/pipeline.hpp"

#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace seamtrack::runtime {

/// One weld as the controller plans it (base frame): where the localisation put it.
struct JobWeldPlan {
  std::string name;
  config::JointType joint = config::JointType::fillet;
  Vec3 planned_start_mm = Vec3::Zero();   // x0 from the localisation
  /// x1 from the localisation: tracking ends where the seam crosses it (normal to x1 - x0;
  /// PipelineConfig::weld_end), or at the plates' end if that comes first. Nullopt: the
  /// plates' end.
  std::optional<Vec3> planned_end_mm;
  Vec3 scan_direction = Vec3::UnitX();    // Gamma (any length > 0)
  Mat3 start_posture = Mat3::Identity();  // B_R_t at the start (eq. 24); X should lie along Gamma
  /// alpha, beta, d of the weld (the job file's); nullopt: the cell's tracking angles.
  std::optional<TorchAngles> torch;
  /// The posture change (MULTI Fig. 9): x_m where the localisation put it (base frame) and
  /// the angles after it. Tracking switches where its path passes x_m
  /// (PathBuilderConfig::change_point_mm).
  struct PostureChange {
    Vec3 at_mm = Vec3::Zero();
    TorchAngles after;
  };
  std::optional<PostureChange> posture_change;
};

struct JobRunnerConfig {
  /// The exact start searched along Gamma before tracking (false: tracking begins at the
  /// localised x0, its APPROACH creeping on to the first valid frames).
  bool search = true;
  SearchPhaseConfig search_phase;   // gamma is each weld's scan direction
  TransitConfig transit;            // up / plane_point_mm: the localised workpiece's top
  double move_speed_mm_s = 60;      // the moves' speed (<= the cell's robot limit)
  double posture_blend_mm = 10;     // the posture change's blend (PathBuilderConfig::change_blend_mm)
  double robot_state_timeout_s = 1; // a phase that cannot read where the robot is fails after this
  /// Called on every phase's PipelineConfig before its pipeline is built (tests, the
  /// simulated cell's fault hook).
  std::function<void(PipelineConfig&)> tweak;
};

/// A weld's own tracking settings on a phase's configuration: its torch angles (alpha, beta,
/// d), its posture change at x_m (blended over blend_mm) and its end x1 (the plane through
/// it normal to the planned x1 - x0).
void apply_weld_tracking(PipelineConfig& pc, const JobWeldPlan& w, double blend_mm);

/// The scan pose: the tool at the start posture with the laser on `point` and the tool
/// point standoff_mm off it along the posture's -Z (the weld's pitch: the wire tip never
/// touches the plate), the laser's look-ahead (config::laser_look_ahead_mm) back along the
/// posture's X.
Transform scan_pose(const config::CellConfig& cell, const Mat3& posture, const Vec3& point, double standoff_mm = 0);

enum class JobStep : std::uint8_t { move, search, to_start, track };
const char* to_string(JobStep s);  // "move", "search", "to_start", "track"

/// One phase as it ended (or as it is, for the current one).
struct JobPhaseReport {
  std::size_t weld = 0;
  JobStep step = JobStep::move;
  PipelineState state = PipelineState::idle;  // the pipeline's state at its end: FINISHED, FAULT
  std::string fault;                // FaultInfo::name() when it faulted
  std::string fault_detail;
  double started_s = 0, ended_s = -1;  // clock time
  PipelineMetrics metrics;
  LatencySummary latency;              // its frame -> command processing times
  std::optional<Vec3> found_start_mm;  // search: the start it found (base frame)
  WeldProgress weld_progress;          // track: the arc along the measured path (once ended)
};

class JobRunner {
 public:
  /// Starts a phase's pipeline (its threads); default: FreeThreads (the wall clock). A
  /// lockstep test reserves its gate around it.
  using Starter = std::function<void(Pipeline&)>;

  /// Throws std::invalid_argument on an empty job, a weld whose scan direction is zero or
  /// not finite, or whose planned end is within 1 mm of its start (start-up). The backends
  /// must be open and started (the camera) and connected (robot, welder); they must outlive
  /// the runner.
  JobRunner(const config::CellConfig& cell, hal::Clock& clock, hal::Camera& camera, hal::Robot& robot,
            hal::Welder& welder, std::vector<JobWeldPlan> welds, JobRunnerConfig config, Starter starter = {});
  ~JobRunner();
  JobRunner(const JobRunner&) = delete;
  JobRunner& operator=(const JobRunner&) = delete;

  enum class Status : std::uint8_t { running, finished, failed };
  /// Once per owner's turn: starts the first phase, or the next one when the current phase
  /// has FINISHED (its pipeline stopped first). A phase that cannot be built (no robot state
  /// within robot_state_timeout_s, a bad configuration) fails the job with error().
  Status poll();
  Status status() const { return status_; }
  /// The current phase's pipeline (nullptr before the first or after the job finished).
  Pipeline* pipeline() const { return pipeline_.get(); }
  std::size_t weld_index() const { return weld_; }
  std::size_t weld_count() const { return welds_.size(); }
  const JobWeldPlan& weld(std::size_t i) const { return welds_.at(i); }
  /// The start the search found for weld i (nullopt: not searched yet, or no search).
  std::optional<Vec3> found_start(std::size_t i) const { return found_.at(i); }
  JobStep step() const { return step_; }
  /// The welds whose track phase FINISHED (the arc went off at their end).
  std::size_t welds_finished() const;
  /// Every phase begun so far, the current one last (its state as of the last poll).
  const std::vector<JobPhaseReport>& phases() const { return phases_; }
  /// Why the job failed when it was not a pipeline's fault (a phase could not be built).
  const std::string& error() const { return error_; }
  /// Stops the current pipeline (arc off and robot stopped by its supervisor first). The
  /// runner is then done: poll() starts nothing more.
  void stop();

  /// The phase's pipeline configuration (for tests and the log): the move's waypoints
  /// from `from`, or the weld's tracking settings.
  PipelineConfig phase_config(std::size_t weld, JobStep step, const Transform& from) const;

 private:
  bool start_phase(std::size_t weld, JobStep step);
  JobStep next_step(JobStep s) const;
  void close_phase();

  config::CellConfig cell_;
  hal::Clock& clock_;
  hal::Camera& camera_;
  hal::Robot& robot_;
  hal::Welder& welder_;
  std::vector<JobWeldPlan> welds_;
  JobRunnerConfig cfg_;
  Starter starter_;
  std::unique_ptr<Pipeline> pipeline_;
  std::vector<JobPhaseReport> phases_;
  std::vector<std::optional<Vec3>> found_;
  std::size_t weld_ = 0;
  JobStep step_ = JobStep::move;
  Status status_ = Status::running;
  bool begun_ = false, stopped_ = false;
  double waiting_since_s_ = -1;  // waiting for a robot state to build a move from
  double fault_seen_s_ = -1;     // the phase's pipeline said FAULT before its supervisor latched
  static constexpr double kLatchWait_s = 0.5;  // at most this long for that latch
  std::string error_;
};

}  // namespace seamtrack::runtime
