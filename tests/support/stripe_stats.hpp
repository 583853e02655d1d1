#pragma once
// What a laser-stripe image looks like, in numbers: the statistics the simulator's images are
// compared with the real sensor's by (docs/simulator.md, "What real stripes look like";
// tests/unit/test_sim_realism.cpp). Header-only, test support; not a real-time path.
//
// The stripe is taken to run roughly along u (one crossing per column, as in every real and
// simulated image of the project). Its rough centre line: per column, the row of the
// brightest pixel of the column smoothed by a 5-row box. A column is "usable" when that
// smoothed peak stands at least kMinContrast gray above the image's median.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace seamtrack::test {

struct Gray8View {
  const std::uint8_t* data = nullptr;
  int width = 0, height = 0, stride = 0;
  int at(int u, int v) const { return data[static_cast<std::size_t>(v) * static_cast<std::size_t>(stride) + static_cast<std::size_t>(u)]; }
};

struct StripeStats {
  int columns = 0;  // usable columns (the stripe is there)
  int width_columns = 0;  // columns the width was measured in
  // Width across the stripe (FWHM, px, corrected for the stripe's slope): median and spread.
  double fwhm_median_px = 0;
  double fwhm_p10_px = 0, fwhm_p90_px = 0;
  double fwhm_spread = 0;  // (p90 - p10) / median
  // Cross-section shape: width at 80 % / width at 20 % of (peak - background), median.
  // A Gaussian gives 0.37; a flat top (a saturated core) more.
  double shape_ratio = 0;
  // Asymmetry at 20 %: (below - above) / (below + above), the two half-widths from the peak
  // row (below: toward +v), median over the columns (signed) and median of its size.
  double asymmetry = 0;
  double asymmetry_abs = 0;
  // Along the line: std / mean of the column's peak gray (mean of the 3 rows at the centre),
  // per window of 50 consecutive usable columns, median over the windows. Windows with more
  // than half their columns saturated are left out (a clipped line shows no speckle); NaN
  // when no window is left (speckle_windows = 0).
  double speckle_contrast = 0;
  // Same, of the 3-row peak smoothed over 9 columns: the slow part (correlation length of
  // several px and more); speckle_contrast - this is the pixel-scale grain.
  double speckle_contrast_smooth = 0;
  int speckle_windows = 0;
  // Share of usable columns whose brightest pixel near the centre is 255, and the lengths
  // (columns) of the saturated stretches: median and longest, in columns.
  double saturated_share = 0;
  double saturated_run_median_px = 0;
  double saturated_run_max_px = 0;
  // Background: pixels more than 50 rows from the centre line of usable columns. Level:
  // median; noise: std of those within median +- 15 gray (bright clutter left out).
  double background_level = 0;
  double background_noise = 0;
  // Faint second line: a separate ridge (a dip between) 4 .. 80 px beside the main one in
  // the same column, 8 gray or more above the background and at most 0.8 of the main peak.
  // Share of usable columns with one; relative brightness (ghost - bg) / (peak - bg) and
  // distance from the main ridge (px), medians over those columns (0 when share < 0.05).
  double ghost_share = 0;
  double ghost_relative = 0;
  double ghost_distance_px = 0;
};

namespace stripe_stats_detail {

inline double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

inline double std_over_mean(const std::vector<double>& v) {
  if (v.size() < 2) return 0;
  double m = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  s = std::sqrt(s / static_cast<double>(v.size() - 1));
  return m > 0 ? s / m : 0;
}

}  // namespace stripe_stats_detail

inline constexpr int kMinContrast = 40;

inline StripeStats measure_stripe(const Gray8View& img) {
  using stripe_stats_detail::quantile;
  using stripe_stats_detail::std_over_mean;
  StripeStats st;
  const int W = img.width, H = img.height;
  if (W < 64 || H < 64 || img.data == nullptr) return st;
  const auto wz = static_cast<std::size_t>(W);

  // Image median (the background, roughly): histogram.
  std::vector<long> hist(256, 0);
  for (int v = 0; v < H; v += 2)
    for (int u = 0; u < W; u += 2) ++hist[static_cast<std::size_t>(img.at(u, v))];
  long total = 0, acc = 0;
  for (long c : hist) total += c;
  int median = 0;
  for (int g = 0; g < 256; ++g) {
    acc += hist[static_cast<std::size_t>(g)];
    if (2 * acc >= total) {
      median = g;
      break;
    }
  }

  // Rough centre line: the brightest row of the 5-row box-smoothed column.
  std::vector<int> row(wz, -1);
  std::vector<double> smooth_peak(wz, 0);
  for (int u = 0; u < W; ++u) {
    int best = -1, best_v = -1;
    int s = 0;
    for (int v = 0; v < 5; ++v) s += img.at(u, v);
    for (int v = 2; v < H - 2; ++v) {
      if (v > 2) s += img.at(u, v + 2) - img.at(u, v - 3);
      if (s > best) {
        best = s;
        best_v = v;
      }
    }
    smooth_peak[static_cast<std::size_t>(u)] = best / 5.0;
    if (best / 5.0 - median >= kMinContrast) row[static_cast<std::size_t>(u)] = best_v;
  }
  auto usable = [&](int u) { return u >= 0 && u < W && row[static_cast<std::size_t>(u)] >= 0; };

  // Peak gray along u (mean of the 3 centre rows), saturation.
  std::vector<double> peak(wz, 0);
  std::vector<bool> sat(wz, false);
  for (int u = 0; u < W; ++u) {
    if (!usable(u)) continue;
    const int r = row[static_cast<std::size_t>(u)];
    double m = 0;
    for (int v = r - 1; v <= r + 1; ++v) m += img.at(u, std::clamp(v, 0, H - 1));
    peak[static_cast<std::size_t>(u)] = m / 3.0;
    int mx = 0;
    for (int v = std::max(0, r - 3); v <= std::min(H - 1, r + 3); ++v) mx = std::max(mx, img.at(u, v));
    sat[static_cast<std::size_t>(u)] = mx >= 255;
    ++st.columns;
  }
  if (st.columns < 50) return st;

  // Background: far from the line.
  std::vector<long> bh(256, 0);
  for (int u = 0; u < W; u += 2) {
    if (!usable(u)) continue;
    const int r = row[static_cast<std::size_t>(u)];
    for (int v = 0; v < H; ++v)
      if (std::abs(v - r) > 50) ++bh[static_cast<std::size_t>(img.at(u, v))];
  }
  {
    long n = 0, a = 0;
    for (long c : bh) n += c;
    int bmed = 0;
    for (int g = 0; g < 256; ++g) {
      a += bh[static_cast<std::size_t>(g)];
      if (2 * a >= n) {
        bmed = g;
        break;
      }
    }
    double s0 = 0, s1 = 0, s2 = 0;
    for (int g = std::max(0, bmed - 15); g <= std::min(255, bmed + 15); ++g) {
      const auto c = static_cast<double>(bh[static_cast<std::size_t>(g)]);
      s0 += c;
      s1 += c * g;
      s2 += c * g * g;
    }
    st.background_level = bmed;
    st.background_noise = s0 > 1 ? std::sqrt(std::max(0.0, s2 / s0 - (s1 / s0) * (s1 / s0))) : 0;
  }
  const double bg = st.background_level;

  // Width and shape: the column profile averaged over 5 columns (u-2 .. u+2).
  std::vector<double> prof(static_cast<std::size_t>(H));
  std::vector<double> fwhm, ratio, asym, asym_abs;
  std::vector<double> hw20(wz, -1);
  auto crossing = [&](int c, double level, int dir) -> double {
    // First v from c in direction dir where prof < level, interpolated; NaN if none in 60 px.
    for (int k = 1; k <= 60; ++k) {
      const int v = c + dir * k;
      if (v < 0 || v >= H) return std::numeric_limits<double>::quiet_NaN();
      const double a = prof[static_cast<std::size_t>(v - dir)], b = prof[static_cast<std::size_t>(v)];
      if (b < level) return (v - dir) + dir * ((a - level) / std::max(a - b, 1e-9));
    }
    return std::numeric_limits<double>::quiet_NaN();
  };
  for (int u = 12; u < W - 12; ++u) {
    if (!usable(u) || !usable(u - 10) || !usable(u + 10) || !usable(u - 2) || !usable(u + 2)) continue;
    const int r = row[static_cast<std::size_t>(u)];
    const double slope = (row[static_cast<std::size_t>(u + 10)] - row[static_cast<std::size_t>(u - 10)]) / 20.0;
    if (std::abs(slope) > 1.0) continue;
    bool straight = true;
    for (int k : {-10, -5, -2, 2, 5, 10})
      straight = straight && std::abs(row[static_cast<std::size_t>(u + k)] - (r + slope * k)) <= 3.0;
    if (!straight) continue;
    const int v0 = std::max(0, r - 70), v1 = std::min(H - 1, r + 70);
    for (int v = v0; v <= v1; ++v) {
      double m = 0;
      for (int du = -2; du <= 2; ++du) m += img.at(u + du, v);
      prof[static_cast<std::size_t>(v)] = m / 5.0;
    }
    int c = r;
    for (int v = std::max(v0, r - 3); v <= std::min(v1, r + 3); ++v)
      if (prof[static_cast<std::size_t>(v)] > prof[static_cast<std::size_t>(c)]) c = v;
    const double p = prof[static_cast<std::size_t>(c)];
    if (p - bg < kMinContrast) continue;
    auto width_at = [&](double f) {
      const double level = bg + f * (p - bg);
      return crossing(c, level, +1) - crossing(c, level, -1);
    };
    const double cosang = 1.0 / std::sqrt(1.0 + slope * slope);
    const double w50 = width_at(0.5), w80 = width_at(0.8), w20 = width_at(0.2);
    if (!std::isfinite(w50) || !std::isfinite(w80) || !std::isfinite(w20) || w20 <= 0) continue;
    {
      const double level = bg + 0.2 * (p - bg);
      const double below = crossing(c, level, +1) - c, above = c - crossing(c, level, -1);
      asym.push_back((below - above) / (below + above));
      asym_abs.push_back(std::abs(asym.back()));
    }
    fwhm.push_back(w50 * cosang);
    ratio.push_back(w80 / w20);
    hw20[static_cast<std::size_t>(u)] = w20 / 2;
  }
  st.width_columns = static_cast<int>(fwhm.size());
  if (!fwhm.empty()) {
    st.fwhm_median_px = quantile(fwhm, 0.5);
    st.fwhm_p10_px = quantile(fwhm, 0.1);
    st.fwhm_p90_px = quantile(fwhm, 0.9);
    st.fwhm_spread = (st.fwhm_p90_px - st.fwhm_p10_px) / st.fwhm_median_px;
    st.shape_ratio = quantile(ratio, 0.5);
    st.asymmetry = quantile(asym, 0.5);
    st.asymmetry_abs = quantile(asym_abs, 0.5);
  }

  // Speckle along u: windows of 50 consecutive usable columns.
  {
    std::vector<double> raw_c, smooth_c, win, win_s;
    int win_sat = 0;
    for (int u = 0; u < W; ++u) {
      if (!usable(u)) {
        win.clear();
        win_s.clear();
        win_sat = 0;
        continue;
      }
      win_sat += sat[static_cast<std::size_t>(u)] ? 1 : 0;
      win.push_back(peak[static_cast<std::size_t>(u)]);
      double sm = 0;
      int ns = 0;
      for (int du = -4; du <= 4; ++du)
        if (usable(u + du)) {
          sm += peak[static_cast<std::size_t>(u + du)];
          ++ns;
        }
      win_s.push_back(sm / ns);
      if (win.size() == 50) {
        if (2 * win_sat <= 50) {
          raw_c.push_back(std_over_mean(win));
          smooth_c.push_back(std_over_mean(win_s));
        }
        win.clear();
        win_s.clear();
        win_sat = 0;
      }
    }
    st.speckle_windows = static_cast<int>(raw_c.size());
    st.speckle_contrast = quantile(raw_c, 0.5);  // NaN when empty
    st.speckle_contrast_smooth = quantile(smooth_c, 0.5);
  }

  // Saturated stretches.
  {
    std::vector<double> runs;
    int n_sat = 0, run = 0;
    for (int u = 0; u <= W; ++u) {
      const bool s = u < W && usable(u) && sat[static_cast<std::size_t>(u)];
      if (s) {
        ++n_sat;
        ++run;
      } else if (run > 0) {
        runs.push_back(run);
        run = 0;
      }
    }
    st.saturated_share = static_cast<double>(n_sat) / st.columns;
    if (!runs.empty()) {
      st.saturated_run_median_px = quantile(runs, 0.5);
      st.saturated_run_max_px = *std::max_element(runs.begin(), runs.end());
    }
  }

  // Faint second line, on the image smoothed over 9 columns x 5 rows.
  {
    std::vector<double> colavg(static_cast<std::size_t>(H)), sm(static_cast<std::size_t>(H));
    std::vector<double> rel, dist;
    for (int u = 4; u < W - 4; ++u) {
      if (!usable(u)) continue;
      const int r = row[static_cast<std::size_t>(u)];
      const int v0 = std::max(0, r - 90), v1 = std::min(H - 1, r + 90);
      for (int v = v0; v <= v1; ++v) {
        double m = 0;
        for (int du = -4; du <= 4; ++du) m += img.at(u + du, v);
        colavg[static_cast<std::size_t>(v)] = m / 9.0;
      }
      for (int v = v0 + 2; v <= v1 - 2; ++v) {
        double m = 0;
        for (int dv = -2; dv <= 2; ++dv) m += colavg[static_cast<std::size_t>(v + dv)];
        sm[static_cast<std::size_t>(v)] = m / 5.0;
      }
      const double pk = std::max(peak[static_cast<std::size_t>(u)], smooth_peak[static_cast<std::size_t>(u)]);
      const double half = hw20[static_cast<std::size_t>(u)] > 0 ? hw20[static_cast<std::size_t>(u)] : 6.0;
      const int excl = std::max(4, static_cast<int>(std::ceil(half)) + 2);
      double best_rel = 0, best_d = 0;
      for (int dir : {-1, +1}) {
        double valley = 1e9;
        double top = -1;
        int top_k = -1;
        double valley_at_top = 1e9;
        for (int k = excl; k <= 80; ++k) {
          const int v = r + dir * k;
          if (v < v0 + 3 || v > v1 - 3) break;
          const double x = sm[static_cast<std::size_t>(v)];
          if (k < excl + 1) {
            valley = std::min(valley, x);
            continue;
          }
          const double before = sm[static_cast<std::size_t>(v - 1)], after = sm[static_cast<std::size_t>(v + 1)];
          if (x > top && x >= before && x >= after) {
            top = x;
            top_k = k;
            valley_at_top = valley;
          }
          valley = std::min(valley, x);
        }
        if (top_k < 0) continue;
        const double height = top - bg;
        const double r_rel = height / std::max(pk - bg, 1.0);
        // A separate ridge: it rises clearly out of the valley between it and the main line.
        if (height >= 8 && r_rel <= 0.8 && top - valley_at_top >= std::max(4.0, 0.3 * height) &&
            r_rel > best_rel) {
          best_rel = r_rel;
          best_d = top_k;
        }
      }
      if (best_rel > 0) {
        rel.push_back(best_rel);
        dist.push_back(best_d);
      }
    }
    st.ghost_share = static_cast<double>(rel.size()) / st.columns;
    if (st.ghost_share >= 0.05) {
      st.ghost_relative = quantile(rel, 0.5);
      st.ghost_distance_px = quantile(dist, 0.5);
    }
  }
  return st;
}

}  // namespace seamtrack::test
