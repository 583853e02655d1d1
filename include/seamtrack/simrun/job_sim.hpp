#pragma once
// A multi-weld job in the simulated cell (issue 9, MULTI §3.2): for each weld, from where the
// localisation says it is,
//   1. the start posture and the scan pose: the torch backed off so the laser line, which
//      stands look_ahead ahead of the torch, falls on the planned start x0, the tool point
//      the weld's pitch off the seam;
//   2. the exact start (Fig. 11): the robot moves along the scan direction Gamma, frames
//      rendered and extracted at the camera's rate, until the stripe's length passes the
//      threshold (StartPointSearch); the start is the seam line measured past the crossing,
//      carried back to it (or step and shoot: closed_loop_search = false);
//   3. tracking, arc on, from there to the end: the closed-loop run of the real pipeline
//      (run_sim) with the torch where the search left it (the search's error included);
//      arc off at the end;
//   4. the transit to the next weld's scan pose, arc off: transit_waypoints flown by the
//      velocity law against a simulated robot (fly_transit), the clearance above the
//      workpiece's top plane measured on the flown path.
// Each weld is tracked in a simulated cell of its own whose first workpiece is that weld and
// whose more_workpieces are the job's other welds: the camera sees one joint at a time, the
// one nearest its laser line.
// The search and the transit are flown in closed loop (the cell's simulated robot, the
// velocity law under a WaypointMove) on a manual clock; tracking runs the pipeline's threads
// in lockstep against the simulated robot. No supervisor watches the search or the transit
// (the daemon's job runner will). Not a real-time path.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/core/job_motion.hpp"
#include "seamtrack/runtime/job_runner.hpp"
#include "seamtrack/simrun/sim_run.hpp"
#include "seamtrack/sim/scenario.hpp"

#include <optional>
#include <string>
#include <vector>

namespace seamtrack::simrun {

/// One weld: the plan the controller has (base frame; JobWeldPlan: planned x0, Gamma, B_R_t,
/// torch angles, posture change) and the truth the simulator builds.
struct SimJobWeld : runtime::JobWeldPlan {
  sim::WorkpieceSpec truth;  // joint and the TRUE seam (base frame)
};

/// The transit flown: the velocity law through the waypoints against a simulated robot.
struct TransitFlight {
  bool reached = false;         // WaypointMove arrived: at rest within 0.2 mm and 0.2 deg of
                                // the last waypoint (flown again at 2 mm/s, up to 5 times,
                                // when the robot's lag left it short or past)
  int settles = 0;              // how many times the last waypoint was flown again
  double time_s = 0;            // simulated
  double path_mm = 0;           // length of the true tool path
  double min_clearance_mm = 0;  // lowest height of the tool point above the workpiece's top
                                // (TransitConfig up/plane) while crossing: between two
                                // waypoints at the clearance height (-1: no such segment)
  double max_speed_mm_s = 0;    // of the true tool
  double final_error_mm = 0, final_error_deg = 0;  // to the last waypoint
};

struct SimJobOptions {
  /// The stripe's total length in pixels. Both plates of a simulated joint begin at x0, so
  /// the stripe appears there; a laser plane not square to the seam sweeps over the plates'
  /// edge, and the stripe grows over a millimetre or so. The threshold is about half the
  /// whole stripe (740-810 px in config/sim-cell.yaml): the length passes it where the plane
  /// crosses the seam line, the stripe's middle.
  StartSearchConfig search{350, StartLength::longer, 40, 2, 10};
  double search_step_mm = 0.5;       // tool travel per frame while scanning (step and shoot)
  /// The search in closed loop instead: the robot moving along Gamma at search_speed_mm_s
  /// (WaypointMove, the cell's robot model), frames at the camera's rate placed with the
  /// measured pose at their time (PoseHistory), as the daemon would run it.
  bool closed_loop_search = true;
  double search_speed_mm_s = 3;
  TransitConfig transit;             // up / plane_point_mm: the localised workpiece's top
  double transit_speed_mm_s = 60;    // the velocity law's speed between welds (<= the cell's limit)
  double posture_blend_mm = 10;      // the posture change's blend (PathBuilderConfig::change_blend_mm)
  sim::ImagingSpec imaging;          // disturbances of every weld's images
  std::uint64_t seed = 1;
  double weld_duration_s = 90;       // simulated time limit of each weld's tracking run
  SimRunOptions run;                 // for the tracking runs
};

struct SimWeldReport {
  std::string name;
  StartSearchStatus search = StartSearchStatus::not_found;
  int search_frames = 0;
  double planned_start_error_mm = 0;  // the localisation's x0 against the truth
  double start_error_mm = 0;          // the start found by the search against the truth
  Vec3 found_start_mm = Vec3::Zero();
  bool tracked = false;               // the tracking run was made (the start was found)
  SimReport tracking;                 // its report: state, tracking error, arc, faults
  std::vector<Transform> transit;     // waypoints to the next weld (empty for the last)
  TransitFlight flight;               // the transit flown (the last weld: none)
  bool arc_off_for_transit = false;   // the welder's arc was off when the transit began
  double posture_change_s_mm = -1;    // x_m's distance along Gamma from the found start (-1: no change)
};

struct SimJobReport {
  std::vector<SimWeldReport> welds;
  bool completed = false;  // every weld found and FINISHED, the arc off between and after
};

/// Flies `waypoints` from `from` with a WaypointMove on the cell's velocity law (its limits,
/// speed options.transit_speed_mm_s) against a simulated robot (the cell's robot model), at
/// the control rate, bounded in simulated time. The clearance is measured with options.transit.
TransitFlight fly_transit(const config::CellConfig& cell, const Transform& from, const std::vector<Transform>& waypoints,
                          const SimJobOptions& options);

/// Runs the job. False with `error` when a weld's cell or run cannot be built; a weld whose
/// start is not found is reported (search status) and the job stops there.
bool run_job_sim(const config::CellConfig& cell, const std::vector<SimJobWeld>& welds, const SimJobOptions& options,
                 SimJobReport& report, std::string& error);

}  // namespace seamtrack::simrun
