// Motion onto and between the welds of a job (MULTI §3.2.3-3.2.4): docking-independent start
// posture (eq. 22-24), approach point (eq. 25), posture change at x_m, transit waypoints,
// and the start-point search by the stripe segment's length (Fig. 11).
#include "seamtrack/core/job_motion.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

namespace seamtrack {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Transform random_pose(std::mt19937& rng, double span_mm) {
  std::uniform_real_distribution<double> pos(-span_mm, span_mm);
  std::uniform_real_distribution<double> ang(-std::numbers::pi, std::numbers::pi);
  return make_transform(rotation_from_rpy(ang(rng) * 0.2, ang(rng) * 0.2, ang(rng)), Vec3(pos(rng), pos(rng), pos(rng) * 0.1));
}

TEST(TrajDocking, TheTaughtAttitudeToTheWorkpieceHoldsForEveryDeployment) {
  std::mt19937 rng(22);
  // Taught once: workpiece at B_T_M0, tool at a posture that puts the stripe mid-image.
  const Transform base_T_m0 = random_pose(rng, 800);
  const Mat3 base_R_t0 = rotation_from_rpy(std::numbers::pi, 0.2, 0.7);
  const Mat3 m_R_t = tool_attitude_in_workpiece(base_R_t0, base_T_m0.linear());
  for (int i = 0; i < 20; ++i) {
    const Transform base_T_mi = random_pose(rng, 800);  // the robot put down somewhere else
    const Mat3 base_R_ti = tool_attitude_in_base(m_R_t, base_T_mi.linear());
    // Relative to the workpiece the tool looks the same way as when it was taught.
    const Mat3 rel_taught = base_T_m0.linear().transpose() * base_R_t0;
    const Mat3 rel_now = base_T_mi.linear().transpose() * base_R_ti;
    EXPECT_LT(rotation_angle_between(rel_taught, rel_now), 1e-12) << "deployment " << i;
    EXPECT_LT((base_R_ti.transpose() * base_R_ti - Mat3::Identity()).norm(), 1e-12);
  }
}

TEST(TrajDocking, WorkpieceInBaseFromTheCameraRegistrationAndHandEye) {
  std::mt19937 rng(23);
  const Transform base_T_m = random_pose(rng, 600);
  const Transform base_T_t = random_pose(rng, 600);
  const Transform t_T_c = make_transform(rotation_from_rpy(0.05, -0.1, 1.5), Vec3(40, -12, 95));
  // What the registration sees: the workpiece in the camera.
  const Transform c_T_m = (base_T_t * t_T_c).inverse() * base_T_m;
  const Transform got = workpiece_in_base(base_T_t, t_T_c, c_T_m);
  EXPECT_LT((got.translation() - base_T_m.translation()).norm(), 1e-9);
  EXPECT_LT(rotation_angle_between(got.linear(), base_T_m.linear()), 1e-12);
  // eq. 22: M_R_B = M_R_C * t_R_C^T * B_R_t^T, i.e. the inverse rotation of the above.
  const Mat3 m_R_b = c_T_m.linear().transpose() * t_T_c.linear().transpose() * base_T_t.linear().transpose();
  EXPECT_LT(rotation_angle_between(m_R_b, got.linear().transpose()), 1e-12);
}

TEST(TrajApproach, TheApproachPointIsOnTheSphereBehindTheTorch) {
  const Mat3 r = rotation_from_rpy(std::numbers::pi, 0.3, -0.4);  // torch pointing mostly down
  const Vec3 x0(500, 120, 35);
  const Vec3 xm0 = approach_point(x0, r, 30);
  EXPECT_NEAR((xm0 - x0).norm(), 30, 1e-12);
  // x0 lies straight ahead along the torch axis +Z_t (into the material).
  EXPECT_NEAR((x0 - xm0).normalized().dot(r.col(2)), 1.0, 1e-12);
  EXPECT_GT(xm0.z(), x0.z());  // above the part: the torch points down
}

TEST(TrajPostureChange, AnglesSwitchSmoothlyAroundTheChangePoint) {
  const TorchAngles a{10 * kDeg, 0, 12};
  const TorchAngles b{-5 * kDeg, 30 * kDeg, 15};
  // Outside the blend: exactly one set or the other.
  EXPECT_DOUBLE_EQ(torch_angles_at(a, b, 0, 100, 20).work_rad, 0);
  EXPECT_DOUBLE_EQ(torch_angles_at(a, b, 90, 100, 20).travel_rad, a.travel_rad);
  EXPECT_DOUBLE_EQ(torch_angles_at(a, b, 110, 100, 20).work_rad, b.work_rad);
  EXPECT_DOUBLE_EQ(torch_angles_at(a, b, 500, 100, 20).pitch_mm, b.pitch_mm);
  // Half way at the change point, monotone and without jumps through the blend.
  EXPECT_NEAR(torch_angles_at(a, b, 100, 100, 20).work_rad, 15 * kDeg, 1e-12);
  double prev = torch_angles_at(a, b, 89, 100, 20).work_rad;
  for (double s = 89; s <= 111; s += 0.25) {
    const double w = torch_angles_at(a, b, s, 100, 20).work_rad;
    EXPECT_GE(w, prev - 1e-15);
    EXPECT_LT(w - prev, 0.6 * kDeg) << "a jump at s = " << s;  // 30 deg over 20 mm, smooth
    prev = w;
  }
  // No blend: a step at the change point.
  EXPECT_DOUBLE_EQ(torch_angles_at(a, b, 99.99, 100, 0).work_rad, 0);
  EXPECT_DOUBLE_EQ(torch_angles_at(a, b, 100, 100, 0).work_rad, b.work_rad);
}

/// The path built from a straight fillet-like seam along +X measured from x = from to x = to
/// mm, one point per mm.
std::vector<PathPoint> straight_path(const PathBuilderConfig& cfg, int from, int to) {
  PathBuilder b(cfg);
  std::vector<PathPoint> out;
  for (int i = from; i <= to; ++i) {
    SeamPoint sp;
    sp.t_s = i * 0.1;
    sp.p_mm = Vec3(i * 1.0, 0, 0);
    sp.side_l = Vec3(0, 1, 1);
    sp.side_r = Vec3(0, -1, 1);
    b.push(sp);
    for (PathPoint pp; b.pop(pp);) out.push_back(pp);
  }
  b.flush();
  for (PathPoint pp; b.pop(pp);) out.push_back(pp);
  return out;
}

TEST(TrajPostureChange, ThePathBuilderChangesTheTorchAnglesAtXm) {
  // A straight fillet-like seam along +X, the torch changing from a 10 deg push to a 20 deg
  // drag with a 30 deg work angle at 60 mm of path.
  PathBuilderConfig cfg;
  cfg.torch = TorchAngles{10 * kDeg, 0, 12};
  cfg.torch_after = TorchAngles{-20 * kDeg, 30 * kDeg, 12};
  cfg.change_at_mm = 60;
  cfg.change_blend_mm = 10;
  const std::vector<PathPoint> out = straight_path(cfg, 0, 150);
  ASSERT_GT(out.size(), 100u);
  for (const PathPoint& pp : out) {
    const double s = pp.s_mm;
    const Transform expect = pp.path * tracking_offset(torch_angles_at(cfg.torch, cfg.torch_after, s, 60, 10));
    EXPECT_LT((pp.target.translation() - expect.translation()).norm(), 1e-9) << "s = " << s;
    // The torch axis against the path's: the travel angle before, the other set after.
    const double tilt = std::acos(std::clamp(pp.target.linear().col(2).dot(pp.path.linear().col(2)), -1.0, 1.0));
    if (s < 54) {
      EXPECT_NEAR(tilt, 10 * kDeg, 1e-6) << "s = " << s;
    }
    if (s > 66) {
      EXPECT_GT(tilt, 30 * kDeg) << "s = " << s;
    }
  }
  cfg.change_blend_mm = -1;
  EXPECT_THROW(PathBuilder{cfg}, std::invalid_argument);
}

// At a point: the seam measured from x = 7 on (the first path point is not at the weld's
// start), x_m at x = 60: the change happens at x = 60, i.e. 53 mm of path, not 60.
TEST(TrajPostureChange, AtAPointWhereverThePathBegan) {
  PathBuilderConfig cfg;
  cfg.torch = TorchAngles{10 * kDeg, 0, 12};
  cfg.torch_after = TorchAngles{-20 * kDeg, 30 * kDeg, 12};
  cfg.change_point_mm = Vec3(60, 0, 0);
  cfg.change_blend_mm = 10;
  const std::vector<PathPoint> out = straight_path(cfg, 7, 150);
  ASSERT_GT(out.size(), 100u);
  const double s0 = out.front().path.translation().x();  // where the path began
  for (const PathPoint& pp : out) {
    const double x = pp.path.translation().x();
    const Transform expect =
        pp.path * tracking_offset(torch_angles_at(cfg.torch, cfg.torch_after, pp.s_mm, 60 - s0, 10));
    EXPECT_LT((pp.target.translation() - expect.translation()).norm(), 1e-6) << "x = " << x;
  }
  cfg.change_point_mm = Vec3(std::nan(""), 0, 0);
  EXPECT_THROW(PathBuilder{cfg}, std::invalid_argument);
}

TEST(TrajTransit, LiftCrossAtClearanceAndComeDownToTheApproachPoint) {
  const Mat3 down = rotation_from_rpy(std::numbers::pi, 0, 0);  // Z_t = -Z of the base
  const Mat3 down_turned = down * rot_z(std::numbers::pi / 2);
  const Transform end1 = make_transform(down, Vec3(400, 0, 10));
  const Transform start2 = make_transform(down_turned, Vec3(100, 300, 10));
  const TransitConfig cfg{30, 80};
  const auto w = transit_waypoints(end1, start2, cfg);
  ASSERT_EQ(w.size(), 4u);
  EXPECT_LT((w[0].translation() - Vec3(400, 0, 40)).norm(), 1e-9);   // lifted 30 along -Z_t
  EXPECT_LT(rotation_angle_between(w[0].linear(), down), 1e-12);      // still the weld's posture
  EXPECT_LT((w[1].translation() - Vec3(400, 0, 80)).norm(), 1e-9);   // up to the clearance
  EXPECT_LT((w[2].translation() - Vec3(100, 300, 80)).norm(), 1e-9); // across at the clearance
  EXPECT_LT((w[3].translation() - approach_point(start2.translation(), down_turned, 30)).norm(), 1e-9);
  for (std::size_t i = 1; i < w.size(); ++i) EXPECT_LT(rotation_angle_between(w[i].linear(), down_turned), 1e-12);
  for (const auto& p : w) EXPECT_GE(p.translation().z(), 40 - 1e-9);

  // Already above the clearance: no detour.
  const auto high = transit_waypoints(end1, start2, TransitConfig{30, 0});
  EXPECT_EQ(high.size(), 2u);
  EXPECT_THROW(transit_waypoints(end1, start2, TransitConfig{0, 80}), std::invalid_argument);
  Transform bad = end1;
  bad.translation().x() = std::nan("");
  EXPECT_THROW(transit_waypoints(bad, start2, cfg), std::invalid_argument);
  TransitConfig no_up = cfg;
  no_up.up = Vec3::Zero();
  EXPECT_THROW(transit_waypoints(end1, start2, no_up), std::invalid_argument);
}

// A workpiece whose top is not the base's XY plane (tilted 30 deg about X, 200 mm up): the
// clearance is measured along its up, not along the base's Z.
TEST(TrajTransit, ClearanceAlongATiltedWorkpiecesUp) {
  const Mat3 tilt = rot_x(std::numbers::pi / 6);
  TransitConfig cfg{30, 80};
  cfg.up = tilt * Vec3::UnitZ();
  cfg.plane_point_mm = Vec3(0, 0, 200);
  const Mat3 down = tilt * rotation_from_rpy(std::numbers::pi, 0, 0);  // torch square to the top
  const Transform end1 = make_transform(down, cfg.plane_point_mm + tilt * Vec3(400, 0, 10));
  const Transform start2 = make_transform(down, cfg.plane_point_mm + tilt * Vec3(100, 300, 10));
  const auto w = transit_waypoints(end1, start2, cfg);
  ASSERT_EQ(w.size(), 4u);
  EXPECT_NEAR(transit_height_mm(w[0].translation(), cfg), 40, 1e-9);  // lifted along -Z_t = up
  EXPECT_NEAR(transit_height_mm(w[1].translation(), cfg), 80, 1e-9);
  EXPECT_NEAR(transit_height_mm(w[2].translation(), cfg), 80, 1e-9);
  // Raised straight up the workpiece's normal: the in-plane position is kept.
  EXPECT_LT((w[1].translation() - (cfg.plane_point_mm + tilt * Vec3(400, 0, 80))).norm(), 1e-9);
  EXPECT_LT((w[2].translation() - (cfg.plane_point_mm + tilt * Vec3(100, 300, 80))).norm(), 1e-9);
  // In base Z the crossing is not level (it would be with the old base-Z clearance).
  EXPECT_GT(std::abs(w[1].translation().z() - w[2].translation().z()), 100);
}

// The watched stripe segment as the torch scans along Gamma: long before the weld's start
// at s_true, short from there on (Fig. 11 (c)), with measurement noise.
double segment_length(double s, double s_true, double noise, std::mt19937& rng) {
  std::normal_distribution<double> n(0, noise);
  const double len = s < s_true ? 6.5 + 0.3 * (s_true - s) : 2.0;
  return len + (noise > 0 ? n(rng) : 0.0);
}

struct ScanResult {
  StartSearchStatus status;
  double start_s;
  int samples;
};

ScanResult scan(double s_true, double s_begin, double step_mm, double noise, const StartSearchConfig& cfg,
                int seed = 1, double invalid_from = 1e9) {
  std::mt19937 rng(static_cast<unsigned>(seed));
  StartPointSearch search(cfg);
  double s = s_begin;
  int n = 0;
  while (n < 10000) {
    const bool valid = s < invalid_from;
    const auto st = search.update(s, valid, valid ? segment_length(s, s_true, noise, rng) : 0.0);
    ++n;
    if (search.direction() == 0) return {st, search.start_s_mm(), n};
    s += step_mm * search.direction();
  }
  return {search.status(), search.start_s_mm(), n};
}

TEST(TrajStartSearch, FindsTheStartAheadAndBehindTheApproachPoint) {
  const StartSearchConfig cfg{5, StartLength::shorter, 40, 2, 10};
  // The localisation put the approach point 12 mm before the start: scan forward.
  auto r = scan(12, 0, 0.5, 0.0, cfg);
  ASSERT_EQ(r.status, StartSearchStatus::found);
  EXPECT_NEAR(r.start_s, 12, 0.5);
  // ... or 7 mm past it: the segment is short at once, scan backward.
  r = scan(-7, 0, 0.5, 0.0, cfg);
  ASSERT_EQ(r.status, StartSearchStatus::found);
  EXPECT_NEAR(r.start_s, -7, 0.5);
}

TEST(TrajStartSearch, UnderNoiseTheStartIsFoundWithinTwoSteps) {
  const StartSearchConfig cfg{5, StartLength::shorter, 40, 3, 10};
  double worst = 0;
  for (int seed = 1; seed <= 50; ++seed) {
    std::uniform_real_distribution<double> u(-15, 15);
    std::mt19937 rng(static_cast<unsigned>(seed) * 7u);
    const double s_true = u(rng);
    const auto r = scan(s_true, 0, 0.4, 0.8, cfg, seed);
    ASSERT_EQ(r.status, StartSearchStatus::found) << "seed " << seed;
    worst = std::max(worst, std::abs(r.start_s - s_true));
  }
  std::printf("[ start search ] 50 scans, step 0.4 mm, noise 0.8 mm: worst start error %.2f mm\n", worst);
  EXPECT_LT(worst, 0.8);
}

TEST(TrajStartSearch, ASingleShortReadingIsNotTheStart) {
  // A spatter blob cuts the segment short for one frame, 8 mm before the real start.
  auto run = [](int confirm) {
    StartPointSearch search(StartSearchConfig{5, StartLength::shorter, 40, confirm, 10});
    for (double s = 0; s < 30 && search.direction() != 0; s += 0.5) {
      const double len = s == 4.0 ? 1.0 : (s < 12 ? 9.0 : 2.0);
      search.update(s, true, len);
    }
    return search;
  };
  const auto confirmed = run(2);
  ASSERT_EQ(confirmed.status(), StartSearchStatus::found);
  EXPECT_NEAR(confirmed.start_s_mm(), 11.75, 0.3);
  const auto trusting = run(1);  // without confirmation the glitch would be taken
  ASSERT_EQ(trusting.status(), StartSearchStatus::found);
  EXPECT_LT(trusting.start_s_mm(), 4.5);
}

TEST(TrajStartSearch, GivesUpWithoutACrossingOrWithoutAStripe) {
  const StartSearchConfig cfg{5, StartLength::shorter, 20, 2, 5};
  // The start is 60 mm away: 20 mm forward, then 20 mm on the other side, then not found.
  const auto r = scan(60, 0, 1.0, 0.0, cfg);
  EXPECT_EQ(r.status, StartSearchStatus::not_found);
  EXPECT_LE(r.samples, 90);
  // The stripe is lost 3 mm into the scan.
  const auto lost = scan(12, 0, 0.5, 0.0, cfg, 1, 3.0);
  EXPECT_EQ(lost.status, StartSearchStatus::no_stripe);
  StartPointSearch s(cfg);
  EXPECT_EQ(s.update(std::nan(""), true, 10), StartSearchStatus::no_stripe);
  EXPECT_EQ(s.direction(), 0);
  s.reset();
  EXPECT_EQ(s.update(0, true, 10), StartSearchStatus::forward);
}

TEST(TrajStartSearch, AStripeThatAppearsAtTheStart) {
  // Both plates begin at the start: no stripe (length 0) before it, the full stripe after.
  StartSearchConfig cfg{200, StartLength::longer, 40, 2, 10};
  StartPointSearch search(cfg);
  double s = -10;
  while (search.direction() != 0 && s < 50) {
    search.update(s, true, s < 6.3 ? 0.0 : 740.0);
    s += 0.5 * search.direction();
  }
  ASSERT_EQ(search.status(), StartSearchStatus::found);
  EXPECT_GT(search.start_s_mm(), 6.0);
  EXPECT_LT(search.start_s_mm(), 6.5);
  // Started on the plates: back until the stripe is gone.
  StartPointSearch back(cfg);
  s = 20;
  while (back.direction() != 0 && s > -50) {
    back.update(s, true, s < 6.3 ? 0.0 : 740.0);
    s += 0.5 * back.direction();
  }
  ASSERT_EQ(back.status(), StartSearchStatus::found);
  EXPECT_NEAR(back.start_s_mm(), 6.3, 0.5);
}

TEST(TrajStartSearch, RejectsABadConfiguration) {
  EXPECT_THROW(StartPointSearch(StartSearchConfig{0, StartLength::shorter, 40, 2, 10}), std::invalid_argument);
  EXPECT_THROW(StartPointSearch(StartSearchConfig{5, StartLength::shorter, -1, 2, 10}), std::invalid_argument);
  EXPECT_THROW(StartPointSearch(StartSearchConfig{5, StartLength::shorter, 40, 0, 10}), std::invalid_argument);
  EXPECT_THROW(StartPointSearch(StartSearchConfig{5, StartLength::shorter, 40, 2, 0}), std::invalid_argument);
}

}  // namespace
}  // namespace seamtrack
