#include "seamtrack/extract/exposure.hpp"

#include <algorithm>
#include <cmath>

namespace seamtrack::extract {

ExposureControl::ExposureControl(const ExposureParams& p) : p_(p) {
  if (!(p_.max_exposure_s > 0)) p_.max_exposure_s = 500e-6;
  p_.min_exposure_s = std::clamp(p_.min_exposure_s, 1e-7, p_.max_exposure_s);
  p_.target_gray = std::clamp(p_.target_gray, 16.0, 224.0);
  exposure_s_ = p_.max_exposure_s;
}

int ExposureControl::level_beside(const GrayView& view, const std::array<std::int32_t, 2>* points, int n,
                                  int beside_px) noexcept {
  if (view.empty() || points == nullptr) return -1;
  std::array<int, kMaxSamples> g{};
  int m = 0;
  for (int i = 0; i < n && m < kMaxSamples; ++i) {
    const int u = points[i][0], v = points[i][1];
    if (u < 0 || u >= view.width) continue;
    beside_px = std::max(1, beside_px);
    const int above = v - beside_px, below = v + beside_px;
    int best = -1;
    if (above >= 0 && above < view.height) best = std::max(best, static_cast<int>(view.at(u, above)));
    if (below >= 0 && below < view.height) best = std::max(best, static_cast<int>(view.at(u, below)));
    if (best >= 0) g[static_cast<std::size_t>(m++)] = best;
  }
  if (m < kMinSamples) return -1;
  const auto k = static_cast<std::ptrdiff_t>((9 * (m - 1)) / 10);
  std::nth_element(g.begin(), g.begin() + k, g.begin() + m);
  return g[static_cast<std::size_t>(k)];
}

bool ExposureControl::update(int level) noexcept {
  if (settle_ > 0) {
    --settle_;
    return false;
  }
  const double t = p_.target_gray;
  // Which way this frame's level asks to go: -1 shorter, +1 longer, 0 stay (or no level).
  int side = 0;
  if (level >= 0) {
    if (level > kHighRatio * t)
      side = -1;
    else if (level < kLowRatio * t && exposure_s_ < p_.max_exposure_s)
      side = 1;
  }
  if (side == 0 || side != side_) {
    side_ = side;
    run_ = side == 0 ? 0 : 1;
    run_level_ = level;
    if (side == 0) return false;
  } else {
    ++run_;
    // The level nearest the target in the run: a flash or a dark frame alone never steps.
    run_level_ = side < 0 ? std::min(run_level_, level) : std::max(run_level_, level);
  }
  if (run_ < kConfirmFrames) return false;
  double f = 1.0;
  if (side < 0)
    f = run_level_ >= kSaturatedGray ? 0.5 : t / run_level_;
  else
    f = std::min(kMaxRise, t / std::max(run_level_, 1));
  side_ = 0;
  run_ = 0;
  const double e = std::clamp(exposure_s_ * f, p_.min_exposure_s, p_.max_exposure_s);
  if (std::abs(e - exposure_s_) <= 1e-3 * exposure_s_) return false;
  exposure_s_ = e;
  settle_ = kSettleFrames;
  return true;
}

}  // namespace seamtrack::extract
