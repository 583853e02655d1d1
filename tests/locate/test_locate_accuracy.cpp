// Localisation on synthetic RGB-D clouds of the stiffened panel (clutter: a floor, boxes,
// flying pixels; depth noise): the pose over random placements, assembly variations, a poor
// match refused, welds moved to the base frame. The figures are printed (docs/localisation.md).
#include "seamtrack/locate/locate.hpp"
#include "seamtrack/locate/synth.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <numbers>
#include <random>
#include <cstdlib>
#include <string>

namespace {

using namespace seamtrack;
using namespace seamtrack::locate;

constexpr double kDeg = std::numbers::pi / 180.0;
/// Random placements of the accuracy test (each one localisation, ~10 s in Release).
constexpr int kPlacements = 20;
const Vec3 kPanelCentre(300, 200, 5);

const Panel& panel() {
  static const Panel p = stiffened_panel();
  return p;
}

const Localiser& localiser() {
  static const Localiser l = [] {
    auto c = Localiser::create(panel().parts, "plate", job::LocateParams{});
    if (!c.localiser) {
      ADD_FAILURE() << c.error;
      std::abort();
    }
    return std::move(*c.localiser);
  }();
  return l;
}

/// Random yaw over the full circle, translations of hundreds of mm, a few degrees of tilt; the
/// camera 1.0–1.2 m from the panel, 20–35° off the vertical, from any side (the defaults of
/// PlacementRange).
Placement random_placement(std::mt19937_64& rng) { return locate::random_placement(rng, kPanelCentre); }

/// SEAMTRACK_LOCATE_ONLY=3,13 runs only those placements / trials (the random draws of the
/// others are still made, so each one is the same scene as in the full run).
bool selected(int i) {
  const char* only = std::getenv("SEAMTRACK_LOCATE_ONLY");
  if (!only || !*only) return true;
  for (const char* c = only; *c;) {
    char* end = nullptr;
    const long v = std::strtol(c, &end, 10);
    if (end == c) {
      ++c;
      continue;
    }
    if (v == i) return true;
    c = end;
  }
  return false;
}

struct Errors {
  double centre_mm, angle_deg, weld_max_mm;
};

Errors errors(const Transform& est, const Transform& truth) {
  Errors e{};
  e.centre_mm = (est * kPanelCentre - truth * kPanelCentre).norm();
  e.angle_deg = rotation_angle_between(est.linear(), truth.linear()) / kDeg;
  for (const job::Weld& w : panel().welds)
    e.weld_max_mm = std::max({e.weld_max_mm, (est * w.start_mm - truth * w.start_mm).norm(),
                              (est * w.end_mm - truth * w.end_mm).norm()});
  return e;
}

// The figure: all 20 placements found (none refused) within 0.5 mm / 0.2°. Measured
// (docs/localisation.md): worst centre 0.15 mm, 0.03°, weld points 0.30 mm; ~10 s per
// localisation in Release with OMP_NUM_THREADS=1 (3.4 min for the test; more on a loaded
// machine). The per-placement figures are printed.
TEST(LocateAccuracy, RandomPlacementsWithClutterAndNoise) {
  std::mt19937_64 rng(2026);
  double worst_c = 0, worst_a = 0, worst_w = 0, total_s = 0, worst_s = 0;
  for (int i = 0; i < kPlacements; ++i) {
    const Placement pl = random_placement(rng);
    if (!selected(i)) continue;
    ScanSpec s;
    s.base_T_cad = pl.base_T_cad;
    s.base_T_camera = pl.base_T_camera;
    s.seed = 100 + static_cast<std::uint64_t>(i);
    const Cloud cloud = synthetic_scan(panel().parts, s);
    const Result r = localiser().locate(cloud, pl.base_T_camera);
    const Errors e = errors(r.base_T_cad, pl.base_T_cad);
    const Vec3 dc = pl.base_T_cad.inverse() * (r.base_T_cad * kPanelCentre) - kPanelCentre;
    double worst_part = 1;
    for (const PartResult& pr : r.parts) worst_part = std::min(worst_part, pr.fitness);
    std::printf("placement %2d: %s fitness %.3f (worst part %.3f) rmse %.3f mm (global %.3f), centre %.3f mm "
                "(CAD frame [%.3f %.3f %.3f]), %.4f deg, welds max %.3f mm, %zu -> %zu points, %.2f s\n",
                i, to_string(r.status), r.fitness, worst_part, r.rmse_mm, r.global_fitness, e.centre_mm, dc.x(),
                dc.y(), dc.z(), e.angle_deg, e.weld_max_mm, r.filter.input, r.filter.after_outliers, r.seconds);
    EXPECT_TRUE(r.ok()) << "placement " << i << ": " << r.reason;
    EXPECT_LT(e.centre_mm, 0.5) << "placement " << i;
    EXPECT_LT(e.angle_deg, 0.2) << "placement " << i;
    worst_c = std::max(worst_c, e.centre_mm);
    worst_a = std::max(worst_a, e.angle_deg);
    worst_w = std::max(worst_w, e.weld_max_mm);
    worst_s = std::max(worst_s, r.seconds);
    total_s += r.seconds;
  }
  std::printf("%d placements: worst centre %.3f mm, worst angle %.4f deg, worst weld point %.3f mm; "
              "%.2f s per localisation (mean), %.2f s worst\n",
              kPlacements, worst_c, worst_a, worst_w, total_s / kPlacements, worst_s);
}

// The figure: every stiffener's shift within 0.3 mm of the truth. Measured
// (docs/localisation.md): worst 0.13 mm over the three trials, the plate within 0.04 mm
// (before the plate's silhouette edges were fitted from the rays: 0.53 mm, the plate 0.52 mm
// off along its long side). ~30 s in Release.
TEST(LocateAccuracy, AssemblyVariations) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> off(-8, 8), yaw(-1 * kDeg, 1 * kDeg);
  double worst = 0;
  for (int trial = 0; trial < 3; ++trial) {
    const Placement pl = random_placement(rng);
    ScanSpec s;
    s.base_T_cad = pl.base_T_cad;
    s.base_T_camera = pl.base_T_camera;
    s.seed = 500 + static_cast<std::uint64_t>(trial);
    std::map<std::string, Vec3> shift;
    for (const PartModel& p : panel().parts) {
      if (p.name == "plate") continue;
      // In-plane offsets up to ±8 mm (a tack-welded stiffener slides on the plate), the
      // extremes included once per trial.
      Vec3 d(off(rng), off(rng), 0);
      if (p.name == "stiffener_1") d = Vec3(trial % 2 ? 8 : -8, trial % 2 ? -8 : 8, 0);
      s.variations[p.name] = make_transform(Mat3::Identity(), d);
      shift[p.name] = d;
    }
    if (!selected(trial)) continue;
    const Cloud cloud = synthetic_scan(panel().parts, s);
    if (std::getenv("SEAMTRACK_LOCATE_DEBUG")) {
      const Vec3 tc = pl.base_T_cad * kPanelCentre;
      std::fprintf(stderr, "true centre %.3f %.3f %.3f\n", tc.x(), tc.y(), tc.z());
    }
    const Result r = localiser().locate(cloud, pl.base_T_camera);
    EXPECT_TRUE(r.ok()) << r.reason;
    const Errors e = errors(r.base_T_cad, pl.base_T_cad);
    const Vec3 dc = pl.base_T_cad.inverse() * (r.base_T_cad * kPanelCentre) - kPanelCentre;
    std::printf("trial %d: %s fitness %.3f, workpiece centre %.3f mm (CAD frame [%.3f %.3f %.3f]), %.4f deg, %.2f s\n",
                trial, to_string(r.status), r.fitness, e.centre_mm, dc.x(), dc.y(), dc.z(), e.angle_deg, r.seconds);
    EXPECT_LT(e.centre_mm, 0.5);
    for (const auto& [name, d] : shift) {
      const PartResult* pr = r.part(name);
      ASSERT_NE(pr, nullptr);
      const Vec3 est = pr->centroid_shift_mm;
      const double err = (est - d).norm();
      // The true part pose vs the estimated one, at the part's weld points.
      double weld_err = 0;
      const Transform truth = pl.base_T_cad * s.variations[name];
      for (const job::Weld& w : panel().welds)
        if (w.part == name)
          weld_err = std::max({weld_err, (pr->base_T_part * w.start_mm - truth * w.start_mm).norm(),
                               (pr->base_T_part * w.end_mm - truth * w.end_mm).norm()});
      std::printf("  %s: true [%.2f %.2f %.2f] found [%.2f %.2f %.2f] mm, error %.3f mm, welds %.3f mm, "
                  "fitness %.3f, %zu points\n",
                  name.c_str(), d.x(), d.y(), d.z(), est.x(), est.y(), est.z(), err, weld_err, pr->fitness,
                  pr->measured_points);
      EXPECT_LT(err, 0.3) << name;
      EXPECT_LT(weld_err, 0.5) << name;
      worst = std::max(worst, err);
    }
  }
  std::printf("assembly variations up to ±8 mm: worst error %.3f mm\n", worst);
}

TEST(LocateRefusal, ADifferentObjectIsRefused) {
  // A cloud of something else (a single 500 x 300 x 120 mm crate on the floor): refused with
  // a reason, not a pose.
  std::mt19937_64 rng(3);
  const Placement pl = random_placement(rng);
  ScanSpec s;
  s.base_T_cad = pl.base_T_cad;
  s.base_T_camera = pl.base_T_camera;
  s.boxes = 0;
  const std::vector<PartModel> crate{{"crate", box_mesh({0, 0, 0}, {500, 300, 120})}};
  const Result r = localiser().locate(synthetic_scan(crate, s), pl.base_T_camera);
  std::printf("crate: %s fitness %.3f rmse %.3f mm: %s\n", to_string(r.status), r.fitness, r.rmse_mm, r.reason.c_str());
  EXPECT_EQ(r.status, Status::poor_match);
  EXPECT_NE(r.reason.find("poor match"), std::string::npos);
}

TEST(LocateRefusal, NoPointsWithinZd) {
  Cloud far;
  for (int i = 0; i < 1000; ++i) far.emplace_back(i, 0, 9000);
  const Result r = localiser().locate(far, Transform::Identity());
  EXPECT_EQ(r.status, Status::no_points);
  EXPECT_NE(r.reason.find("max_depth_mm"), std::string::npos);
}

}  // namespace
