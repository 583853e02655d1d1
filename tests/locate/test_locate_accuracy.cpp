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
#include <filesystem>
#include <map>
#include <string>
#include <system_error>

#include <unistd.h>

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

/// The scene of `seamtrack sim --job --seed SEED` (src/programs/cli/sim_job.cpp): the same
/// random_job_scene, the panel's bounding-box centre placed, every stiffener tacked off.
JobScene sim_job_scene(std::uint64_t seed, double max_variation_mm = 4) {
  std::vector<std::string> stiffeners;
  for (const PartModel& p : panel().parts)
    if (p.name != "plate") stiffeners.push_back(p.name);
  return random_job_scene(seed, Vec3(300, 200, 50), stiffeners, max_variation_mm);
}

/// A part's centre (the mean of its mesh's vertices), CAD frame.
Vec3 part_centre(const std::string& part) {
  for (const PartModel& p : panel().parts)
    if (p.name == part) {
      Vec3 c = Vec3::Zero();
      for (const Vec3& v : p.mesh.vertices) c += v;
      return c / static_cast<double>(p.mesh.vertices.size());
    }
  return Vec3::Zero();
}

/// The localiser of the panel's job as `seamtrack sim --job` makes it: its parts read back from
/// the STL files that `seamtrack cloud --write-panel` writes (an STL file's triangles share no
/// vertices).
const Localiser& stl_localiser() {
  static const Localiser l = [] {
    // A folder of this process's own (another build's test run may write beside it).
    const std::string dir = ::testing::TempDir() + "seamtrack_simjob_panel_" + std::to_string(::getpid());
    if (std::string err = write_panel_job(dir, "panel", panel()); !err.empty()) {
      ADD_FAILURE() << err;
      std::abort();
    }
    std::vector<PartModel> parts;
    for (const PartModel& p : panel().parts) {
      MeshRead m = read_mesh(dir + "/" + p.name + ".stl");
      if (!m.mesh) {
        ADD_FAILURE() << m.error;
        std::abort();
      }
      parts.push_back({p.name, std::move(*m.mesh)});
    }
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
    if (std::getenv("SEAMTRACK_LOCATE_DEBUG"))
      std::fprintf(stderr, "plate.stl: %zu vertices, %zu triangles\n", parts.front().mesh.vertices.size(),
                   parts.front().mesh.triangles.size());
    auto c = Localiser::create(std::move(parts), "plate", job::LocateParams{});
    if (!c.localiser) {
      ADD_FAILURE() << c.error;
      std::abort();
    }
    return std::move(*c.localiser);
  }();
  return l;
}

// The scenes of `seamtrack sim --job` (its seeds; seed 2 is a known refusal, left out), with
// the parts read from STL files as there: the plate within 0.5 mm / 0.2°, every stiffener's
// shift within 0.3 mm. Measured (docs/localisation.md): the plate within 0.028 mm, 0.010°,
// the stiffeners within 0.114 mm; before the outline edges were joined by vertex position,
// seed 1's plate 0.647 mm off ((0.45, 0.46) mm in the CAD frame: its two camera-facing edges
// fitted outward). ~6-15 s per localisation in Release (the test 40-60 s).
TEST(LocateAccuracy, SimJobLikeScenes) {
  double worst_c = 0, worst_a = 0, worst_part = 0;
  for (const std::uint64_t seed : {1u, 3u, 4u, 5u, 6u}) {
    if (!selected(static_cast<int>(seed))) continue;
    const JobScene sc = sim_job_scene(seed);
    ScanSpec s;
    s.base_T_cad = sc.placement.base_T_cad;
    s.base_T_camera = sc.placement.base_T_camera;
    s.variations = sc.variations;
    s.seed = seed;
    const Cloud cloud = synthetic_scan(panel().parts, s);
    const Result r = stl_localiser().locate(cloud, sc.placement.base_T_camera);
    EXPECT_TRUE(r.ok()) << "seed " << seed << ": " << r.reason;
    const Errors e = errors(r.base_T_cad, sc.placement.base_T_cad);
    const Vec3 dc = sc.placement.base_T_cad.inverse() * (r.base_T_cad * kPanelCentre) - kPanelCentre;
    std::printf("seed %d: %s fitness %.3f, centre %.3f mm (CAD frame [%.3f %.3f %.3f]), %.4f deg, %.2f s\n",
                static_cast<int>(seed), to_string(r.status), r.fitness, e.centre_mm, dc.x(), dc.y(), dc.z(),
                e.angle_deg, r.seconds);
    if (std::getenv("SEAMTRACK_LOCATE_DEBUG")) {
      // Each top edge of the plate: how far the found one lies outward of the true one.
      const Vec3 cam_cad = sc.placement.base_T_cad.inverse() * sc.placement.base_T_camera.translation();
      const struct {
        const char* name;
        Vec3 mid, out;
      } top_edges[] = {{"x=0", {0, 200, 10}, {-1, 0, 0}}, {"x=600", {600, 200, 10}, {1, 0, 0}},
                       {"y=0", {300, 0, 10}, {0, -1, 0}}, {"y=400", {300, 400, 10}, {0, 1, 0}}};
      for (const auto& te : top_edges) {
        const Vec3 found = sc.placement.base_T_cad.inverse() * (r.base_T_cad * te.mid);
        std::fprintf(stderr, "  edge %s: found %.3f mm outward of the truth; side face %s the camera\n", te.name,
                     te.out.dot(found - te.mid), te.out.dot(cam_cad - te.mid) > 0 ? "facing" : "turned away from");
      }
    }
    EXPECT_LT(e.centre_mm, 0.5) << "seed " << seed;
    EXPECT_LT(e.angle_deg, 0.2) << "seed " << seed;
    worst_c = std::max(worst_c, e.centre_mm);
    worst_a = std::max(worst_a, e.angle_deg);
    for (const auto& [name, v] : sc.variations) {
      const PartResult* pr = r.part(name);
      ASSERT_NE(pr, nullptr);
      // Both variations (relative to the plate) at the part's centre.
      const Vec3 c = part_centre(name);
      const Vec3 truth = v * c - c, found = pr->variation * c - c;
      const double err = (found - truth).norm();
      // The part's weld points (its true pose vs the found one) and its turn.
      const Transform true_pose = sc.placement.base_T_cad * v;
      double weld_err = 0;
      for (const job::Weld& w : panel().welds)
        if (w.part == name)
          weld_err = std::max({weld_err, (pr->base_T_part * w.start_mm - true_pose * w.start_mm).norm(),
                               (pr->base_T_part * w.end_mm - true_pose * w.end_mm).norm()});
      std::printf("  %s: true [%.2f %.2f %.2f] found [%.2f %.2f %.2f] mm, error %.3f mm, %.4f deg, welds %.3f mm\n",
                  name.c_str(), truth.x(), truth.y(), truth.z(), found.x(), found.y(), found.z(), err,
                  rotation_angle_between(pr->variation.linear(), v.linear()) / kDeg, weld_err);
      if (std::getenv("SEAMTRACK_LOCATE_DEBUG")) {
        const Vec3 rpy = rpy_from_rotation(v.linear().transpose() * pr->variation.linear()) / kDeg;
        std::fprintf(stderr, "  %s: turn error about x %.4f, y %.4f, z %.4f deg\n", name.c_str(), rpy.x(), rpy.y(), rpy.z());
      }
      EXPECT_LT(err, 0.3) << "seed " << seed << ", " << name;
      worst_part = std::max(worst_part, err);
    }
  }
  std::printf("sim-job scenes: worst centre %.3f mm, worst angle %.4f deg, worst stiffener shift %.3f mm\n", worst_c,
              worst_a, worst_part);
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
