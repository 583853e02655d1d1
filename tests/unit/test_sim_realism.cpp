// The simulator's stripes against the real sensor's (issue 20): the statistics of
// tests/support/stripe_stats.hpp measured on the 13 real images in
// ../shared/data/real-stripes/ and on frames the simulated cell renders through
// config/sim-cell.yaml's camera. With imaging.realism: real_sensor every statistic must fall
// inside the range of the real images; with the old defaults the speckle or the profile must
// not (so the new options are what makes the difference). docs/simulator.md, "What real
// stripes look like", has the table these tests print.
#include "seamtrack/extract/extractor.hpp"
#include "seamtrack/runtime/extraction.hpp"
#include "seamtrack/sim/scenario.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "stripe_stats.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <vector>

using namespace seamtrack;
using seamtrack::test::StripeStats;

namespace {

namespace fs = std::filesystem;

fs::path real_dir() { return fs::path(test::real_stripes_dir()); }

bool on_ci() { return test::on_ci(); }

/// The real images' statistics, by file name (empty when the folder is missing).
const std::map<std::string, StripeStats>& real_stats() {
  static const std::map<std::string, StripeStats> stats = [] {
    std::map<std::string, StripeStats> out;
    std::error_code ec;
    if (!fs::is_directory(real_dir(), ec)) return out;
    for (const auto& e : fs::directory_iterator(real_dir(), ec)) {
      if (e.path().extension() != ".png") continue;
      const cv::Mat m = cv::imread(e.path().string(), cv::IMREAD_GRAYSCALE);
      if (m.empty()) continue;
      const test::Gray8View g{m.data, m.cols, m.rows, static_cast<int>(m.step)};
      out[e.path().filename().string()] = test::measure_stripe(g);
    }
    return out;
  }();
  return stats;
}

// Without the real images there is nothing to compare with: a failure on CI, a loud skip
// elsewhere.
#define REQUIRE_REAL_IMAGES()                                                                         \
  do {                                                                                                \
    if (real_stats().size() < 13) {                                                                   \
      const std::string msg = "*** the real stripe images are missing: " + real_dir().string() +     \
                              " (need 13 PNGs, found " + std::to_string(real_stats().size()) +        \
                              "); the renderer's realism is NOT checked ***";                         \
      if (on_ci()) FAIL() << msg;                                                                     \
      std::fprintf(stderr, "\n%s\n\n", msg.c_str());                                                  \
      GTEST_SKIP() << msg;                                                                            \
    }                                                                                                 \
  } while (0)

/// One statistic: its name, how it is read, and whether it is measured at all in a frame.
struct Stat {
  const char* name;
  std::function<double(const StripeStats&)> get;
};

// Their order in stats_checked().
enum StatIndex : std::size_t {
  kFwhm, kSpread, kShape, kAsymmetry, kSpeckle, kSpeckle9, kSatShare, kSatRun, kBackground, kBackgroundNoise,
  kGhostShare, kGhostRelative, kGhostDistance, kStatCount
};

const std::vector<Stat>& stats_checked() {
  static const std::vector<Stat> s = {
      {"fwhm_median_px", [](const StripeStats& x) { return x.fwhm_median_px; }},
      {"fwhm_spread", [](const StripeStats& x) { return x.fwhm_spread; }},
      {"shape_ratio_80_20", [](const StripeStats& x) { return x.shape_ratio; }},
      {"asymmetry_20", [](const StripeStats& x) { return x.asymmetry; }},
      {"speckle_contrast", [](const StripeStats& x) { return x.speckle_contrast; }},
      {"speckle_contrast_9col", [](const StripeStats& x) { return x.speckle_contrast_smooth; }},
      {"saturated_share", [](const StripeStats& x) { return x.saturated_share; }},
      {"saturated_run_median_px", [](const StripeStats& x) { return x.saturated_run_median_px; }},
      {"background_level", [](const StripeStats& x) { return x.background_level; }},
      {"background_noise", [](const StripeStats& x) { return x.background_noise; }},
      {"ghost_share", [](const StripeStats& x) { return x.ghost_share; }},
      // Over the images that have a second line only (NaN otherwise: not counted).
      {"ghost_relative",
       [](const StripeStats& x) { return x.ghost_share >= 0.05 ? x.ghost_relative : std::nan(""); }},
      {"ghost_distance_px",
       [](const StripeStats& x) { return x.ghost_share >= 0.05 ? x.ghost_distance_px : std::nan(""); }},
  };
  EXPECT_EQ(s.size(), kStatCount);
  return s;
}

struct Range {
  double lo = std::numeric_limits<double>::infinity(), hi = -std::numeric_limits<double>::infinity();
  bool contains(double v) const { return std::isfinite(v) && v >= lo && v <= hi; }
};

/// Per statistic: the range over the real images (NaNs, i.e. not measurable in an image, left out).
std::vector<Range> real_ranges() {
  std::vector<Range> r(stats_checked().size());
  for (const auto& [name, st] : real_stats()) {
    for (std::size_t i = 0; i < r.size(); ++i) {
      const double v = stats_checked()[i].get(st);
      if (!std::isfinite(v)) continue;
      r[i].lo = std::min(r[i].lo, v);
      r[i].hi = std::max(r[i].hi, v);
    }
  }
  return r;
}

sim::Scenario scenario(config::JointType joint, const sim::ImagingSpec& imaging, std::uint64_t seed) {
  sim::Scenario s;
  s.seed = seed;
  s.workpiece.joint = joint;
  s.workpiece.groove_angle_rad = joint == config::JointType::fillet ? M_PI / 2 : M_PI / 3;
  s.workpiece.root_gap_mm = joint == config::JointType::butt ? 1.0 : (joint == config::JointType::v_groove ? 0.5 : 0);
  s.workpiece.thickness_mm = joint == config::JointType::lap ? 3 : (joint == config::JointType::fillet ? 0 : 5);
  s.workpiece.plate_width_mm = 75;  // the stripe across most of the image, as in the real ones
  s.workpiece.seam_points_mm = {Vec3(400, -130, 200), Vec3(400, 150, 200)};
  s.imaging = imaging;
  return s;
}

/// Frames of every joint through the reference cell's camera, the torch near the seam; per
/// frame its statistics.
std::vector<StripeStats> rendered(const sim::ImagingSpec& imaging) {
  std::vector<StripeStats> out;
  const config::CellConfig cfg = test::sim_cell();
  for (const config::JointType joint : {config::JointType::v_groove, config::JointType::fillet,
                                        config::JointType::lap, config::JointType::butt}) {
    hal::ManualClock clock(0);
    std::string err;
    auto cell = sim::SimCell::create(cfg, scenario(joint, imaging, 5), clock, err);
    EXPECT_TRUE(cell) << err;
    if (!cell) continue;
    hal::Image8 img(cfg.camera.width_px, cfg.camera.height_px);
    for (std::uint64_t k = 0; k < 3; ++k) {
      const double s = 60 + 50.0 * static_cast<double>(k);
      Transform pose = cell->tool_pose_on_seam(s);
      const Mat3 r = pose.linear();
      pose.translation() += (1.5 * static_cast<double>(k) - 1.5) * r.col(1) - 1.0 * static_cast<double>(k) * r.col(2);
      sim::FrameTruth t;
      cell->render_at(pose, k, s + 50, img, t);
      out.push_back(test::measure_stripe(test::Gray8View{img.data(), img.width, img.height, img.stride}));
    }
  }
  return out;
}

/// The median over frames of one statistic (frames where it is not measurable left out; NaN if all).
double median_over(const std::vector<StripeStats>& frames, const Stat& s) {
  std::vector<double> v;
  for (const auto& f : frames) {
    const double x = s.get(f);
    if (std::isfinite(x)) v.push_back(x);
  }
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

sim::ImagingSpec real_sensor() { return sim::imaging_preset(sim::ImagingPreset::real_sensor); }

void print_row(const char* name, const StripeStats& s) {
  std::printf("| %-22s | %5.2f | %4.2f | %4.2f | %5.2f | %5.3f | %5.3f | %4.2f | %5.0f | %5.0f | %4.1f | %4.2f | %4.2f | %4.2f | %4.0f |\n",
              name, s.fwhm_median_px, s.fwhm_spread, s.shape_ratio, s.asymmetry, s.speckle_contrast, s.speckle_contrast_smooth,
              s.saturated_share, s.saturated_run_median_px, s.saturated_run_max_px, s.background_level,
              s.background_noise, s.ghost_share, s.ghost_relative, s.ghost_distance_px);
}

}  // namespace

// The table of docs/simulator.md (printed; checks only that the images are there and measurable).
TEST(SimRealism, TheRealImagesAreMeasurable) {
  REQUIRE_REAL_IMAGES();
  std::printf("| image | FWHM px | spread | w80/w20 | asym | speckle | speckle 9col | sat share | sat run med | sat run max | bg | bg noise | ghost share | ghost rel | ghost dist px |\n");
  for (const auto& [name, st] : real_stats()) {
    print_row(name.c_str(), st);
    EXPECT_GE(st.columns, 900) << name << ": the stripe is not found in most columns";
    EXPECT_GE(st.width_columns, 200) << name;
  }
  for (const auto& [label, spec] : std::vector<std::pair<const char*, sim::ImagingSpec>>{
           {"rendered, old defaults", sim::ImagingSpec{}}, {"rendered, real_sensor", real_sensor()}}) {
    const auto frames = rendered(spec);
    StripeStats med;
    med.fwhm_median_px = median_over(frames, stats_checked()[kFwhm]);
    med.fwhm_spread = median_over(frames, stats_checked()[kSpread]);
    med.shape_ratio = median_over(frames, stats_checked()[kShape]);
    med.asymmetry = median_over(frames, stats_checked()[kAsymmetry]);
    med.speckle_contrast = median_over(frames, stats_checked()[kSpeckle]);
    med.speckle_contrast_smooth = median_over(frames, stats_checked()[kSpeckle9]);
    med.saturated_share = median_over(frames, stats_checked()[kSatShare]);
    med.saturated_run_median_px = median_over(frames, stats_checked()[kSatRun]);
    med.saturated_run_max_px = median_over(frames, {"", [](const StripeStats& x) { return x.saturated_run_max_px; }});
    med.background_level = median_over(frames, stats_checked()[kBackground]);
    med.background_noise = median_over(frames, stats_checked()[kBackgroundNoise]);
    med.ghost_share = median_over(frames, stats_checked()[kGhostShare]);
    med.ghost_relative = median_over(frames, stats_checked()[kGhostRelative]);
    med.ghost_distance_px = median_over(frames, stats_checked()[kGhostDistance]);
    print_row(label, med);
  }
  // The ranges, the real images' quartiles, and where the preset's median lies.
  const auto ranges = real_ranges();
  const auto preset = rendered(real_sensor());
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    std::vector<double> v;
    for (const auto& [name, st] : real_stats())
      if (std::isfinite(stats_checked()[i].get(st))) v.push_back(stats_checked()[i].get(st));
    const double q1 = test::stripe_stats_detail::quantile(v, 0.25), q3 = test::stripe_stats_detail::quantile(v, 0.75);
    const double m = median_over(preset, stats_checked()[i]);
    std::printf("  real range %-24s %8.3f .. %8.3f, quartiles %8.3f .. %8.3f; real_sensor %8.3f%s\n",
                stats_checked()[i].name, ranges[i].lo, ranges[i].hi, q1, q3, m,
                m >= q1 && m <= q3 ? "" : "  (outside the quartiles)");
  }
}

TEST(SimRealism, RealSensorPresetStripesHaveTheRealImagesStatistics) {
  REQUIRE_REAL_IMAGES();
  const auto ranges = real_ranges();
  const auto frames = rendered(real_sensor());
  ASSERT_EQ(frames.size(), 12u);
  for (const auto& f : frames) EXPECT_GE(f.columns, 600) << "the stripe is not found in most columns";
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    const Stat& s = stats_checked()[i];
    const double m = median_over(frames, s);
    EXPECT_TRUE(ranges[i].contains(m)) << s.name << ": rendered (median of " << frames.size() << " frames) " << m
                                       << ", real images " << ranges[i].lo << " .. " << ranges[i].hi;
  }
}

TEST(SimRealism, OldDefaultStripesMissTheRealSpeckleOrProfile) {
  REQUIRE_REAL_IMAGES();
  const auto ranges = real_ranges();
  const auto frames = rendered(sim::ImagingSpec{});
  ASSERT_EQ(frames.size(), 12u);
  const double speckle = median_over(frames, stats_checked()[kSpeckle]);
  const double speckle9 = median_over(frames, stats_checked()[kSpeckle9]);
  const double shape = median_over(frames, stats_checked()[kShape]);
  const double width = median_over(frames, stats_checked()[kFwhm]);
  std::printf("old defaults: speckle %.3f (real %.3f .. %.3f), 9-col %.3f, shape %.3f (real %.3f .. %.3f), FWHM %.2f\n",
              speckle, ranges[kSpeckle].lo, ranges[kSpeckle].hi, speckle9, shape, ranges[kShape].lo, ranges[kShape].hi, width);
  std::string outside;
  for (std::size_t i = 0; i < ranges.size(); ++i)
    if (!ranges[i].contains(median_over(frames, stats_checked()[i])))
      outside += std::string(" ") + stats_checked()[i].name;
  std::printf("old defaults: outside the real range (or not measurable):%s\n", outside.c_str());
  // The old stripe is clipped at 255 in nearly every column (peak 320 with 10 % speckle), so
  // no window of its line shows speckle at all: "not measurable" is outside the range.
  EXPECT_TRUE(!ranges[kSpeckle].contains(speckle) || !ranges[kSpeckle9].contains(speckle9) || !ranges[kShape].contains(shape))
      << "the old defaults' stripes already look real: the speckle and profile statistics do not tell them apart";
  // And it differs in more than that: narrower, evenly wide, on a gray background. (Its
  // symmetric profile is inside the real range only because one image, test100, measures
  // slightly negative.)
  EXPECT_FALSE(ranges[kFwhm].contains(width));
  EXPECT_FALSE(ranges[kSpread].contains(median_over(frames, stats_checked()[kSpread])));
  EXPECT_FALSE(ranges[kBackground].contains(median_over(frames, stats_checked()[kBackground])));
}

TEST(SimRealism, TheScenarioFileUsesThePreset) {
  const auto r = sim::load_scenario(std::string(SEAMTRACK_SOURCE_DIR) + "/config/scenarios/real-sensor-look.yaml");
  std::vector<std::string> errs;
  for (const auto& e : r.errors) errs.push_back(e.to_string());
  ASSERT_TRUE(r.ok()) << test::joined(errs);
  const sim::ImagingSpec& im = r.scenario->imaging;
  const sim::ImagingSpec p = real_sensor();
  EXPECT_EQ(im.realism, sim::ImagingPreset::real_sensor);
  EXPECT_DOUBLE_EQ(im.speckle_contrast, p.speckle_contrast);
  EXPECT_DOUBLE_EQ(im.speckle_grain, p.speckle_grain);
  EXPECT_DOUBLE_EQ(im.stripe_width_px, p.stripe_width_px);
  EXPECT_DOUBLE_EQ(im.ghost_line, p.ghost_line);
}

// ---------------------------------------------------------------------------------------
// The new options one by one, on clean frames (no noise, no speckle, unsaturated), so each
// statistic shows its own effect.

namespace {

sim::ImagingSpec clean() {
  sim::ImagingSpec im;
  im.speckle = 0;
  im.pixel_noise = 0;
  im.peak_gray = 200;
  im.background_gray = 6;
  im.stripe_width_px = 10;
  return im;
}

StripeStats one_frame(const sim::ImagingSpec& im, std::uint64_t k = 0) {
  const config::CellConfig cfg = test::sim_cell();
  hal::ManualClock clock(0);
  std::string err;
  auto cell = sim::SimCell::create(cfg, scenario(config::JointType::butt, im, 11), clock, err);
  EXPECT_TRUE(cell) << err;
  if (!cell) return {};
  hal::Image8 img(cfg.camera.width_px, cfg.camera.height_px);
  sim::FrameTruth t;
  cell->render_at(cell->tool_pose_on_seam(80), k, 130, img, t);
  return test::measure_stripe(test::Gray8View{img.data(), img.width, img.height, img.stride});
}

}  // namespace

TEST(SimRealismOptions, FlatTopAndHaloKeepTheWidthAndChangeTheShape) {
  sim::ImagingSpec g = clean(), f = clean(), h = clean();
  f.stripe_profile = sim::StripeProfile::flat_top;
  h.stripe_halo = 0.2;
  const StripeStats sg = one_frame(g), sf = one_frame(f), sh = one_frame(h);
  std::printf("FWHM / w80:w20: gaussian %.2f / %.3f, flat_top %.2f / %.3f, halo 0.2 %.2f / %.3f\n", sg.fwhm_median_px,
              sg.shape_ratio, sf.fwhm_median_px, sf.shape_ratio, sh.fwhm_median_px, sh.shape_ratio);
  for (const StripeStats* s : {&sg, &sf, &sh}) EXPECT_NEAR(s->fwhm_median_px, 10.0, 0.4);
  // Width at 80 % over width at 20 %: Gaussian 0.37, super-Gaussian of order 4 0.61, the
  // halo widens the foot.
  EXPECT_NEAR(sg.shape_ratio, 0.372, 0.03);
  EXPECT_NEAR(sf.shape_ratio, 0.61, 0.04);
  EXPECT_LT(sh.shape_ratio, sg.shape_ratio - 0.05);
  EXPECT_DOUBLE_EQ(sg.saturated_share, 0);
}

TEST(SimRealismOptions, SkewMakesTheLowerFlankLongerAndKeepsTheWidth) {
  sim::ImagingSpec a = clean(), k = clean(), m = clean();
  k.stripe_skew = 0.25;
  m.stripe_skew = -0.25;
  const StripeStats sa = one_frame(a), sk = one_frame(k), sm = one_frame(m);
  std::printf("asymmetry / FWHM: none %.3f / %.2f, skew 0.25 %.3f / %.2f, skew -0.25 %.3f / %.2f\n", sa.asymmetry,
              sa.fwhm_median_px, sk.asymmetry, sk.fwhm_median_px, sm.asymmetry, sm.fwhm_median_px);
  EXPECT_NEAR(sa.asymmetry, 0, 0.02);
  EXPECT_NEAR(sk.asymmetry, 0.25, 0.04);
  EXPECT_NEAR(sm.asymmetry, -0.25, 0.04);
  for (const StripeStats* s : {&sa, &sk, &sm}) EXPECT_NEAR(s->fwhm_median_px, 10.0, 0.4);
}

TEST(SimRealismOptions, SpeckleContrastIsAlongTheStripeAndGrainIsPerPixel) {
  sim::ImagingSpec a = clean(), c = clean(), gr = clean();
  c.speckle_contrast = 0.2;
  c.speckle_length_px = 20;
  gr.speckle_grain = 0.3;
  const StripeStats sa = one_frame(a), sc = one_frame(c), sg = one_frame(gr);
  std::printf("speckle / 9-col: none %.3f / %.3f, contrast 0.2 %.3f / %.3f, grain 0.3 %.3f / %.3f\n", sa.speckle_contrast,
              sa.speckle_contrast_smooth, sc.speckle_contrast, sc.speckle_contrast_smooth, sg.speckle_contrast,
              sg.speckle_contrast_smooth);
  EXPECT_LT(sa.speckle_contrast, 0.01);
  EXPECT_GT(sc.speckle_contrast, 0.08);
  EXPECT_LT(sc.speckle_contrast, 0.25);
  // Correlated over 20 px: smoothing over 9 columns keeps most of it.
  EXPECT_GT(sc.speckle_contrast_smooth, 0.7 * sc.speckle_contrast);
  // Per-pixel grain: the 3-row peak varies, the 9-column smoothed one much less.
  EXPECT_GT(sg.speckle_contrast, 0.08);
  EXPECT_LT(sg.speckle_contrast_smooth, 0.5 * sg.speckle_contrast);
}

TEST(SimRealismOptions, WidthVariationSpreadsTheWidth) {
  sim::ImagingSpec a = clean(), v = clean();
  v.stripe_width_variation = 0.2;
  const StripeStats sa = one_frame(a), sv = one_frame(v);
  std::printf("FWHM median / spread: constant %.2f / %.3f, variation 0.2 %.2f / %.3f\n", sa.fwhm_median_px, sa.fwhm_spread,
              sv.fwhm_median_px, sv.fwhm_spread);
  EXPECT_LT(sa.fwhm_spread, 0.05);
  EXPECT_GT(sv.fwhm_spread, 0.2);
  EXPECT_NEAR(sv.fwhm_median_px, 10.0, 2.0);
}

TEST(SimRealismOptions, GhostLineAtItsOffsetAndBrightness) {
  sim::ImagingSpec a = clean(), gh = clean();
  gh.ghost_line = 0.25;
  gh.ghost_offset_px = -30;
  gh.ghost_width_px = 6;
  const StripeStats sa = one_frame(a), sg = one_frame(gh);
  std::printf("ghost share / relative / distance: off %.2f, on %.2f / %.3f / %.1f px\n", sa.ghost_share, sg.ghost_share,
              sg.ghost_relative, sg.ghost_distance_px);
  EXPECT_LT(sa.ghost_share, 0.02);
  EXPECT_GT(sg.ghost_share, 0.1);  // it covers a part of the stripe (a third or so)
  EXPECT_NEAR(sg.ghost_distance_px, 30, 1.5);
  EXPECT_GT(sg.ghost_relative, 0.1);
  EXPECT_LT(sg.ghost_relative, 0.4);
  // The truth says so, and the frame is repeatable.
  const config::CellConfig cfg = test::sim_cell();
  hal::ManualClock clock(0);
  std::string err;
  auto cell = sim::SimCell::create(cfg, scenario(config::JointType::butt, real_sensor(), 11), clock, err);
  ASSERT_TRUE(cell) << err;
  hal::Image8 i1(cfg.camera.width_px, cfg.camera.height_px), i2(cfg.camera.width_px, cfg.camera.height_px);
  sim::FrameTruth t1, t2;
  cell->render_at(cell->tool_pose_on_seam(80), 4, 130, i1, t1);
  cell->render_at(cell->tool_pose_on_seam(90), 5, 140, i2, t2);
  cell->render_at(cell->tool_pose_on_seam(80), 4, 130, i2, t2);
  EXPECT_TRUE(t1.effects.ghost_line);
  EXPECT_TRUE(t1.effects.speckle);
  EXPECT_EQ(std::memcmp(i1.data(), i2.data(), static_cast<std::size_t>(i1.stride) * static_cast<std::size_t>(i1.height)), 0);
}

// ---------------------------------------------------------------------------------------
// The scenario keys.

namespace {

const std::string kScenario =
    "workpiece:\n"
    "  joint: butt\n"
    "  seam:\n"
    "    points_mm: [[400, -120, 200], [400, 130, 200]]\n"
    "imaging:\n";

std::vector<std::string> errors_of(const std::string& imaging) {
  const sim::ScenarioLoad r = sim::parse_scenario(kScenario + imaging, "s.yaml");
  std::vector<std::string> out;
  for (const auto& e : r.errors) out.push_back(e.to_string());
  return out;
}

sim::ImagingSpec imaging_of(const std::string& imaging) {
  const sim::ScenarioLoad r = sim::parse_scenario(kScenario + imaging, "s.yaml");
  EXPECT_TRUE(r.ok()) << test::joined(errors_of(imaging));
  return r.ok() ? r.scenario->imaging : sim::ImagingSpec{};
}

}  // namespace

TEST(SimRealismScenario, NewKeysAreReadWithTheirDefaultsOff) {
  const sim::ImagingSpec d = imaging_of("  spatter: 0\n");
  EXPECT_EQ(d.realism, sim::ImagingPreset::none);
  EXPECT_EQ(d.stripe_profile, sim::StripeProfile::gaussian);
  EXPECT_DOUBLE_EQ(d.stripe_halo, 0);
  EXPECT_DOUBLE_EQ(d.stripe_width_variation, 0);
  EXPECT_DOUBLE_EQ(d.stripe_skew, 0);
  EXPECT_DOUBLE_EQ(d.speckle_contrast, 0);
  EXPECT_DOUBLE_EQ(d.speckle_length_px, 6);
  EXPECT_DOUBLE_EQ(d.speckle_grain, 0);
  EXPECT_DOUBLE_EQ(d.ghost_line, 0);
  EXPECT_DOUBLE_EQ(d.ghost_offset_px, -17);
  EXPECT_DOUBLE_EQ(d.ghost_width_px, 0);
  EXPECT_DOUBLE_EQ(d.peak_gray, 320);  // the old defaults are untouched
  EXPECT_DOUBLE_EQ(d.speckle, 0.1);
  const sim::ImagingSpec s = imaging_of(
      "  stripe_profile: flat_top\n  stripe_halo: 0.1\n  stripe_width_variation: 0.2\n  stripe_skew: -0.3\n"
      "  speckle_contrast: 0.3\n"
      "  speckle_length_px: 12\n  speckle_grain: 0.4\n  ghost_line: 0.2\n  ghost_offset_px: 25\n  ghost_width_px: 7\n");
  EXPECT_EQ(s.stripe_profile, sim::StripeProfile::flat_top);
  EXPECT_DOUBLE_EQ(s.stripe_halo, 0.1);
  EXPECT_DOUBLE_EQ(s.stripe_width_variation, 0.2);
  EXPECT_DOUBLE_EQ(s.stripe_skew, -0.3);
  EXPECT_DOUBLE_EQ(s.speckle_contrast, 0.3);
  EXPECT_DOUBLE_EQ(s.speckle_length_px, 12);
  EXPECT_DOUBLE_EQ(s.speckle_grain, 0.4);
  EXPECT_DOUBLE_EQ(s.ghost_line, 0.2);
  EXPECT_DOUBLE_EQ(s.ghost_offset_px, 25);
  EXPECT_DOUBLE_EQ(s.ghost_width_px, 7);
  // ... and reach the renderer.
  sim::Scenario sc;
  sc.imaging = s;
  const sim::ImagingParams p = sim::imaging_params(test::sim_cell(), sc);
  EXPECT_EQ(p.stripe_profile, sim::StripeProfile::flat_top);
  EXPECT_DOUBLE_EQ(p.stripe_halo, 0.1);
  EXPECT_DOUBLE_EQ(p.stripe_width_variation, 0.2);
  EXPECT_DOUBLE_EQ(p.stripe_skew, -0.3);
  EXPECT_DOUBLE_EQ(p.speckle_contrast, 0.3);
  EXPECT_DOUBLE_EQ(p.speckle_length_px, 12);
  EXPECT_DOUBLE_EQ(p.speckle_grain, 0.4);
  EXPECT_DOUBLE_EQ(p.ghost_line, 0.2);
  EXPECT_DOUBLE_EQ(p.ghost_offset_px, 25);
  EXPECT_DOUBLE_EQ(p.ghost_width_px, 7);
}

TEST(SimRealismScenario, ThePresetSetsDefaultsAndKeysInTheFileWin) {
  const sim::ImagingSpec p = real_sensor();
  EXPECT_EQ(p.realism, sim::ImagingPreset::real_sensor);
  for (const std::string& text : {std::string("  realism: real_sensor\n  peak_gray: 150\n"),
                                  std::string("  peak_gray: 150\n  realism: real_sensor\n")}) {
    SCOPED_TRACE(text);
    const sim::ImagingSpec s = imaging_of(text);
    EXPECT_EQ(s.realism, sim::ImagingPreset::real_sensor);
    EXPECT_DOUBLE_EQ(s.peak_gray, 150);
    EXPECT_DOUBLE_EQ(s.stripe_width_px, p.stripe_width_px);
    EXPECT_DOUBLE_EQ(s.speckle_grain, p.speckle_grain);
    EXPECT_DOUBLE_EQ(s.speckle, p.speckle);
    EXPECT_EQ(s.stripe_profile, p.stripe_profile);
  }
  const sim::ImagingSpec none = imaging_of("  realism: none\n");
  EXPECT_DOUBLE_EQ(none.peak_gray, 320);
  EXPECT_DOUBLE_EQ(none.speckle_grain, 0);
}

TEST(SimRealismScenario, BadValuesNameTheirKey) {
  auto single = [](const std::string& text, const std::string& expected) {
    const auto errs = errors_of(text);
    ASSERT_EQ(errs.size(), 1u) << test::joined(errs);
    EXPECT_EQ(errs[0], expected);
  };
  single("  stripe_profile: round\n",
         "s.yaml:6: imaging.stripe_profile: unknown stripe profile 'round' (expected one of: gaussian, flat_top)");
  single("  realism: photo\n", "s.yaml:6: imaging.realism: unknown preset 'photo' (expected one of: none, real_sensor)");
  single("  speckle_contrast: 2\n", "s.yaml:6: imaging.speckle_contrast: 2 is out of range (expected 0 … 1)");
  single("  stripe_halo: 0.7\n", "s.yaml:6: imaging.stripe_halo: 0.7 is out of range (expected 0 … 0.5)");
  single("  stripe_skew: -0.6\n", "s.yaml:6: imaging.stripe_skew: -0.6 is out of range (expected -0.5 … 0.5)");
  single("  speckle_length_px: 0\n", "s.yaml:6: imaging.speckle_length_px: 0 is out of range (expected 0.5 … 200)");
  single("  ghost_line: 0.1\n  ghost_offset_px: 1\n",
         "s.yaml:7: imaging.ghost_offset_px: 1 px puts the ghost line on the stripe (expected at least 2 px either way "
         "when ghost_line is on)");
  // The preset's ghost line is on, too.
  single("  realism: real_sensor\n  ghost_offset_px: 0\n",
         "s.yaml:7: imaging.ghost_offset_px: 0 px puts the ghost line on the stripe (expected at least 2 px either way "
         "when ghost_line is on)");
  single("  ghost_width_px: 0.5\n",
         "s.yaml:6: imaging.ghost_width_px: 0.5 is out of range (expected 0 (1.6 × the stripe's) or 1 … 60)");
  single("  ghost_line: lots\n", "s.yaml:6: imaging.ghost_line: expected a number, got 'lots'");
  // Without the ghost line the offset does not matter.
  EXPECT_TRUE(errors_of("  ghost_offset_px: 0\n").empty());
}

// ---------------------------------------------------------------------------------------
// What the real look does to the extractor (docs/simulator.md, "The preset"): printed, not
// checked here: the extractor is changed elsewhere, and the accuracy tests with their bounds
// are test_extract_accuracy.cpp's.

TEST(SimRealismPipeline, ExtractorOnRealLookingFramesIsReported) {
  const config::CellConfig cfg = test::sim_cell();
  for (const auto& [label, spec] : std::vector<std::pair<const char*, sim::ImagingSpec>>{
           {"old defaults", sim::ImagingSpec{}}, {"real_sensor", real_sensor()}}) {
    for (const config::JointType joint : {config::JointType::v_groove, config::JointType::fillet,
                                          config::JointType::lap, config::JointType::butt}) {
      hal::ManualClock clock(0);
      std::string err;
      auto cell = sim::SimCell::create(cfg, scenario(joint, spec, 5), clock, err);
      ASSERT_TRUE(cell) << err;
      hal::Image8 img(cfg.camera.width_px, cfg.camera.height_px);
      extract::Extractor x(runtime::to_extract_joint(joint), img.width, img.height, {}, cfg.calibration.sensor_model());
      int valid = 0, frames = 0;
      double render_s = 0;
      std::vector<double> errors;
      const char* reason = "";
      for (std::uint64_t k = 100; k < 160; ++k) {
        const double s = 20 + 3.0 * static_cast<double>(k - 100);
        sim::FrameTruth t;
        const auto t0 = std::chrono::steady_clock::now();
        cell->render_at(cell->tool_pose_on_seam(s), k, s + 50, img, t);
        render_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (!t.visible) continue;
        ++frames;
        x.reset();  // every frame independent
        const auto& r = x.process(GrayView{img.data(), img.width, img.height, img.stride});
        if (!r.valid) {
          reason = r.reason;
          continue;
        }
        ++valid;
        errors.push_back((r.seam_px - t.seam_px).norm());
      }
      std::sort(errors.begin(), errors.end());
      std::printf("%-12s %-8s valid %2d/%2d  seam error median %5.2f px, max %5.2f px  (last refusal: %s)  render %.2f ms/frame\n",
                  label, config::to_string(joint), valid, frames, errors.empty() ? -1.0 : errors[errors.size() / 2],
                  errors.empty() ? -1.0 : errors.back(), reason, 1000 * render_s / 60);
      EXPECT_GT(frames, 50);
    }
  }
}
