// Extraction accuracy against the simulator's ground truth (issue 4's figures), fixed seeds.
// Frames are rendered by the simulated cell through its own camera model, so these are the
// numbers a tracking run sees.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/extract/extractor.hpp"
#include "seamtrack/runtime/extraction.hpp"
#include "seamtrack/sim/random.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

using namespace seamtrack;

namespace {

using seamtrack::test::sim_cell;

/// A straight seam (the plates are planar, as test coupons are) or a gently bent spatial one.
enum class SeamShape { straight, spatial };

sim::Scenario base_scenario(config::JointType joint, std::uint64_t seed, SeamShape shape = SeamShape::straight) {
  sim::Scenario s;
  s.seed = seed;
  s.workpiece.joint = joint;
  s.workpiece.groove_angle_rad = joint == config::JointType::fillet ? M_PI / 2 : M_PI / 3;
  s.workpiece.root_gap_mm = joint == config::JointType::butt ? 1.0 : 0.5;
  s.workpiece.thickness_mm = joint == config::JointType::lap ? 3 : 5;
  s.workpiece.plate_width_mm = 60;
  if (shape == SeamShape::straight) {
    s.workpiece.seam_points_mm = {Vec3(400, -130, 200), Vec3(400, 150, 200)};
  } else {
    s.workpiece.seam_points_mm = {Vec3(400, -130, 200), Vec3(415, 0, 206), Vec3(400, 150, 212)};
  }
  s.imaging.pixel_noise = 2;
  s.imaging.speckle = 0.1;
  return s;
}

/// The torch on the seam at s, displaced by (lateral, height) mm and tilted by small angles:
/// the poses a tracking run goes through.
Transform perturbed_pose(const sim::SimCell& cell, double s, double lateral_mm, double height_mm, double roll_rad,
                         double pitch_rad) {
  Transform p = cell.tool_pose_on_seam(s);
  const Mat3 r = p.linear();
  p.translation() += lateral_mm * r.col(1) - height_mm * r.col(2);
  p.linear() = r * rot_x(roll_rad) * rot_y(pitch_rad);
  return p;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t i = static_cast<std::size_t>(std::clamp(q * static_cast<double>(v.size() - 1), 0.0,
                                                            static_cast<double>(v.size() - 1)));
  return v[i];
}

/// SEAMTRACK_DUMP_DIR=/some/dir: write the frames the extractor refused there (debugging).
void dump(const hal::Image8& img, const char* tag, int k) {
  const char* dir = std::getenv("SEAMTRACK_DUMP_DIR");
  if (dir == nullptr) return;
  const cv::Mat m(img.height, img.width, CV_8UC1, const_cast<std::uint8_t*>(img.data()), static_cast<std::size_t>(img.stride));
  cv::imwrite(std::string(dir) + "/" + tag + "-" + std::to_string(k) + ".png", m);
}

/// The joint itself is not imaged: a hole in the stripe or a shifted (jumped) stretch covers
/// the columns within zone_px of the seam point. No extractor can answer such a frame right;
/// like a corrupt frame it must be refused or answered within 3 px.
bool joint_hidden(const sim::FrameTruth& t, double zone_px) {
  const double u0 = t.seam_px.x() - zone_px, u1 = t.seam_px.x() + zone_px;
  auto covers = [&](const sim::StripeStretch& st) {
    const double a = std::min(st.from_px.x(), st.to_px.x()), b = std::max(st.from_px.x(), st.to_px.x());
    return b > a && b >= u0 && a <= u1;
  };
  for (int i = 0; i < t.effects.holes && i < sim::kMaxHoles; ++i) {
    if (covers(t.holes[static_cast<std::size_t>(i)])) return true;
  }
  return t.effects.jump && covers(t.jump);
}

}  // namespace

class ExtractAccuracyClean : public ::testing::TestWithParam<config::JointType> {};

TEST_P(ExtractAccuracyClean, SeamPointMedianAndP99OnIndependentFrames) {
  const config::JointType joint = GetParam();
  const config::CellConfig cfg = sim_cell();
  hal::ManualClock clock(0);
  std::string err;
  auto cell = sim::SimCell::create(cfg, base_scenario(joint, 21), clock, err);
  ASSERT_TRUE(cell) << err;
  hal::Image8 img(cfg.camera.width_px, cfg.camera.height_px);
  extract::Extractor x(runtime::to_extract_joint(joint), img.width, img.height, {}, cfg.calibration.sensor_model());
  const double len = cell->workpiece().curve().length();
  std::vector<double> errors;
  int invalid = 0, frames = 0;
  for (std::uint64_t k = 0; k < 150; ++k) {
    const auto u = [&](std::uint64_t stream) { return sim::uniform01(sim::hash3(99, stream, k)) * 2 - 1; };
    const double s = 10 + (len - 80) * sim::uniform01(sim::hash3(99, 0, k));
    const Transform pose = perturbed_pose(*cell, s, 5 * u(1), 3 * u(2), 0.05 * u(3), 0.05 * u(4));
    sim::FrameTruth t;
    cell->render_at(pose, k, s + 50, img, t);
    if (!t.visible) continue;
    ++frames;
    x.reset();  // every frame independent: a cold first frame
    const auto& r = x.process(GrayView{img.data(), img.width, img.height, img.stride});
    if (!r.valid) {
      ++invalid;
      if (invalid <= 3) std::printf("  invalid frame %d: %s\n", static_cast<int>(k), r.reason);
      dump(img, config::to_string(joint), static_cast<int>(k));
      continue;
    }
    errors.push_back((r.seam_px - t.seam_px).norm());
  }
  ASSERT_GT(frames, 120);
  const double median = percentile(errors, 0.5), p99 = percentile(errors, 0.99);
  RecordProperty("median_px", std::to_string(median));
  RecordProperty("p99_px", std::to_string(p99));
  std::printf("%s clean: %d frames, %d invalid, median %.3f px, p99 %.3f px, max %.3f px\n", config::to_string(joint),
              frames, invalid, median, p99, percentile(errors, 1.0));
  EXPECT_LE(invalid, frames / 50) << "clean frames should be valid";
  EXPECT_LE(median, 0.3);
  EXPECT_LE(p99, 1.0);
}

INSTANTIATE_TEST_SUITE_P(AllJoints, ExtractAccuracyClean,
                         ::testing::Values(config::JointType::v_groove, config::JointType::fillet,
                                           config::JointType::lap, config::JointType::butt),
                         [](const ::testing::TestParamInfo<config::JointType>& p) { return std::string(config::to_string(p.param)); });

TEST(ExtractAccuracyHeavy, SpatterGlareAndCorruptFramesAsASequence) {
  // Heavy spatter, strong glare, groove reflections, holes, jumps and 5 % corrupt frames,
  // processed as one sequence (ROI tracking, Kalman gate) along a spatial V-groove while the
  // torch wanders +-2 mm sideways and +-1 mm in height as a tracking run would.
  const config::CellConfig cfg = sim_cell();
  sim::Scenario sc = base_scenario(config::JointType::v_groove, 23, SeamShape::spatial);
  sc.imaging.spatter = 1.0;
  sc.imaging.arc_glare = 0.5;
  sc.imaging.reflections = 0.6;
  sc.imaging.holes = 0.2;
  sc.imaging.jumps = 0.1;
  sc.imaging.corrupt_frame_ratio = 0.05;
  sc.imaging.pixel_noise = 5;
  hal::ManualClock clock(0);
  std::string err;
  auto cell = sim::SimCell::create(cfg, sc, clock, err);
  ASSERT_TRUE(cell) << err;
  hal::Image8 img(cfg.camera.width_px, cfg.camera.height_px);
  extract::Extractor x(extract::Joint::v_groove, img.width, img.height, {}, cfg.calibration.sensor_model());
  const double len = cell->workpiece().curve().length();
  std::map<std::string, int> reasons;  // why good frames were refused
  int good = 0, good_valid = 0, far_off = 0, corrupt = 0, corrupt_bad = 0, valid_total = 0, hidden = 0, hidden_bad = 0;
  const int n = 800;
  for (int k = 0; k < n; ++k) {
    const double s = (len - 60) * k / n;
    const double lat = 2.0 * std::sin(k * 0.021), h = 1.0 * std::sin(k * 0.013 + 1);
    const Transform pose = perturbed_pose(*cell, s, lat, h, 0, 0);
    sim::FrameTruth t;
    cell->render_at(pose, static_cast<std::uint64_t>(k), s + 50, img, t);
    const auto& r = x.process(GrayView{img.data(), img.width, img.height, img.stride});
    const double e = r.valid ? (r.seam_px - t.seam_px).norm() : 0;
    valid_total += r.valid ? 1 : 0;
    if (t.corrupt) {
      ++corrupt;
      if (r.valid && e > 3) ++corrupt_bad;
      continue;
    }
    if (!t.visible) continue;
    if (joint_hidden(t, 50)) {
      ++hidden;
      if (r.valid && e > 3) ++hidden_bad;
      continue;
    }
    ++good;
    if (!r.valid) {
      ++reasons[r.reason];
      dump(img, "heavy", k);
    }
    if (r.valid) {
      ++good_valid;
      if (e > 3) ++far_off;
    }
  }
  std::printf("heavy: %d good frames, %d valid (%.1f %%), %d more than 3 px off; %d corrupt, %d accepted > 3 px off; "
              "%d with the joint hidden (hole or jump), %d accepted > 3 px off\n",
              good, good_valid, 100.0 * good_valid / std::max(good, 1), far_off, corrupt, corrupt_bad, hidden, hidden_bad);
  for (const auto& [why, count] : reasons) std::printf("  refused %d good frames: %s\n", count, why.c_str());
  ASSERT_GT(good, 600);
  ASSERT_GT(corrupt, 20);
  EXPECT_LT(hidden, n / 10) << "the joint-hidden exemption must stay small";
  EXPECT_GE(good_valid, 0.97 * good);
  EXPECT_LE(far_off, static_cast<int>(0.002 * n)) << "valid answers more than 3 px off";
  EXPECT_EQ(corrupt_bad, 0) << "corrupt frames accepted with a wrong answer";
  EXPECT_EQ(hidden_bad, 0) << "frames with the joint hidden accepted with a wrong answer";
}

// Issue 20: a fillet under heavy spatter (0.9), strong arc glare (0.8) and pixel noise 6, as a
// sequence along a straight fillet while the torch wanders as in a tracking run. Spatter
// streaks touching the stripe next to the corner are outliers of the robust legs, not a
// reason to refuse: at least 85 % of the frames that show the joint are valid, and no valid
// answer is more than 3 px off the truth. (Before the fillet searched its candidates: 26 of
// 30 such frames refused, "stray points at the joint" and "lines nearly parallel".)
TEST(ExtractAccuracyHeavy, FilletUnderHeavySpatterAndGlare) {
  const config::CellConfig cfg = sim_cell();
  sim::Scenario sc = base_scenario(config::JointType::fillet, 29);
  sc.imaging.spatter = 0.9;
  sc.imaging.arc_glare = 0.8;
  sc.imaging.pixel_noise = 6;
  hal::ManualClock clock(0);
  std::string err;
  auto cell = sim::SimCell::create(cfg, sc, clock, err);
  ASSERT_TRUE(cell) << err;
  hal::Image8 img(cfg.camera.width_px, cfg.camera.height_px);
  extract::Extractor x(extract::Joint::fillet, img.width, img.height, runtime::extractor_params(cfg),
                       cfg.calibration.sensor_model());
  const double len = cell->workpiece().curve().length();
  std::map<std::string, int> reasons;
  int good = 0, valid = 0, far_off = 0, hidden = 0, hidden_bad = 0;
  double worst = 0;
  const int n = 300;
  for (int k = 0; k < n; ++k) {
    const double s = (len - 60) * k / n;
    const double lat = 2.0 * std::sin(k * 0.021), h = 1.0 * std::sin(k * 0.013 + 1);
    sim::FrameTruth t;
    // The torch at its working pitch above the seam, as in a tracking run: the arc's glare is
    // centred on its tip.
    Transform pose = perturbed_pose(*cell, s, lat, h, 0, 0);
    pose.translation() -= cfg.tracking.pitch_mm * pose.linear().col(2);
    cell->render_at(pose, static_cast<std::uint64_t>(k), s + 50, img, t);
    const auto& r = x.process(GrayView{img.data(), img.width, img.height, img.stride});
    const double e = r.valid ? (r.seam_px - t.seam_px).norm() : 0;
    if (!t.visible) continue;
    if (joint_hidden(t, 50)) {
      ++hidden;
      if (r.valid && e > 3) ++hidden_bad;
      continue;
    }
    ++good;
    if (!r.valid) {
      ++reasons[r.reason];
      dump(img, "fillet-heavy", k);
      continue;
    }
    ++valid;
    worst = std::max(worst, e);
    if (e > 3) ++far_off;
  }
  std::printf("fillet heavy: %d good frames, %d valid (%.1f %%), %d more than 3 px off (worst %.2f px); %d with the "
              "joint hidden, %d accepted > 3 px off\n",
              good, valid, 100.0 * valid / std::max(good, 1), far_off, worst, hidden, hidden_bad);
  for (const auto& [why, count] : reasons) std::printf("  refused %d good frames: %s\n", count, why.c_str());
  ASSERT_GT(good, 250);
  EXPECT_GE(valid, 0.85 * good);
  EXPECT_EQ(far_off, 0);
  EXPECT_EQ(hidden_bad, 0);
}
