// A multi-weld job in the simulated cell (issue 9): for each weld the start is searched from
// where the localisation put it, tracked with the arc on to the end, and the arc is off for
// the transit to the next weld.
#include "seamtrack/runtime/job_sim.hpp"
#include "seamtrack/sim/workpiece.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <numbers>

using namespace seamtrack;
using namespace seamtrack::runtime;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

sim::WorkpieceSpec fillet(std::vector<Vec3> pts) {
  sim::WorkpieceSpec w;
  w.joint = config::JointType::fillet;
  w.groove_angle_rad = 90 * kDeg;
  w.seam_points_mm = std::move(pts);
  return w;
}

/// The weld as the controller plans it: the true start displaced by `err` (the localisation's
/// error), the true start posture turned by `turn_deg` about the base Z, Gamma along its X.
SimJobWeld planned(const std::string& name, const sim::WorkpieceSpec& truth, const Vec3& err, double turn_deg) {
  sim::JointSpec j;
  j.type = truth.joint;
  j.groove_angle_rad = truth.groove_angle_rad;
  const sim::Workpiece wp(sim::SeamCurve(truth.seam_points_mm), j, truth.up);
  const Transform start = wp.tool_pose_on_seam(0);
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
  const auto la = laser_look_ahead_mm(cell);
  ASSERT_TRUE(la.has_value());
  EXPECT_NEAR(*la, 50, 1.0);  // config/sim-cell.yaml: the laser line 50 mm ahead
  const Mat3 r = rotation_from_rpy(std::numbers::pi, 0, 0.3);
  const Transform p = scan_pose(cell, r, Vec3(400, 0, 200));
  EXPECT_LT((p * Vec3(*la, 0, 0) - Vec3(400, 0, 200)).norm(), 1e-9);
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
    } else {
      EXPECT_TRUE(w.transit.empty());
    }
  }
  EXPECT_TRUE(rep.completed);
}

TEST(JobSim, AStartTooFarOffIsNotFoundAndTheJobStops) {
  const config::CellConfig cell = test::sim_cell();
  std::vector<SimJobWeld> job = {
      planned("far", fillet({Vec3(400, -60, 200), Vec3(400, 60, 200)}), Vec3(0, -70, 0), 0),
      planned("never", fillet({Vec3(460, 80, 200), Vec3(560, 80, 200)}), Vec3::Zero(), 0),
  };
  SimJobOptions opt;
  opt.search.max_travel_mm = 20;
  SimJobReport rep;
  std::string err;
  ASSERT_TRUE(run_job_sim(cell, job, opt, rep, err)) << err;
  ASSERT_EQ(rep.welds.size(), 1u);
  EXPECT_EQ(rep.welds[0].search, StartSearchStatus::not_found);
  EXPECT_FALSE(rep.welds[0].tracked);
  EXPECT_FALSE(rep.completed);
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
