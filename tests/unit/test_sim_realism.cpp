// The simulator's stripes against the real sensor's (issue 20): the statistics of
// tests/support/stripe_stats.hpp measured on the 13 real images in
// ../shared/data/real-stripes/ and on frames the simulated cell renders through
// config/sim-cell.yaml's camera. With imaging.realism: real_sensor every statistic must fall
// inside the range of the real images; with the old defaults the speckle or the profile must
// not (so the new options are what makes the difference). docs/simulator.md, "What real
// stripes look like", has the table these tests print.
#include "seamtrack/sim/scenario.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "stripe_stats.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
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

fs::path real_dir() { return fs::path(SEAMTRACK_SOURCE_DIR) / ".." / "shared" / "data" / "real-stripes"; }

bool on_ci() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::strcmp(ci, "true") == 0;
}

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

const std::vector<Stat>& stats_checked() {
  static const std::vector<Stat> s = {
      {"fwhm_median_px", [](const StripeStats& x) { return x.fwhm_median_px; }},
      {"fwhm_spread", [](const StripeStats& x) { return x.fwhm_spread; }},
      {"shape_ratio_80_20", [](const StripeStats& x) { return x.shape_ratio; }},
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
  std::printf("| %-22s | %5.2f | %4.2f | %4.2f | %5.3f | %5.3f | %4.2f | %5.0f | %5.0f | %4.1f | %4.2f | %4.2f | %4.2f | %4.0f |\n",
              name, s.fwhm_median_px, s.fwhm_spread, s.shape_ratio, s.speckle_contrast, s.speckle_contrast_smooth,
              s.saturated_share, s.saturated_run_median_px, s.saturated_run_max_px, s.background_level,
              s.background_noise, s.ghost_share, s.ghost_relative, s.ghost_distance_px);
}

}  // namespace

// The table of docs/simulator.md (printed; checks only that the images are there and measurable).
TEST(SimRealism, TheRealImagesAreMeasurable) {
  REQUIRE_REAL_IMAGES();
  std::printf("| image | FWHM px | spread | w80/w20 | speckle | speckle 9col | sat share | sat run med | sat run max | bg | bg noise | ghost share | ghost rel | ghost dist px |\n");
  for (const auto& [name, st] : real_stats()) {
    print_row(name.c_str(), st);
    EXPECT_GE(st.columns, 900) << name << ": the stripe is not found in most columns";
    EXPECT_GE(st.width_columns, 200) << name;
  }
  for (const auto& [label, spec] : std::vector<std::pair<const char*, sim::ImagingSpec>>{
           {"rendered, old defaults", sim::ImagingSpec{}}, {"rendered, real_sensor", real_sensor()}}) {
    const auto frames = rendered(spec);
    StripeStats med;
    med.fwhm_median_px = median_over(frames, stats_checked()[0]);
    med.fwhm_spread = median_over(frames, stats_checked()[1]);
    med.shape_ratio = median_over(frames, stats_checked()[2]);
    med.speckle_contrast = median_over(frames, stats_checked()[3]);
    med.speckle_contrast_smooth = median_over(frames, stats_checked()[4]);
    med.saturated_share = median_over(frames, stats_checked()[5]);
    med.saturated_run_median_px = median_over(frames, stats_checked()[6]);
    med.saturated_run_max_px = median_over(frames, {"", [](const StripeStats& x) { return x.saturated_run_max_px; }});
    med.background_level = median_over(frames, stats_checked()[7]);
    med.background_noise = median_over(frames, stats_checked()[8]);
    med.ghost_share = median_over(frames, stats_checked()[9]);
    med.ghost_relative = median_over(frames, stats_checked()[10]);
    med.ghost_distance_px = median_over(frames, stats_checked()[11]);
    print_row(label, med);
  }
  const auto ranges = real_ranges();
  for (std::size_t i = 0; i < ranges.size(); ++i)
    std::printf("  real range %-24s %8.3f .. %8.3f\n", stats_checked()[i].name, ranges[i].lo, ranges[i].hi);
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
  const double speckle = median_over(frames, stats_checked()[3]);
  const double speckle9 = median_over(frames, stats_checked()[4]);
  const double shape = median_over(frames, stats_checked()[2]);
  const double width = median_over(frames, stats_checked()[0]);
  std::printf("old defaults: speckle %.3f (real %.3f .. %.3f), 9-col %.3f, shape %.3f (real %.3f .. %.3f), FWHM %.2f\n",
              speckle, ranges[3].lo, ranges[3].hi, speckle9, shape, ranges[2].lo, ranges[2].hi, width);
  EXPECT_TRUE(!ranges[3].contains(speckle) || !ranges[4].contains(speckle9) || !ranges[2].contains(shape))
      << "the old defaults' stripes already look real: the speckle and profile statistics do not tell them apart";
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
