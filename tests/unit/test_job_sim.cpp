// A multi-weld job in the simulated cell (issue 9): for each weld the start is searched from
// where the localisation put it, tracked with the arc on to the end, and the arc is off for
// the transit to the next weld.
#include "seamtrack/simrun/job_sim.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "seamtrack/sim/workpiece.hpp"
#include "sim_support.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <numbers>

using namespace seamtrack;
using namespace seamtrack::runtime;
using namespace seamtrack::simrun;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

sim::WorkpieceSpec fillet(std::vector<Vec3> pts) { return test::fillet_spec(std::move(pts)); }

/// The weld as the controller plans it: the true start displaced by `err` (the localisation's
/// error), the true start posture turned by `turn_deg` about the base Z, Gamma along its X.
SimJobWeld planned(const std::string& name, const sim::WorkpieceSpec& truth, const Vec3& err, double turn_deg) {
  const Transform start = test::workpiece_of(truth).tool_pose_on_seam(0);
  SimJobWeld w;
  w.name = name;
  w.truth = truth;
  w.planned_start_mm = start.translation() + err;
  w.start_posture = rot_z(turn_deg * kDeg) * start.linear();
  w.scan_direction = w.start_posture.col(0);
  return w;
}

}  // namespace

TEST(JobSim, TheLaserLooksAheadOfTheTorch) {
  const config::CellConfig cell = test::sim_cell();
  const auto la = config::laser_look_ahead_mm(cell);
  ASSERT_TRUE(la.has_value());
  EXPECT_NEAR(*la, 50, 1.0);  // config/sim-cell.yaml: the laser line 50 mm ahead
  const Mat3 r = rotation_from_rpy(std::numbers::pi, 0, 0.3);
  const Transform p = scan_pose(cell, r, Vec3(400, 0, 200));
  EXPECT_LT((p * Vec3(*la, 0, 0) - Vec3(400, 0, 200)).norm(), 1e-9);
  // Stood off 15 mm: the point is 15 mm along the tool's Z from the tool's X axis, in the
  // laser plane; the tool point is 15 mm from the seam line.
  const auto la15 = config::laser_look_ahead_mm(cell, 15);
  ASSERT_TRUE(la15.has_value());
  const Transform q = scan_pose(cell, r, Vec3(400, 0, 200), 15);
  EXPECT_LT((q * Vec3(*la15, 0, 15) - Vec3(400, 0, 200)).norm(), 1e-9);
  const LaserPlane lp = plane_in_base(cell.calibration.laser_plane, cell.calibration.tool_T_camera);
  EXPECT_NEAR(lp.normal.dot(Vec3(*la15, 0, 15)) + lp.d_mm, 0, 1e-9);
}

TEST(JobSim, ThreeFilletWeldsFromAnInexactLocalisation) {
  const config::CellConfig cell = test::sim_cell();
  // Three fillet welds of a panel, in three directions; the localisation is off by a few mm
  // and about a degree (the figures of MULTI §4.3 are 10-25 mm for its RGB-D ICP; ours is
  // better, see docs/localisation.md).
  std::vector<SimJobWeld> job = {
      planned("stiffener 1", fillet({Vec3(400, -60, 200), Vec3(400, 60, 200)}), Vec3(0, -6, 0.5), 1.0),
      planned("stiffener 2", fillet({Vec3(460, 80, 200), Vec3(560, 80, 200)}), Vec3(4, 1.5, -0.5), -3.0),
      planned("stiffener 3", fillet({Vec3(560, -40, 200), Vec3(470, -90, 200)}), Vec3(-3, 3, 0), 0.5),
  };
  SimJobOptions opt;
  opt.imaging.pixel_noise = 2;
  opt.closed_loop_search = false;  // step and shoot (TheSearchInClosedLoopFindsTheStarts: the default)
  opt.transit.plane_point_mm = Vec3(0, 0, 200);  // the plate's top
  SimJobReport rep;
  std::string err;
  ASSERT_TRUE(run_job_sim(cell, job, opt, rep, err)) << err;
  ASSERT_EQ(rep.welds.size(), 3u);
  for (std::size_t i = 0; i < rep.welds.size(); ++i) {
    const SimWeldReport& w = rep.welds[i];
    std::printf("[ job ] %s: search %s in %d frames, planned start off by %.2f mm, found start off by %.2f mm; "
                "%s, tracking error mean %.3f max %.3f mm, arc burned %.1f s, arc on at end %d\n",
                w.name.c_str(), to_string(w.search), w.search_frames, w.planned_start_error_mm, w.start_error_mm,
                w.tracking.state.c_str(), w.tracking.tracking_error_mm.mean, w.tracking.tracking_error_mm.max,
                w.tracking.arc_burn_s, w.tracking.arc_on_at_end);
    EXPECT_EQ(w.search, StartSearchStatus::found) << w.name;
    EXPECT_LT(w.start_error_mm, 0.2) << w.name;
    EXPECT_GT(w.planned_start_error_mm, 3.0) << w.name << ": the test's localisation error went missing";
    EXPECT_EQ(w.tracking.state, "FINISHED") << w.name;
    EXPECT_LT(w.tracking.tracking_error_mm.max, 0.5) << w.name;
    EXPECT_GT(w.tracking.arc_burn_s, 5.0) << w.name;
    EXPECT_FALSE(w.tracking.arc_on_at_end) << w.name;
    if (i + 1 < rep.welds.size()) {
      EXPECT_TRUE(w.arc_off_for_transit) << w.name;
      ASSERT_GE(w.transit.size(), 2u);
      for (const Transform& t : w.transit) EXPECT_TRUE(t.matrix().allFinite());
      // Flown by the velocity law: at the next scan pose, crossing at the clearance height
      // above the plate, within the robot's speed limit.
      std::printf("[ job ]   transit: %s in %.1f s, %.0f mm, crossing at least %.1f mm above the plate, max %.1f mm/s, "
                  "%.3f mm off at the end\n",
                  w.flight.reached ? "reached" : "NOT reached", w.flight.time_s, w.flight.path_mm,
                  w.flight.min_clearance_mm, w.flight.max_speed_mm_s, w.flight.final_error_mm);
      EXPECT_TRUE(w.flight.reached) << w.name;
      EXPECT_LT(w.flight.final_error_mm, 0.5) << w.name;
      EXPECT_GT(w.flight.min_clearance_mm, opt.transit.clearance_mm - 1.0) << w.name;
      EXPECT_LE(w.flight.max_speed_mm_s, opt.transit_speed_mm_s * 1.05) << w.name;
      EXPECT_GT(w.flight.path_mm, 60.0) << w.name;  // up 30, across, down 30 at least
    } else {
      EXPECT_TRUE(w.transit.empty());
    }
  }
  EXPECT_TRUE(rep.completed);
}

// MULTI Fig. 9: the torch angles change at x_m, halfway along the weld. The truth evaluator
// follows the same schedule: a pipeline that kept the first angles would be ~3 mm off the
// targets past x_m (10 deg less travel angle at 15 mm pitch, 5 deg of work angle, 2 mm
// less pitch).
TEST(JobSim, ThePostureChangesAtXm) {
  const config::CellConfig cell = test::sim_cell();
  SimJobWeld w = planned("with x_m", fillet({Vec3(400, -60, 200), Vec3(400, 60, 200)}), Vec3(0, -3, 0.3), 0.5);
  w.torch = TorchAngles{10 * kDeg, 0, 15};
  const Vec3 x0 = w.planned_start_mm;
  w.posture_change = SimJobWeld::PostureChange{x0 + 60 * w.scan_direction, TorchAngles{0, -5 * kDeg, 13}};
  SimJobOptions opt;
  SimJobReport rep;
  std::string err;
  ASSERT_TRUE(run_job_sim(cell, {w}, opt, rep, err)) << err;
  ASSERT_EQ(rep.welds.size(), 1u);
  const SimWeldReport& r = rep.welds[0];
  std::printf("[ job ] posture change at %.2f mm: %s, tracking error mean %.3f max %.3f mm, orientation max %.2f deg\n",
              r.posture_change_s_mm, r.tracking.state.c_str(), r.tracking.tracking_error_mm.mean,
              r.tracking.tracking_error_mm.max, r.tracking.orientation_error_deg.max);
  EXPECT_NEAR(r.posture_change_s_mm, 60, 4);  // from the found start, which is ~3 mm off the planned
  EXPECT_EQ(r.tracking.state, "FINISHED");
  for (const auto& f : r.tracking.fault_records) ADD_FAILURE() << "fault " << f.type << " at " << f.detected_s;
  EXPECT_LT(r.tracking.tracking_error_mm.max, 0.5);
  EXPECT_LT(r.tracking.orientation_error_deg.max, 3.0);
  EXPECT_TRUE(rep.completed);
}

// The search as the daemon would run it: the robot moving along Gamma at 3 mm/s, frames at
// the camera's rate placed with the measured pose at their time.
TEST(JobSim, TheSearchInClosedLoopFindsTheStarts) {
  const config::CellConfig cell = test::sim_cell();
  std::vector<SimJobWeld> job = {
      planned("ahead", fillet({Vec3(400, -60, 200), Vec3(400, 60, 200)}), Vec3(0, -6, 0.5), 1.0),
      planned("behind", fillet({Vec3(460, 80, 200), Vec3(560, 80, 200)}), Vec3(4, 1.5, -0.5), -3.0),
  };
  SimJobOptions opt;  // closed_loop_search by default
  opt.imaging.pixel_noise = 2;
  SimJobReport rep;
  std::string err;
  ASSERT_TRUE(run_job_sim(cell, job, opt, rep, err)) << err;
  ASSERT_EQ(rep.welds.size(), 2u);
  for (const SimWeldReport& w : rep.welds) {
    std::printf("[ job ] closed loop %s: search %s in %d frames, planned %.2f mm off, found %.3f mm off; %s\n",
                w.name.c_str(), to_string(w.search), w.search_frames, w.planned_start_error_mm, w.start_error_mm,
                w.tracking.state.c_str());
    EXPECT_EQ(w.search, StartSearchStatus::found) << w.name;
    EXPECT_LT(w.start_error_mm, 0.2) << w.name;
    EXPECT_EQ(w.tracking.state, "FINISHED") << w.name;
  }
  EXPECT_TRUE(rep.completed);
}

TEST(JobSim, AStartTooFarOffIsNotFoundAndTheJobStops) {
  const config::CellConfig cell = test::sim_cell();
  std::vector<SimJobWeld> job = {
      planned("far", fillet({Vec3(400, -60, 200), Vec3(400, 60, 200)}), Vec3(0, -70, 0), 0),
      planned("never", fillet({Vec3(460, 80, 200), Vec3(560, 80, 200)}), Vec3::Zero(), 0),
  };
  for (const bool closed_loop : {true, false}) {
    SimJobOptions opt;
    opt.search.max_travel_mm = 20;
    opt.closed_loop_search = closed_loop;
    SimJobReport rep;
    std::string err;
    ASSERT_TRUE(run_job_sim(cell, job, opt, rep, err)) << err;
    ASSERT_EQ(rep.welds.size(), 1u);
    EXPECT_EQ(rep.welds[0].search, StartSearchStatus::not_found) << closed_loop;
    EXPECT_FALSE(rep.welds[0].tracked);
    EXPECT_FALSE(rep.completed);
  }
}

TEST(JobSim, ATransitIsFlownWithinTheLimitsAndBounded) {
  const config::CellConfig cell = test::sim_cell();
  const Mat3 down = rotation_from_rpy(std::numbers::pi, 0, 0);
  const Transform from = make_transform(down, Vec3(400, 0, 215));
  const Transform to = make_transform(down * rot_z(std::numbers::pi / 2), Vec3(500, 150, 215));
  SimJobOptions opt;
  opt.transit.plane_point_mm = Vec3(0, 0, 200);
  const std::vector<Transform> wps = transit_waypoints(from, to, opt.transit);
  const TransitFlight f = fly_transit(cell, from, wps, opt);
  EXPECT_TRUE(f.reached);
  EXPECT_LT(f.final_error_mm, 0.5);
  EXPECT_LT(f.final_error_deg, 0.5);
  EXPECT_GT(f.min_clearance_mm, opt.transit.clearance_mm - 1.0);  // crossed at 50 above the plate
  EXPECT_LE(f.max_speed_mm_s, opt.transit_speed_mm_s * 1.05);
  // Nothing to fly: there already.
  EXPECT_TRUE(fly_transit(cell, from, {}, opt).reached);
}

TEST(JobSim, BadJobsAreRefusedWithAReason) {
  const config::CellConfig cell = test::sim_cell();
  SimJobReport rep;
  std::string err;
  EXPECT_FALSE(run_job_sim(cell, {}, SimJobOptions{}, rep, err));
  EXPECT_NE(err.find("no welds"), std::string::npos) << err;
  auto w = planned("w", fillet({Vec3(400, -60, 200), Vec3(400, 60, 200)}), Vec3::Zero(), 0);
  w.scan_direction = Vec3::Zero();
  EXPECT_FALSE(run_job_sim(cell, {w}, SimJobOptions{}, rep, err));
  EXPECT_NE(err.find("w: the scan direction"), std::string::npos) << err;
  w = planned("w", fillet({Vec3(400, -60, 200), Vec3(400, 60, 200)}), Vec3::Zero(), 0);
  w.truth.seam_points_mm = {Vec3(400, -60, 200), Vec3(400, -60, 200)};  // no seam to build
  EXPECT_FALSE(run_job_sim(cell, {w}, SimJobOptions{}, rep, err));
  EXPECT_EQ(err.rfind("w: ", 0), 0u) << err;
}
