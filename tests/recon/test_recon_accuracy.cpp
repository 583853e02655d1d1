// Issue 10's done-when figures: on simulated scans of a spatial lap joint and a spatial V-groove
// with pixel noise, the seam model within 0.2 mm RMS of the truth and the start/end points
// within 0.4 mm (RECON: within 0.4 mm). Prints the measured figures.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/recon/recon.hpp"
#include "seamtrack/recon/scan_sim.hpp"
#include "seamtrack/sim/scenario.hpp"

#include <gtest/gtest.h>

#include <cstdio>

namespace seamtrack::recon {
namespace {

struct Case {
  const char* scenario;
  double noise_px;
  std::uint64_t seed;
};

struct CaseRun {
  SeamModel model;
  Accuracy acc;
  ScanSimResult sim;
};

CaseRun run_case(const Case& c, CurveKind kind = CurveKind::smoothing_spline, ScanSimParams sp = {}) {
  CaseRun r;
  const std::string src = SEAMTRACK_SOURCE_DIR;
  const config::LoadResult cell = config::load_cell_config(src + "/config/sim-cell.yaml");
  EXPECT_TRUE(cell.ok());
  const sim::ScenarioLoad sc = sim::load_scenario(src + "/config/scenarios/" + c.scenario);
  EXPECT_TRUE(sc.ok());
  if (!cell.ok() || !sc.ok()) return r;
  auto wp = workpiece_from_spec(sc.scenario->workpiece);
  EXPECT_TRUE(wp.ok()) << wp.error;
  if (!wp.ok()) return r;
  sp.noise_px = c.noise_px;
  sp.seed = c.seed;
  r.sim = simulate_scan(*wp.workpiece, cell.config->calibration.sensor_model(), sp);
  EXPECT_TRUE(r.sim.ok()) << r.sim.error;
  const Cloud cloud = base_cloud(r.sim.scan, cell.config->calibration.tool_T_camera);
  ReconParams prm;
  prm.joint = r.sim.scan.joint->type;
  prm.thickness_mm = r.sim.scan.joint->thickness_mm;
  prm.groove_angle_rad = r.sim.scan.joint->groove_angle_rad;
  prm.up = r.sim.scan.up;
  prm.curve.kind = kind;
  std::string err;
  EXPECT_TRUE(reconstruct(cloud, prm, r.model, err)) << err;
  r.acc = evaluate(r.model, r.sim.truth);
  std::printf("[ recon ] %s noise %.2f px seed %llu %s: %zu profiles, %zu edge points (%d outliers); seam rms %.3f max %.3f mm; "
              "start %.3f end %.3f mm",
              c.scenario, c.noise_px, static_cast<unsigned long long>(c.seed), to_string(kind), r.sim.scan.profile_count(),
              r.model.edges.size(), r.model.edge_outliers, r.acc.seam_mm.rms, r.acc.seam_mm.max, r.acc.start_mm,
              r.acc.end_mm);
  if (r.acc.top_start_mm) {
    std::printf("; top edge rms %.3f, start %.3f end %.3f mm", r.acc.edge_a_mm.rms, *r.acc.top_start_mm, *r.acc.top_end_mm);
  }
  std::printf("; gap error mean %.3f max %.3f mm; fit deviation mean %.3f mm, curvature max %.4f 1/mm\n",
              r.acc.gap_error_mm.mean, r.acc.gap_error_mm.max, r.model.summary.deviation_mm.mean,
              r.model.summary.curvature.max);
  return r;
}

void expect_done_when(const CaseRun& r) {
  EXPECT_LE(r.acc.seam_mm.rms, 0.2);
  EXPECT_LE(r.acc.start_mm, 0.4);
  EXPECT_LE(r.acc.end_mm, 0.4);
  // The model spans the whole seam.
  const double truth_len = [&] {
    double l = 0;
    for (std::size_t i = 1; i < r.sim.truth.seam.size(); ++i) l += (r.sim.truth.seam[i] - r.sim.truth.seam[i - 1]).norm();
    return l;
  }();
  EXPECT_NEAR(r.model.length_mm, truth_len, 0.8);
}

TEST(ReconAccuracy, SpatialLapWithPixelNoise) {
  const CaseRun r = run_case({"lap-spatial-curve.yaml", 0.3, 1});
  expect_done_when(r);
  ASSERT_TRUE(r.acc.top_start_mm && r.acc.top_end_mm);
  EXPECT_LE(*r.acc.top_start_mm, 0.4);
  EXPECT_LE(*r.acc.top_end_mm, 0.4);
  EXPECT_LE(r.acc.edge_a_mm.rms, 0.2);
  // The gap along the seam (0.4 +/- 0.2 mm in the simulation).
  EXPECT_LE(r.acc.gap_error_mm.mean, 0.1);
  EXPECT_LE(r.acc.gap_error_mm.max, 0.3);
}

TEST(ReconAccuracy, SpatialVGrooveWithPixelNoise) {
  const CaseRun r = run_case({"v-groove-spatial.yaml", 0.3, 1});
  expect_done_when(r);
  // The root gap (1 mm) estimated from the groove's top width.
  EXPECT_LE(r.acc.gap_error_mm.mean, 0.2);
}

TEST(ReconAccuracy, HeavierNoiseAndOtherSeeds) {
  for (const Case& c : {Case{"lap-spatial-curve.yaml", 0.5, 7}, Case{"v-groove-spatial.yaml", 0.5, 7}}) {
    SCOPED_TRACE(c.scenario);
    expect_done_when(run_case(c));
  }
}

TEST(ReconAccuracy, WithRobotPoseErrors) {
  // The recorded segment-end poses off by 0.05 mm and 0.02 deg per axis (a good robot's
  // repeatability): the figures are then bounded by the poses, not by the image.
  ScanSimParams sp;
  sp.pose_noise_mm = 0.05;
  sp.pose_noise_deg = 0.02;
  for (const char* s : {"lap-spatial-curve.yaml", "v-groove-spatial.yaml"}) {
    SCOPED_TRACE(s);
    expect_done_when(run_case({s, 0.3, 11}, CurveKind::smoothing_spline, sp));
  }
}

TEST(ReconAccuracy, BSplineModel) {
  for (const char* s : {"lap-spatial-curve.yaml", "v-groove-spatial.yaml"}) {
    SCOPED_TRACE(s);
    const CaseRun r = run_case({s, 0.3, 3}, CurveKind::bspline);
    expect_done_when(r);
    // RECON Fig. 8-9: the B-spline follows the data more closely, the smoothing spline bends less.
    ASSERT_EQ(r.model.compared.size(), 2u);
    const CurveSummary& ss = r.model.compared[0];
    const CurveSummary& bs = r.model.compared[1];
    EXPECT_EQ(ss.kind, CurveKind::smoothing_spline);
    EXPECT_LT(bs.deviation_mm.mean, ss.deviation_mm.mean);
    EXPECT_GT(bs.curvature_variation, ss.curvature_variation);
  }
}

TEST(ReconAccuracy, AScanThatStopsOnTheWorkpieceHasNoEndPoints) {
  const std::string src = SEAMTRACK_SOURCE_DIR;
  const config::LoadResult cell = config::load_cell_config(src + "/config/sim-cell.yaml");
  const sim::ScenarioLoad sc = sim::load_scenario(src + "/config/scenarios/v-groove-spatial.yaml");
  ASSERT_TRUE(cell.ok() && sc.ok());
  auto wp = workpiece_from_spec(sc.scenario->workpiece);
  ASSERT_TRUE(wp.ok());
  ScanSimParams inside;
  inside.overrun_mm = 0;
  ScanSimResult r = simulate_scan(*wp.workpiece, cell.config->calibration.sensor_model(), inside);
  ASSERT_TRUE(r.ok());
  // Drop the first 20 profiles: the scan now starts on the plates.
  r.scan.segments[0].profiles.erase(r.scan.segments[0].profiles.begin(), r.scan.segments[0].profiles.begin() + 20);
  const Cloud cloud = base_cloud(r.scan, cell.config->calibration.tool_T_camera);
  ReconParams prm;
  prm.joint = config::JointType::v_groove;
  prm.thickness_mm = 10;
  SeamModel m;
  std::string err;
  EXPECT_FALSE(reconstruct(cloud, prm, m, err));
  EXPECT_NE(err.find("start"), std::string::npos) << err;
}

TEST(ReconAccuracy, WrongJointTypeFailsClearly) {
  const std::string src = SEAMTRACK_SOURCE_DIR;
  const config::LoadResult cell = config::load_cell_config(src + "/config/sim-cell.yaml");
  const sim::ScenarioLoad sc = sim::load_scenario(src + "/config/scenarios/v-groove-spatial.yaml");
  ASSERT_TRUE(cell.ok() && sc.ok());
  sim::WorkpieceSpec flat = sc.scenario->workpiece;
  flat.joint = config::JointType::butt;  // no gap: a flat plate
  flat.root_gap_mm = 0;
  auto wp = workpiece_from_spec(flat);
  ASSERT_TRUE(wp.ok()) << wp.error;
  ScanSimParams sp;
  const ScanSimResult r = simulate_scan(*wp.workpiece, cell.config->calibration.sensor_model(), sp);
  EXPECT_FALSE(r.ok());
  // A flat plate read as a lap joint: no seam.
  sim::WorkpieceSpec lap = sc.scenario->workpiece;
  lap.joint = config::JointType::lap;
  lap.thickness_mm = 3;
  auto wl = workpiece_from_spec(lap);
  ASSERT_TRUE(wl.ok());
  ScanSimResult rl = simulate_scan(*wl.workpiece, cell.config->calibration.sensor_model(), sp);
  ASSERT_TRUE(rl.ok());
  for (Segment& s : rl.scan.segments) {
    for (Profile& p : s.profiles) {
      for (ProfilePoint& q : p.points) q.p.z() = 150 + 0.01 * q.column;  // flatten in the camera frame
    }
  }
  const Cloud cloud = base_cloud(rl.scan, cell.config->calibration.tool_T_camera);
  ReconParams prm;
  prm.joint = config::JointType::lap;
  SeamModel m;
  std::string err;
  EXPECT_FALSE(reconstruct(cloud, prm, m, err));
  EXPECT_FALSE(err.empty());
}

}  // namespace
}  // namespace seamtrack::recon
