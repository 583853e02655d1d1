// Auto-exposure under the arc's light (extract::ExposureControl; docs/hardware.md).
#include "seamtrack/extract/exposure.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <vector>

using namespace seamtrack;
using extract::ExposureControl;
using extract::ExposureParams;

namespace {

ExposureParams params() {
  ExposureParams p;
  p.max_exposure_s = 500e-6;
  p.min_exposure_s = 20e-6;
  p.target_gray = 128;
  return p;
}

// Feeds `level` until the control steps (at most 10 frames); returns the frames it took.
int frames_to_step(ExposureControl& c, int level) {
  for (int k = 1; k <= 10; ++k)
    if (c.update(level)) return k;
  return -1;
}

}  // namespace

TEST(ExposureControl, LevelIsThe90thPercentileBesideTheStripe) {
  // A horizontal stripe at row 50; the plates 12 rows above at 10, below at gray 100 + column
  // index / 4 (brighter toward the right, as glare would be); a bright speck at one column.
  const int w = 64, h = 100;
  std::vector<std::uint8_t> img(static_cast<std::size_t>(w * h), 0);
  std::array<std::array<std::int32_t, 2>, 64> pts{};
  for (int u = 0; u < w; ++u) {
    img[static_cast<std::size_t>((50 - 12) * w + u)] = 10;
    img[static_cast<std::size_t>((50 + 12) * w + u)] = static_cast<std::uint8_t>(100 + u / 4);
    pts[static_cast<std::size_t>(u)] = {u, 50};
  }
  img[static_cast<std::size_t>((50 + 12) * w + 3)] = 255;  // one spatter blob: not the 90th percentile
  const GrayView view{img.data(), w, h, w};
  const int level = ExposureControl::level_beside(view, pts.data(), 64, 12);
  // 64 values: 100 + u/4 for u != 3, and 255. The 90th percentile (index 56 of 0..63).
  EXPECT_GE(level, 113);
  EXPECT_LE(level, 115);
  // Too few points in the image: no level.
  EXPECT_EQ(ExposureControl::level_beside(view, pts.data(), ExposureControl::kMinSamples - 1, 12), -1);
  std::array<std::array<std::int32_t, 2>, 64> outside{};
  for (auto& p : outside) p = {-5, 50};
  EXPECT_EQ(ExposureControl::level_beside(view, outside.data(), 64, 12), -1);
  EXPECT_EQ(ExposureControl::level_beside(GrayView{}, pts.data(), 64, 12), -1);
}

TEST(ExposureControl, SaturationHalvesTheExposureAfterTwoFramesInARow) {
  ExposureControl c(params());
  EXPECT_DOUBLE_EQ(c.exposure_s(), 500e-6);
  // One saturated frame (a flash, a garbage frame the screen missed) alone never steps.
  EXPECT_FALSE(c.update(255));
  EXPECT_FALSE(c.update(60));
  EXPECT_DOUBLE_EQ(c.exposure_s(), 500e-6);
  EXPECT_EQ(frames_to_step(c, 255), 2);
  EXPECT_DOUBLE_EQ(c.exposure_s(), 250e-6);
  // Then it waits for the camera to apply it: kSettleFrames frames, then two more to confirm.
  EXPECT_EQ(frames_to_step(c, 255), ExposureControl::kSettleFrames + ExposureControl::kConfirmFrames);
  EXPECT_DOUBLE_EQ(c.exposure_s(), 125e-6);
}

TEST(ExposureControl, BrightButUnsaturatedScalesToTheTargetAndStopsThere) {
  ExposureControl c(params());
  EXPECT_EQ(frames_to_step(c, 200), 2);
  EXPECT_NEAR(c.exposure_s(), 500e-6 * 128.0 / 200.0, 1e-9);
  // Within [kLowRatio, kHighRatio] x target: no change, however long (the arc's flicker).
  const double e = c.exposure_s();
  for (int k = 0; k < 50; ++k) EXPECT_FALSE(c.update(k % 2 ? 150 : 70));
  EXPECT_DOUBLE_EQ(c.exposure_s(), e);
}

TEST(ExposureControl, DarkGrowsBackBy25PercentPerStepUpToTheConfiguredExposure) {
  ExposureControl c(params());
  // At the longest exposure already: dark plates (no arc) change nothing.
  for (int k = 0; k < 10; ++k) EXPECT_FALSE(c.update(5));
  ASSERT_EQ(frames_to_step(c, 255), 2);
  ASSERT_EQ(frames_to_step(c, 255), 4);
  ASSERT_DOUBLE_EQ(c.exposure_s(), 125e-6);
  // The arc goes off: the plates are dark, the exposure grows back, at most x1.25 per step.
  double prev = c.exposure_s();
  int steps = 0;
  while (c.exposure_s() < 500e-6 && steps < 20) {
    ASSERT_GT(frames_to_step(c, 5), 0);
    EXPECT_LE(c.exposure_s(), prev * ExposureControl::kMaxRise + 1e-12);
    prev = c.exposure_s();
    ++steps;
  }
  EXPECT_DOUBLE_EQ(c.exposure_s(), 500e-6);
  EXPECT_EQ(steps, 7);  // 125 us x 1.25^6 = 477 us, then capped at 500
  EXPECT_EQ(frames_to_step(c, 5), -1);
}

TEST(ExposureControl, NeverBelowTheShortestNorWithoutALevel) {
  ExposureControl c(params());
  for (int k = 0; k < 100; ++k) (void)c.update(255);
  EXPECT_DOUBLE_EQ(c.exposure_s(), 20e-6);
  // No level (no stripe known, a garbage frame): nothing moves, and a run is broken by it.
  ExposureControl d(params());
  EXPECT_FALSE(d.update(255));
  EXPECT_FALSE(d.update(-1));
  EXPECT_FALSE(d.update(255));
  EXPECT_DOUBLE_EQ(d.exposure_s(), 500e-6);
  EXPECT_TRUE(d.update(255));
  // Bad parameters are clamped, not trusted.
  ExposureParams p = params();
  p.min_exposure_s = 1.0;  // longer than the longest
  ExposureControl e(p);
  EXPECT_DOUBLE_EQ(e.params().min_exposure_s, 500e-6);
  EXPECT_FALSE(e.update(255));
  EXPECT_FALSE(e.update(255));  // it cannot go shorter: no change reported
}
