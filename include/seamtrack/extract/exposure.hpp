#pragma once
// Auto-exposure under the arc's light (camera.auto_exposure; docs/hardware.md "Auto-exposure").
//
// The arc's glare adds light to the whole frame around the torch; with the exposure set for a
// clean part it saturates the plates next to the laser line and the line vanishes in the
// white (a saturated pixel has no contrast left for the stripe). Shortening the exposure
// scales the glare and the stripe alike, so the stripe stands out again above the glare.
//
// The control looks where the stripe is (the last good stripe's points, which the pipeline
// keeps), a few stripe widths above and below it: the plates there, lit only by the glare.
// The 90th percentile of those gray levels is the level. It steps only when kConfirmFrames
// frames in a row ask the same way (a flash of spatter or one garbage frame never steps),
// from the level of those frames nearest the target: saturated (>= kSaturatedGray, the real
// level unknown) the exposure halves; above kHighRatio x target it scales by target / level;
// below kLowRatio x target it grows back toward the longest exposure, by at most kMaxRise
// per step (the gap between the two ratios keeps the arc's flicker, +-20 %, from hunting).
// After a change it waits kSettleFrames frames (a real camera applies a new exposure one or
// two frames later). Plain class: no clock, no I/O, no allocation.
#include "seamtrack/core/gray_view.hpp"

#include <array>
#include <cstdint>

namespace seamtrack::extract {

struct ExposureParams {
  double max_exposure_s = 500e-6;  // camera.exposure_us: the exposure for the part without the arc
  double min_exposure_s = 20e-6;   // camera.auto_exposure.min_exposure_us
  double target_gray = 128;        // camera.auto_exposure.target_gray
};

class ExposureControl {
 public:
  static constexpr int kMaxSamples = 64;
  static constexpr int kMinSamples = 8;       // fewer stripe points in the frame: no step
  static constexpr int kSaturatedGray = 250;
  static constexpr int kSettleFrames = 2;
  static constexpr int kConfirmFrames = 2;
  static constexpr double kHighRatio = 1.25, kLowRatio = 0.45, kMaxRise = 1.25;

  explicit ExposureControl(const ExposureParams& p);

  /// The gray level beside the stripe (its points (u, v) in this frame's pixels): the 90th
  /// percentile over the points of the brighter of (u, v - beside_px) and (u, v + beside_px).
  /// -1 when fewer than kMinSamples points lie in the image.
  static int level_beside(const GrayView& view, const std::array<std::int32_t, 2>* points, int n, int beside_px) noexcept;

  /// One frame's level in (level_beside; < 0: none). Returns true when exposure_s() changed.
  bool update(int level) noexcept;
  double exposure_s() const noexcept { return exposure_s_; }
  const ExposureParams& params() const noexcept { return p_; }

 private:
  ExposureParams p_;
  double exposure_s_;
  int settle_ = 0;
  int side_ = 0, run_ = 0, run_level_ = 0;  // the frames in a row asking the same way
};

}  // namespace seamtrack::extract
