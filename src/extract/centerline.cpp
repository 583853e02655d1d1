// Laser stripe centre line (see include/seamtrack/extract/centerline.hpp and
// docs/extraction-centerline.md).
//
// One pipeline for both modes; only the rows searched differ:
//   0. screen the frame for garbage rows (noise / torn transfers) and all-white frames;
//   1. search rows: cold = the whole frame; tracking = +-band_half_px around the previous line;
//   2. coarse: per column group (kGroup columns summed), a thin-line ridge response
//      R(y) = P(y) - (P(y - d) + P(y + d)) / 2, d ~ 2.5 FWHM (broad glare and gradients give
//      none; an edge gives one, which the fine stage's contrast check then refuses),
//      and the kCandidates strongest ridges per group;
//   3. dynamic programming across the groups: the chain of candidates with the greatest total
//      (capped) response, with a smoothness penalty and allowed gaps -> the stripe's path;
//   4. fine, per column, in a window around the path: peak, local (linear) background,
//      width (FWHM along the column), gray barycentre (RTTW eq. 12) or Steger (2D Hessian);
//   5. prior model (tracking, RTTW eq. 16): distance gate per column;
//   6. runs / jumping points / pieces (RTTW eq. 13, Fig. 11); detours (shifted stretches);
//   7. prior model: angle gate per segment.
#include "seamtrack/extract/centerline.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

namespace seamtrack::extract {

namespace {

constexpr int kGroup = 4;                 // columns summed per group of the coarse search
constexpr int kCandidates = 6;            // candidate ridges kept per group
constexpr int kTile = 16;                 // column groups per tile of the coarse search (64 columns)

inline std::size_t z(int i) { return static_cast<std::size_t>(i); }
inline int iround(float x) { return static_cast<int>(std::lround(x)); }
inline int ifloor(float x) { return static_cast<int>(std::floor(x)); }
inline int iceil(float x) { return static_cast<int>(std::ceil(x)); }

// Dynamic programming (coarse path) constants. Rewards are per group, 0..1.
constexpr float kDpTolPx = 3.0f;          // |dv| always free between neighbouring groups
constexpr float kDpSlope = 1.2f;          // free slope between neighbouring groups (50 deg)
constexpr float kDpGapSlope = 0.7f;       // free slope across skipped groups
constexpr float kDpJump = 8.0f;           // a discontinuity costs this (8 groups: a long streak)
constexpr float kDpJumpPerPx = 0.02f;     // ... plus this per px beyond the free |dv|
constexpr float kDpGapCost = 0.15f;       // per skipped group
constexpr int kMaxChains = 8;             // chains of the path (the best one, then left / right of it)
constexpr float kBaryFraction = 0.3f;     // barycentre: pixels above bg + this * (peak - bg)
constexpr int kPeakSearchPx = 4;          // fine peak searched this far from the path
constexpr int kMaxDropout = 2;            // a run tolerates this many missing columns
constexpr int kDetourGapPx = 32;          // a detour's ends: neighbours at most this far away
constexpr float kMinJumpPx = 6.0f;        // a step this big can be a jump's end (overlap rule)
constexpr int kExtrapolatePx = 200;       // the prior line extrapolated this far beyond its ends
constexpr int kPriorKnownPx = 8;          // the distance gate where the prior has a point this close
constexpr int kReturnReach = 16;          // a detour's line sought this far beyond its other end
constexpr int kWidthBlock = 32;           // stripe width medians per this many columns
constexpr float kWidthFactor = 1.5f;      // wider than factor * median + kWidthAddPx: too wide
constexpr float kWidthAddPx = 1.5f;       //   (two stripes merged at a jump, spatter on the stripe)
constexpr int kMaxFacePx = 12;            // a steep face (wider columns allowed) spans at most this many
constexpr float kMaxSlope = 4;            //   columns and is at most this steep
constexpr float kValleyFraction = 0.3f;   // two ridges: a valley this deep (of the contrast)
constexpr float kEndContrast = 0.7f;      // a run's ends: trimmed below this of its contrast

inline float dp_allowed(int groups_apart) {
  return kDpTolPx + kDpSlope * static_cast<float>(kGroup) +
         kDpGapSlope * static_cast<float>((groups_apart - 1) * kGroup);
}

// Least-squares slope dv/du of the ok points of `line` in columns [u0, u1] (with `also`: only
// columns ok in both); false if fewer than min_n points.
bool ls_slope(const CenterLine& line, int u0, int u1, int min_n, double& slope, const CenterLine* also = nullptr) {
  double n = 0, su = 0, sv = 0, suu = 0, suv = 0;
  for (int u = std::max(0, u0); u <= std::min(line.width - 1, u1); ++u) {
    if (!line.ok(u) || (also != nullptr && !also->ok(u))) continue;
    const double du = u - u0, dv = static_cast<double>(line.v[z(u)]);
    n += 1;
    su += du;
    sv += dv;
    suu += du * du;
    suv += du * dv;
  }
  if (n < min_n) return false;
  const double den = n * suu - su * su;
  if (den <= 1e-9) return false;
  slope = (n * suv - su * sv) / den;
  return true;
}

// Least-squares line through the ok points of `line` in columns [u0, u1]: its row at column
// `at` and its slope; false if fewer than min_n points.
bool ls_line_at(const CenterLine& line, int u0, int u1, int min_n, int at, float& v_at, float& slope) {
  double n = 0, su = 0, sv = 0, suu = 0, suv = 0;
  for (int u = std::max(0, u0); u <= std::min(line.width - 1, u1); ++u) {
    if (!line.ok(u)) continue;
    const double du = u - at, dv = static_cast<double>(line.v[z(u)]);
    n += 1;
    su += du;
    sv += dv;
    suu += du * du;
    suv += du * dv;
  }
  if (n < min_n) return false;
  const double den = n * suu - su * su;
  if (den <= 1e-9) return false;
  const double b = (n * suv - su * sv) / den;
  slope = static_cast<float>(b);
  v_at = static_cast<float>((sv - b * su) / n);
  return true;
}

}  // namespace

// ---------------------------------------------------------------------------------------
// CenterLine

void CenterLine::allocate(int w) {
  width = std::max(0, w);
  v.assign(z(width), 0.0f);
  peak.assign(z(width), 0.0f);
  stripe_width.assign(z(width), 0.0f);
  state.assign(z(width), ColumnState::none);
  clear();
}

void CenterLine::clear() {
  std::fill(v.begin(), v.end(), 0.0f);
  std::fill(peak.begin(), peak.end(), 0.0f);
  std::fill(stripe_width.begin(), stripe_width.end(), 0.0f);
  std::fill(state.begin(), state.end(), ColumnState::none);
  valid_count = 0;
  u_min = 0;
  u_max = -1;
  roi_v0 = 0;
  roi_v1 = 0;
  from_prior = false;
  image = GrayView{};
}

// ---------------------------------------------------------------------------------------
// Construction

CenterLineExtractor::CenterLineExtractor(int width, int height, const CenterLineParams& params)
    : p_(params), w_(std::max(1, width)), h_(std::max(1, height)) {
  ng_ = std::max(1, w_ / kGroup);
  grp_lo_.assign(z(ng_), 0);
  grp_hi_.assign(z(ng_), -1);
  cand_n_.assign(z(ng_), 0);
  cand_v_.assign(z(ng_ * kCandidates), 0.0f);
  cand_r_.assign(z(ng_ * kCandidates), 0.0f);
  dp_score_.assign(z(ng_ * kCandidates), 0.0f);
  dp_back_.assign(z(ng_ * kCandidates), -1);
  path_v_.assign(z(ng_), -1.0f);
  col_lo_.assign(z(w_), 0);
  col_hi_.assign(z(w_), -1);
  col_c_.assign(z(w_), -1.0f);
  col_pv_.assign(z(w_), 0.0f);
  prior_cnt_.assign(z(w_ + 1), 0);
  col_contrast_.assign(z(w_), 0.0f);
  block_w_.assign(z(kWidthBlock), 0.0f);
  block_med_.assign(z(w_ / kWidthBlock + 1), 0.0f);
  wide_.assign(z(w_), 0);
  limit_.assign(z(w_), 0.0f);
  tile_p_.assign(z(h_ * kTile), 0);
  tile_r_.assign(z(h_ * kTile), 0);
  column_.assign(z(h_ + 2), 0.0f);
  column_max_.assign(z(h_ + 2), 0.0f);
  run_u0_.assign(z(w_ + 1), 0);
  run_u1_.assign(z(w_ + 1), 0);
  run_keep_.assign(z(w_ + 1), 0);
  // Steger kernels, sized for the largest sigma (8 px, radius 24 + 1); extract() fills them
  // for the current parameters (set_params() may change them) without allocating.
  k0_.assign(25 * 2 + 1, 0.0f);
  k1_.assign(25 * 2 + 1, 0.0f);
  k2_.assign(25 * 2 + 1, 0.0f);
}

// ---------------------------------------------------------------------------------------
// 0. Corrupt-frame screen: rows of garbage (uniform noise) have a huge mean |I(u+1) - I(u)|;
//    a laser image (dark background, smooth glare, a near-horizontal stripe) has a small one.
//    Samples three 64-px stretches of every row in [0, y_end).

bool CenterLineExtractor::screen_frame(const GrayView& img, int y_end, int& y_cut, bool& all_bad) {
  y_cut = img.height;
  all_bad = false;
  y_end = std::clamp(y_end, 0, img.height);
  const int len = std::min(64, img.width - 1);
  if (len < 8 || y_end <= 0) return false;
  int x0[3];
  for (int i = 0; i < 3; ++i) {
    x0[i] = std::clamp(img.width * (i + 1) / 4 - len / 2, 0, img.width - 1 - len);
  }
  const int thr = static_cast<int>(p_.garbage_row_diff * static_cast<float>(3 * len));
  int bad = 0;
  long saturated = 0;
  int run = 0;
  bool cut = false;
  int scanned = 0;
  for (int y = 0; y < y_end; y += 2) {  // every other row: a tear's garbage band is >= 4 rows
    ++scanned;
    const std::uint8_t* r = img.row(y);
    int s = 0, sat = 0;
    for (int i = 0; i < 3; ++i) {
      const std::uint8_t* q = r + x0[i];
      for (int x = 0; x < len; ++x) {
        s += std::abs(static_cast<int>(q[x + 1]) - static_cast<int>(q[x]));
        sat += q[x] == 255 ? 1 : 0;
      }
    }
    saturated += sat;
    const bool b = s > thr;
    if (b) {
      ++bad;
      if (++run == 2 && !cut) {
        y_cut = std::max(0, y - 5);  // rows above a tear are intact (margin: unsampled rows)
        cut = true;
      }
    } else {
      run = 0;
    }
  }
  const long sampled = static_cast<long>(scanned) * 3 * len;
  if ((scanned >= 8 && 2 * bad >= scanned) || (scanned >= 8 && saturated * 10 >= sampled * 9)) {
    all_bad = true;
  }
  return cut || all_bad;
}

// ---------------------------------------------------------------------------------------
// 1. Search rows.

void CenterLineExtractor::set_band_full(int y_cut) {
  for (int u = 0; u < w_; ++u) {
    col_lo_[z(u)] = 0;
    col_hi_[z(u)] = y_cut - 1;
  }
  for (int c = 0; c < ng_; ++c) {
    grp_lo_[z(c)] = 0;
    grp_hi_[z(c)] = y_cut - 1;
  }
}

void CenterLineExtractor::set_band_from_prior(const CenterLine& prior, int y_cut) {
  // The previous line per column, linearly interpolated across its holes, extrapolated with
  // its end slopes beyond its ends (prior.u_min and prior.u_max are ok columns).
  const int a = prior.u_min, b = prior.u_max;
  // Beyond its ends the line goes on with its slope there (fitted over 40 columns; a steep
  // plate, a fillet's legs) for kExtrapolatePx columns, then level.
  float va = prior.v[z(a)], vb = prior.v[z(b)], sa = 0, sb = 0;
  if (!ls_line_at(prior, a, std::min(b, a + 40), 8, a, va, sa)) sa = 0;
  if (!ls_line_at(prior, std::max(a, b - 40), b, 8, b, vb, sb)) sb = 0;
  sa = std::clamp(sa, -1.5f, 1.5f);
  sb = std::clamp(sb, -1.5f, 1.5f);
  for (int u = 0; u < w_; ++u) {
    const auto uz = z(u);
    const float ea = static_cast<float>(std::max(u - a, -kExtrapolatePx));
    const float eb = static_cast<float>(std::min(u - b, kExtrapolatePx));
    col_pv_[uz] = u < a ? va + sa * ea : u > b ? vb + sb * eb : prior.v[uz];
  }
  int prev = a;
  for (int u = a + 1; u <= b; ++u) {
    if (!prior.ok(u) && u != b) continue;
    if (u - prev > 1) {
      const float v0 = prior.v[z(prev)], v1 = prior.v[z(u)];
      for (int x = prev + 1; x < u; ++x) {
        const float t = static_cast<float>(x - prev) / static_cast<float>(u - prev);
        col_pv_[z(x)] = v0 + t * (v1 - v0);
      }
    }
    prev = u;
  }
  const float bh = static_cast<float>(std::max(1, p_.band_half_px));
  for (int u = 0; u < w_; ++u) {
    const float pv = col_pv_[z(u)];
    col_lo_[z(u)] = std::clamp(ifloor(pv - bh), 0, y_cut - 1);
    col_hi_[z(u)] = std::clamp(iceil(pv + bh), -1, y_cut - 1);
    if (pv - bh > static_cast<float>(y_cut - 1) || pv + bh < 0) {
      col_lo_[z(u)] = 0;
      col_hi_[z(u)] = -1;
    }
  }
  for (int c = 0; c < ng_; ++c) {
    int lo = std::numeric_limits<int>::max(), hi = -1;
    for (int u = c * kGroup; u < c * kGroup + kGroup; ++u) {
      if (col_lo_[z(u)] > col_hi_[z(u)]) continue;
      lo = std::min(lo, col_lo_[z(u)]);
      hi = std::max(hi, col_hi_[z(u)]);
    }
    grp_lo_[z(c)] = hi >= 0 ? lo : 0;
    grp_hi_[z(c)] = hi;
  }
}

// ---------------------------------------------------------------------------------------
// 2. Coarse candidates: ridge response of each column group's summed profile; per group the
//    kCandidates strongest ridges (runs of R > thr, each represented by its maximum).

void CenterLineExtractor::find_candidates(const GrayView& img) {
  const int d = ridge_d_;
  const auto thr = static_cast<std::int32_t>(static_cast<float>(kGroup) * std::max(1.0f, p_.min_contrast));
  const int max_run = std::max(8, iceil(2.0f * p_.max_width_px));
  std::fill(cand_n_.begin(), cand_n_.end(), 0);

  for (int t0 = 0; t0 < ng_; t0 += kTile) {
    const int nt = std::min(kTile, ng_ - t0);
    int lo = std::numeric_limits<int>::max(), hi = -1;
    for (int g = 0; g < nt; ++g) {
      const int c = t0 + g;
      if (grp_lo_[z(c)] > grp_hi_[z(c)]) continue;
      lo = std::min(lo, grp_lo_[z(c)]);
      hi = std::max(hi, grp_hi_[z(c)]);
    }
    if (hi < 0) continue;
    // Profile rows [a, b]: the search rows plus d either side, above the corrupt-frame cut.
    const int a = std::max(0, lo - d);
    const int b = std::min(y_limit_ - 1, hi + d);
    // Pass A: group sums.
    for (int y = a; y <= b; ++y) {
      const std::uint8_t* r = img.row(y) + t0 * kGroup;
      std::int32_t* P = tile_p_.data() + z((y - a) * kTile);
      for (int g = 0; g < nt; ++g) {
        const std::uint8_t* q = r + g * kGroup;
        P[g] = static_cast<std::int32_t>(q[0]) + q[1] + q[2] + q[3];
      }
    }
    // Pass B: ridge response.
    for (int y = lo; y <= hi; ++y) {
      const std::int32_t* P = tile_p_.data() + z((y - a) * kTile);
      const std::int32_t* Pu = tile_p_.data() + z((std::max(a, y - d) - a) * kTile);
      const std::int32_t* Pd = tile_p_.data() + z((std::min(b, y + d) - a) * kTile);
      std::int32_t* R = tile_r_.data() + z((y - lo) * kTile);
      for (int g = 0; g < nt; ++g) R[g] = P[g] - ((Pu[g] + Pd[g]) >> 1);
    }
    // Pass C: runs of R > thr per group, row by row (rows with nothing above thr skipped).
    bool inrun[kTile] = {};
    std::int32_t rmax[kTile] = {};
    int rarg[kTile] = {}, rstart[kTile] = {};
    int active = 0;
    auto emit = [&](int g, int len) {
      if (len > max_run) return;
      const int c = t0 + g;
      const float rv = static_cast<float>(rmax[g]);
      float* cv = cand_v_.data() + z(c * kCandidates);
      float* cr = cand_r_.data() + z(c * kCandidates);
      int& n = cand_n_[z(c)];
      int k;
      if (n < kCandidates) {
        k = n++;
      } else if (rv > cr[kCandidates - 1]) {
        k = kCandidates - 1;
      } else {
        return;
      }
      while (k > 0 && cr[k - 1] < rv) {
        cr[k] = cr[k - 1];
        cv[k] = cv[k - 1];
        --k;
      }
      cr[k] = rv;
      cv[k] = static_cast<float>(rarg[g]);
    };
    for (int y = lo; y <= hi; ++y) {
      const std::int32_t* R = tile_r_.data() + z((y - lo) * kTile);
      if (active == 0) {
        std::int32_t m = std::numeric_limits<std::int32_t>::min();
        for (int g = 0; g < nt; ++g) m = std::max(m, R[g]);
        if (m <= thr) continue;
      }
      for (int g = 0; g < nt; ++g) {
        const int c = t0 + g;
        const bool inside = y >= grp_lo_[z(c)] && y <= grp_hi_[z(c)];
        const std::int32_t rv = inside ? R[g] : 0;
        if (rv > thr) {
          if (!inrun[g]) {
            inrun[g] = true;
            ++active;
            rstart[g] = y;
            rmax[g] = rv;
            rarg[g] = y;
          } else if (rv > rmax[g]) {
            rmax[g] = rv;
            rarg[g] = y;
          }
        } else if (inrun[g]) {
          inrun[g] = false;
          --active;
          emit(g, y - rstart[g]);
        }
      }
    }
    for (int g = 0; g < nt; ++g) {
      if (inrun[g]) emit(g, hi + 1 - rstart[g]);
    }
  }
}

// ---------------------------------------------------------------------------------------
// 3. Dynamic programming: the chain of candidates (left to right, at most one per group)
//    with the greatest total reward minus smoothness and gap penalties.

// The best chain within groups [g0, g1]; its last node (or -1) and score.
int CenterLineExtractor::best_chain(int g0, int g1, float& score) {
  const float cap = static_cast<float>(kGroup) * std::max(60.0f, 3.0f * p_.min_contrast);
  const int max_gap = std::max(2, (p_.max_hole_px + kGroup - 1) / kGroup);
  float best = 0;
  int best_node = -1;
  for (int c = g0; c <= g1; ++c) {
    const int n = cand_n_[z(c)];
    for (int k = 0; k < n; ++k) {
      const int node = c * kCandidates + k;
      const float v = cand_v_[z(node)];
      const float r = std::min(cand_r_[z(node)], cap) / cap;
      float s = 0;  // start a new chain here
      int bp = -1;
      for (int c2 = c - 1; c2 >= std::max(g0, c - 1 - max_gap); --c2) {
        const int gap = c - c2 - 1;
        const float gap_cost = kDpGapCost * static_cast<float>(gap);
        const float allowed = dp_allowed(c - c2);
        const int n2 = cand_n_[z(c2)];
        for (int k2 = 0; k2 < n2; ++k2) {
          const int node2 = c2 * kCandidates + k2;
          const float dv = std::abs(v - cand_v_[z(node2)]);
          float cost = gap_cost;
          if (dv > allowed) cost += kDpJump + kDpJumpPerPx * (dv - allowed);
          const float cand = dp_score_[z(node2)] - cost;
          if (cand > s) {
            s = cand;
            bp = node2;
          }
        }
      }
      dp_score_[z(node)] = s + r;
      dp_back_[z(node)] = bp;
      if (s + r > best) {
        best = s + r;
        best_node = node;
      }
    }
  }
  score = best;
  return best_node;
}

// The best chain over all groups, then (the stripe may be interrupted by more than a hole:
// glare, a long shadow) the best chains in the groups left and right of it, down to chains
// worth min_piece_px columns of full response, at most kMaxChains in all.
bool CenterLineExtractor::best_path() {
  std::fill(path_v_.begin(), path_v_.end(), -1.0f);
  int range_lo[kMaxChains * 2 + 1], range_hi[kMaxChains * 2 + 1];
  int nranges = 0, chains = 0;
  range_lo[nranges] = 0;
  range_hi[nranges++] = ng_ - 1;
  const float min_score = std::max(4.0f, static_cast<float>(p_.min_piece_px) / static_cast<float>(kGroup));
  while (nranges > 0 && chains < kMaxChains) {
    --nranges;
    const int g0 = range_lo[nranges], g1 = range_hi[nranges];
    if (g1 - g0 < 2) continue;
    float score = 0;
    const int last = best_chain(g0, g1, score);
    if (last < 0 || (chains > 0 && score < min_score)) continue;
    int first_g = last / kCandidates;
    for (int node = last; node >= 0; node = dp_back_[z(node)]) {
      first_g = node / kCandidates;
      path_v_[z(first_g)] = cand_v_[z(node)];
    }
    ++chains;
    range_lo[nranges] = g0;
    range_hi[nranges++] = first_g - 1;
    range_lo[nranges] = last / kCandidates + 1;
    range_hi[nranges++] = g1;
  }
  return chains > 0;
}

// The path's row per column: linear between path groups that continue each other; a group's
// own columns take its row across a discontinuity; columns in a gap with a discontinuity are
// not searched.
void CenterLineExtractor::path_to_columns() {
  std::fill(col_c_.begin(), col_c_.end(), -1.0f);
  const float half = 0.5f * static_cast<float>(kGroup - 1);
  int prev = -1;
  for (int c = 0; c < ng_; ++c) {
    const float vc = path_v_[z(c)];
    if (vc < 0) continue;
    for (int u = c * kGroup; u < c * kGroup + kGroup; ++u) col_c_[z(u)] = vc;
    if (prev >= 0) {
      const float vp = path_v_[z(prev)];
      const float ua = static_cast<float>(prev * kGroup) + half;
      const float ub = static_cast<float>(c * kGroup) + half;
      if (std::abs(vc - vp) <= dp_allowed(c - prev)) {
        for (int u = iceil(ua); u <= ifloor(ub); ++u) {
          col_c_[z(u)] = vp + (vc - vp) * (static_cast<float>(u) - ua) / (ub - ua);
        }
      }
    }
    prev = c;
  }
  // Columns beyond the last full group follow it.
  if (prev == ng_ - 1) {
    for (int u = ng_ * kGroup; u < w_; ++u) col_c_[z(u)] = path_v_[z(prev)];
  }
}

// ---------------------------------------------------------------------------------------
// 4. Fine: per column in a window around the path.

void CenterLineExtractor::measure_columns(const GrayView& img, CenterLine& out) {
  // Window: +-(1.5 FWHM + 4) rows around the path (background either side), at most
  // +-(max_width / 2 + 4); a wider cross-section finds no half-maximum crossing: too wide.
  const int L = std::clamp(iceil(1.5f * std::max(1.0f, p_.expected_fwhm_px)) + 4, 8, iceil(0.5f * p_.max_width_px) + 4);
  const bool steger = p_.method == CenterMethod::steger;
  float* col = column_.data();
  float* colmax = column_max_.data();
  for (int u = 0; u < w_; ++u) {
    const auto uz = z(u);
    const float c = col_c_[uz];
    if (c < 0) continue;
    const int ic = iround(c);
    const int y0 = std::max(col_lo_[uz], ic - L);
    const int y1 = std::min(col_hi_[uz], ic + L);
    const int n = y1 - y0 + 1;
    if (n < 5) continue;
    const std::uint8_t* base = img.data + u;
    const long stride = img.stride;
    // The column's profile, smoothed [1 2 1] / 4 across columns (laser speckle).
    const long dl = u > 0 ? -1 : 0, dr = u + 1 < img.width ? 1 : 0;
    for (int i = 0; i < n; ++i) {
      const std::uint8_t* q = base + static_cast<long>(y0 + i) * stride;
      col[i] = 0.25f * static_cast<float>(q[dl] + 2 * q[0] + q[dr]);
    }
    // Peak (3-tap smoothed) near the path; the middle of a saturated plateau.
    const int s0 = std::max(1, ic - kPeakSearchPx - y0), s1 = std::min(n - 2, ic + kPeakSearchPx - y0);
    if (s0 > s1) continue;
    int ip = s0;
    float best = -1;
    for (int i = s0; i <= s1; ++i) {
      const float s = col[i - 1] + 2 * col[i] + col[i + 1];
      if (s > best) {
        best = s;
        ip = i;
      }
    }
    {
      int j = ip;
      while (j + 1 <= n - 2 && col[j - 1] + 2 * col[j] + col[j + 1] == col[j] + 2 * col[j + 1] + col[j + 2]) ++j;
      ip = (ip + j) / 2;
    }
    float pk = col[ip];
    int raw = 0;  // the reported peak: the column's own brightest pixel there (255: saturated)
    for (int i = std::max(0, ip - 2); i <= std::min(n - 1, ip + 2); ++i) {
      pk = std::max(pk, col[i]);
      raw = std::max(raw, static_cast<int>(base[static_cast<long>(y0 + i) * stride]));
    }
    out.peak[uz] = static_cast<float>(raw);
    // Background either side: the minimum nearest the peak.
    int ilo = 0, ihi = n - 1;
    float blo = col[0], bhi = col[n - 1];
    for (int i = 0; i < ip; ++i) {
      if (col[i] <= blo) {
        blo = col[i];
        ilo = i;
      }
    }
    for (int i = n - 1; i > ip; --i) {
      if (col[i] <= bhi) {
        bhi = col[i];
        ihi = i;
      }
    }
    col_contrast_[uz] = pk - std::max(blo, bhi);
    if (pk < p_.min_peak_gray || pk - std::max(blo, bhi) < p_.min_contrast) {
      out.state[uz] = ColumnState::weak;
      continue;
    }
    const float bslope = ihi > ilo ? (bhi - blo) / static_cast<float>(ihi - ilo) : 0.0f;
    auto bg = [&](int i) { return blo + bslope * static_cast<float>(i - ilo); };
    // Width: FWHM above the local background, sub-pixel crossings. A crossing only at the
    // window's edge: wider than the window, too wide.
    float xlo = static_cast<float>(ilo), xhi = static_cast<float>(ihi);
    bool open_end = false;
    for (int i = ip - 1; i >= ilo; --i) {
      const float lv = bg(i) + 0.5f * (pk - bg(i));
      if (col[i] < lv) {
        const float den = col[i + 1] - col[i];
        xlo = static_cast<float>(i) + (den > 0 ? (lv - col[i]) / den : 0.0f);
        open_end = open_end || i == 0;
        break;
      }
    }
    for (int i = ip + 1; i <= ihi; ++i) {
      const float lv = bg(i) + 0.5f * (pk - bg(i));
      if (col[i] < lv) {
        const float den = col[i - 1] - col[i];
        xhi = static_cast<float>(i) - (den > 0 ? (lv - col[i]) / den : 0.0f);
        open_end = open_end || i == n - 1;
        break;
      }
    }
    const float width = open_end ? std::max(xhi - xlo, p_.max_width_px + 1) : xhi - xlo;
    out.stripe_width[uz] = width;
    if (width > p_.max_width_px) {
      out.state[uz] = ColumnState::too_wide;
      continue;
    }
    // Gray barycentre of the cross-section (contiguous, above bg + f * (peak - bg)).
    double sw = 0, swi = 0;
    int ia = ip, ib = ip;
    for (int i = ip; i >= ilo; --i) {
      const float wgt = col[i] - (bg(i) + kBaryFraction * (pk - bg(i)));
      if (wgt <= 0) break;
      sw += static_cast<double>(wgt);
      swi += static_cast<double>(wgt) * i;
      ia = i;
    }
    for (int i = ip + 1; i <= ihi; ++i) {
      const float wgt = col[i] - (bg(i) + kBaryFraction * (pk - bg(i)));
      if (wgt <= 0) break;
      sw += static_cast<double>(wgt);
      swi += static_cast<double>(wgt) * i;
      ib = i;
    }
    if (sw <= 0) {
      out.state[uz] = ColumnState::weak;
      continue;
    }
    // Two ridges in one cross-section (a shifted stretch overlapping the line, spatter or a
    // reflection touching it): a valley deeper than kValleyFraction of the contrast between
    // two maxima (3-tap smoothed profile).
    if (ib - ia >= 4) {
      float* smax = colmax;
      float m = -1;
      for (int i = ib; i >= ia; --i) {
        m = std::max(m, col[i - 1] + 2 * col[i] + col[i + 1]);
        smax[i] = m;
      }
      float lm = -1, depth = 0;
      for (int i = ia; i <= ib; ++i) {
        const float s = col[i - 1] + 2 * col[i] + col[i + 1];
        lm = std::max(lm, s);
        depth = std::max(depth, std::min(lm, smax[i]) - s);
      }
      if (depth > 4.0f * kValleyFraction * (pk - std::max(blo, bhi))) {
        out.state[uz] = ColumnState::ambiguous;
        continue;
      }
    }
    float v = static_cast<float>(y0) + static_cast<float>(swi / sw);
    if (steger) {
      float vs = v;
      if (steger_refine(img, u, vs) && std::abs(vs - v) < 2.0f) v = vs;
    }
    out.v[uz] = v;
    out.state[uz] = ColumnState::ok;
  }
}

// Steger: derivatives of the Gaussian-smoothed image at pixel (u, pv) (separable kernels),
// the Hessian's eigenvector of the most negative eigenvalue is the line normal n, the ridge
// lies at t = -(n . grad) / lambda along n; its row in column u is pv + t / n_v.
bool CenterLineExtractor::steger_refine(const GrayView& img, int u, float& v) const {
  const int r = kernel_r_;
  int pv = iround(v);
  const float* k0 = k0_.data() + (25 - r);
  const float* k1 = k1_.data() + (25 - r);
  const float* k2 = k2_.data() + (25 - r);
  const bool interior = u - r >= 0 && u + r < img.width;
  for (int iter = 0; iter < 3; ++iter) {
    if (pv - r < 0 || pv + r >= img.height) return false;
    float g_v = 0, g_vv = 0, g_u = 0, g_uv = 0, g_uu = 0;
    for (int dy = 0; dy <= 2 * r; ++dy) {
      const std::uint8_t* row = img.row(pv - r + dy);
      float h0 = 0, h1 = 0, h2 = 0;
      if (interior) {
        const std::uint8_t* q = row + (u - r);
        for (int dx = 0; dx <= 2 * r; ++dx) {
          const float p = q[dx];
          h0 += k0[dx] * p;
          h1 += k1[dx] * p;
          h2 += k2[dx] * p;
        }
      } else {
        for (int dx = 0; dx <= 2 * r; ++dx) {
          const float p = row[std::clamp(u - r + dx, 0, img.width - 1)];
          h0 += k0[dx] * p;
          h1 += k1[dx] * p;
          h2 += k2[dx] * p;
        }
      }
      g_v += k1[dy] * h0;
      g_vv += k2[dy] * h0;
      g_u += k0[dy] * h1;
      g_uv += k1[dy] * h1;
      g_uu += k0[dy] * h2;
    }
    const float tr = 0.5f * (g_uu + g_vv);
    const float disc = std::sqrt(0.25f * (g_uu - g_vv) * (g_uu - g_vv) + g_uv * g_uv);
    const float lam = tr - disc;
    if (!(lam < 0)) return false;
    // Eigenvector of lam: (g_uv, lam - g_uu) or (lam - g_vv, g_uv), the better conditioned.
    float nx = g_uv, ny = lam - g_uu;
    const float mx = lam - g_vv, my = g_uv;
    if (mx * mx + my * my > nx * nx + ny * ny) {
      nx = mx;
      ny = my;
    }
    const float nn = std::sqrt(nx * nx + ny * ny);
    if (!(nn > 0)) return false;
    nx /= nn;
    ny /= nn;
    if (ny < 0) {
      nx = -nx;
      ny = -ny;
    }
    if (ny < 0.3f) return false;  // steeper than ~72 deg: not a column-wise stripe
    const float t = -(nx * g_u + ny * g_v) / lam;
    const float dv = t / ny;
    if (std::abs(dv) <= 0.6f) {
      v = static_cast<float>(pv) + dv;
      return true;
    }
    pv += std::clamp(iround(dv), -2, 2);
  }
  return false;
}

// ---------------------------------------------------------------------------------------
// 5.-7. Prior model and run filter.

// A column much wider than the stripe around it: two stripes merged (the ends of a shifted
// stretch), spatter on the stripe. Reference: the median width per block of columns.
void CenterLineExtractor::relative_width_gate(CenterLine& out) {
  const int nb = (w_ + kWidthBlock - 1) / kWidthBlock;
  int nm = 0;
  for (int b = 0; b < nb; ++b) {
    int n = 0;
    for (int u = b * kWidthBlock; u < std::min(w_, (b + 1) * kWidthBlock); ++u) {
      if (out.ok(u)) block_w_[z(n++)] = out.stripe_width[z(u)];
    }
    float med = -1;
    if (n >= kWidthBlock / 4) {
      std::nth_element(block_w_.begin(), block_w_.begin() + n / 2, block_w_.begin() + n);
      med = block_w_[z(n / 2)];
      ++nm;
    }
    block_med_[z(b)] = med;
  }
  if (nm == 0) return;
  // The median of the block medians, for blocks with too few points.
  int k = 0;
  for (int b = 0; b < nb && k < kWidthBlock; ++b) {
    if (block_med_[z(b)] >= 0) block_w_[z(k++)] = block_med_[z(b)];
  }
  std::nth_element(block_w_.begin(), block_w_.begin() + k / 2, block_w_.begin() + k);
  const float global = block_w_[z(k / 2)];
  for (int u = 0; u < w_; ++u) {
    if (!out.ok(u)) continue;
    const float m = block_med_[z(u / kWidthBlock)];
    const float ref = m >= 0 ? m : global;
    const float limit = kWidthFactor * ref + kWidthAddPx;
    limit_[z(u)] = limit;
    wide_[z(u)] = out.stripe_width[z(u)] > limit ? 1 : 0;
  }
  // A steep stretch of the line (a lap's edge face, a butt gap's wall, a bevel seen at a
  // steep angle) crosses each column over about fwhm * sqrt(1 + slope^2) rows: a stretch of
  // wide columns between two normal points that step from one level to the other is allowed
  // that much, the slope being the chord between those points (the wide columns' own centres
  // are too uncertain to measure it).
  int u = 0;
  while (u < w_) {
    if (!out.ok(u) || wide_[z(u)] == 0) {
      ++u;
      continue;
    }
    int e = u;  // the stretch [u, e) of wide (or unmeasured) columns
    while (e < w_ && (!out.ok(e) || wide_[z(e)] != 0) && e - u <= kMaxFacePx) ++e;
    const int before = u - 1, after = e;
    float slope = -1;
    if (before >= 0 && after < w_ && out.ok(before) && out.ok(after) && wide_[z(before)] == 0 &&
        wide_[z(after)] == 0 && e - u <= kMaxFacePx) {
      slope = std::min(kMaxSlope, std::abs(out.v[z(after)] - out.v[z(before)]) / static_cast<float>(after - before));
    }
    for (int c = u; c < e; ++c) {
      if (!out.ok(c) || wide_[z(c)] == 0) continue;
      if (slope < 0 || out.stripe_width[z(c)] > limit_[z(c)] * std::sqrt(1 + slope * slope) + kWidthAddPx) {
        out.state[z(c)] = ColumnState::too_wide;
      }
    }
    u = e;
  }
}

// Where the previous line has a point within kPriorKnownPx columns: points farther than
// prior_distance_px from it are refused. In its holes (interpolated: a V's bottom may be far
// off the chord) and beyond its ends only the band applies.
void CenterLineExtractor::prior_distance_gate(const CenterLine& prior, CenterLine& out) {
  int* cnt = prior_cnt_.data();  // prefix counts of the prior's ok columns
  cnt[0] = 0;
  for (int u = 0; u < w_; ++u) cnt[u + 1] = cnt[u] + (prior.ok(u) ? 1 : 0);
  const float dmax = p_.prior_distance_px;
  for (int u = 0; u < w_; ++u) {
    if (!out.ok(u)) continue;
    const int a = std::max(0, u - kPriorKnownPx), b = std::min(w_, u + kPriorKnownPx + 1);
    if (cnt[b] - cnt[a] == 0) continue;
    if (std::abs(out.v[z(u)] - col_pv_[z(u)]) > dmax) out.state[z(u)] = ColumnState::prior;
  }
}

// At a step between a run ending at (ua, va) with slope sa and one starting at (ub, vb) with
// slope sb: do both lines, extrapolated, show in the same columns (two separate ridges, each
// with at least half the contrast)? Then the step is where a shifted stretch overlaps the
// line (a jump), not a real step of the surface (where one ends as the other begins).
bool CenterLineExtractor::overlapping_step(const GrayView& img, int ua, float va, float sa, int ub, float vb,
                                           float sb, float contrast) const {
  int both = 0;
  for (int u = std::max(0, ub - 8); u <= std::min(w_ - 1, ua + 8); ++u) {
    const float ya = va + sa * static_cast<float>(u - ua), yb = vb + sb * static_cast<float>(u - ub);
    if (std::abs(ya - yb) < 6.0f) return false;
    const int lo = std::max(0, ifloor(std::min(ya, yb)) - 12), hi = std::min(img.height - 1, iceil(std::max(ya, yb)) + 12);
    if (hi - lo < 8) continue;
    int bg = 255;
    for (int y = lo; y <= hi; ++y) bg = std::min(bg, static_cast<int>(img.at(u, y)));
    auto ridge = [&](float y) {
      int m = 0;
      const int c = iround(y);
      for (int k = std::max(0, c - 1); k <= std::min(img.height - 1, c + 1); ++k) m = std::max(m, static_cast<int>(img.at(u, k)));
      return static_cast<float>(m - bg);
    };
    const float ra = ridge(ya), rb = ridge(yb), rm = ridge(0.5f * (ya + yb));
    if (ra >= 0.5f * contrast && rb >= 0.5f * contrast && rm <= std::min(ra, rb) - 0.25f * contrast) ++both;
  }
  return both >= 3;
}

// Does the line through (ua, va) with the given slope show in columns [u0, u1]: a ridge of
// at least half min_contrast within 3 px of its row (against the brighter of the darkest
// pixels 4..8 px above and below) in at least 60 % of them?
bool CenterLineExtractor::line_continues(const GrayView& img, int ua, float va, float slope, int u0, int u1) const {
  u0 = std::max(0, u0);
  u1 = std::min(img.width - 1, u1);
  if (u1 < u0) return false;
  const int need = std::max(1, (u1 - u0 + 1) * 3 / 5);
  const int min_c = std::max(6, iround(0.5f * p_.min_contrast));
  int n = 0;
  for (int u = u0; u <= u1; ++u) {
    const int yc = iround(va + slope * static_cast<float>(u - ua));
    int best = -255;
    for (int y = yc - 3; y <= yc + 3; ++y) {  // the extrapolation's uncertainty
      if (y - 8 < 0 || y + 8 >= img.height) continue;
      int m = 0, lo = 255, hi = 255;
      for (int k = -1; k <= 1; ++k) m = std::max(m, static_cast<int>(img.at(u, y + k)));
      for (int k = 4; k <= 8; ++k) {
        lo = std::min(lo, static_cast<int>(img.at(u, y - k)));
        hi = std::min(hi, static_cast<int>(img.at(u, y + k)));
      }
      best = std::max(best, m - std::max(lo, hi));
    }
    n += best >= min_c ? 1 : 0;
  }
  return n >= need;
}

void CenterLineExtractor::filter_runs(const GrayView& img, CenterLine& out) {
  const float step = std::max(0.5f, p_.max_step_px);
  // Runs: consecutive ok columns (up to kMaxDropout missing) with |dv| <= max_step * du
  // (RTTW eq. 13 between neighbours; across a dropout at most max_step + 1 px per missing
  // column).
  // A double-ridge (ambiguous) column between two points breaks the run.
  int nr = 0, prev = -1;
  bool amb = false;
  for (int u = 0; u < w_; ++u) {
    if (!out.ok(u)) {
      amb = amb || out.state[z(u)] == ColumnState::ambiguous;
      continue;
    }
    const float du = static_cast<float>(u - prev);
    const bool cont = prev >= 0 && u - prev <= 1 + kMaxDropout && !amb &&
                      std::abs(out.v[z(u)] - out.v[z(prev)]) <= std::min(step * du, step + (du - 1.0f));
    amb = false;
    if (!cont) {
      run_u0_[z(nr)] = u;
      ++nr;
    }
    run_u1_[z(nr - 1)] = u;
    prev = u;
  }
  if (nr == 0) return;
  // Trim each run's ends below kEndContrast of the contrast just inside them (the blurred
  // end of a stripe, a hole's edges).
  for (int i = 0; i < nr; ++i) {
    int& u0 = run_u0_[z(i)];
    int& u1 = run_u1_[z(i)];
    float ref0 = 0, ref1 = 0;
    for (int u = u0 + 4; u <= std::min(u1, u0 + 16); ++u) ref0 = std::max(ref0, out.ok(u) ? col_contrast_[z(u)] : 0.0f);
    for (int u = u1 - 4; u >= std::max(u0, u1 - 16); --u) ref1 = std::max(ref1, out.ok(u) ? col_contrast_[z(u)] : 0.0f);
    while (u0 < u1 && (!out.ok(u0) || col_contrast_[z(u0)] < kEndContrast * ref0)) {
      if (out.ok(u0)) out.state[z(u0)] = ColumnState::weak;
      ++u0;
    }
    while (u1 > u0 && (!out.ok(u1) || col_contrast_[z(u1)] < kEndContrast * ref1)) {
      if (out.ok(u1)) out.state[z(u1)] = ColumnState::weak;
      --u1;
    }
  }
  auto len = [&](int i) { return run_u1_[z(i)] - run_u0_[z(i)] + 1; };
  auto mark = [&](int i, ColumnState s) {
    for (int u = run_u0_[z(i)]; u <= run_u1_[z(i)]; ++u) {
      if (out.ok(u)) out.state[z(u)] = s;
    }
  };
  // Short runs: a jump (RTTW eq. 13) when the run starts or ends with a step from an
  // adjacent point, else an isolated short run.
  for (int i = 0; i < nr; ++i) {
    run_keep_[z(i)] = len(i) >= p_.min_run_px ? 1 : 0;
    if (run_keep_[z(i)]) continue;
    const bool adj_l = i > 0 && run_u0_[z(i)] - run_u1_[z(i - 1)] <= 1 + kMaxDropout;
    const bool adj_r = i + 1 < nr && run_u0_[z(i + 1)] - run_u1_[z(i)] <= 1 + kMaxDropout;
    mark(i, adj_l || adj_r ? ColumnState::jump : ColumnState::short_run);
  }
  // Compact to the surviving runs.
  int m = 0;
  for (int i = 0; i < nr; ++i) {
    if (!run_keep_[z(i)]) continue;
    run_u0_[z(m)] = run_u0_[z(i)];
    run_u1_[z(m)] = run_u1_[z(i)];
    ++m;
  }
  nr = m;
  // Detours (a shifted stretch, RTTW Fig. 2b): a run with a step at both ends to close
  // neighbours (the step measured against the line extrapolated across the gap with the
  // local slope), the two steps of opposite sign and nearly cancelling.
  auto end_slope = [&](int i, bool at_end) {
    const int a = at_end ? std::max(run_u0_[z(i)], run_u1_[z(i)] - 10) : run_u0_[z(i)];
    const int b = at_end ? run_u1_[z(i)] : std::min(run_u1_[z(i)], run_u0_[z(i)] + 10);
    double sl = 0;
    return ls_slope(out, a, b, 4, sl) ? static_cast<float>(sl) : 0.0f;
  };
  // Run i's line fitted over up to 20 columns at its start or end, leaving out the 3 at the
  // end when the run is long enough (a streak crossing there, a blob, a blurred end), at u.
  auto end_line = [&](int i, bool at_end, int u, float& v_u) {
    const int u0 = run_u0_[z(i)], u1 = run_u1_[z(i)];
    const int skip = u1 - u0 >= 10 ? 3 : 0;
    const int a = at_end ? std::max(u0, u1 - 20) : u0 + skip;
    const int b = at_end ? u1 - skip : std::min(u1, u0 + 20);
    float s = 0;
    return ls_line_at(out, a, b, 4, u, v_u, s);
  };
  // Runs i-1 and i continue each other smoothly across the hole between them (the line
  // extrapolated with the longer run's end slope, within 2 px + 0.05 px per px of hole; for a
  // hole longer than 12 px also the slopes within 0.15).
  auto smooth_link = [&](int i) {
    const int ua = run_u1_[z(i - 1)], ub = run_u0_[z(i)];
    const int gap = ub - ua;
    if (gap > p_.max_hole_px + 1) return false;
    // Each side's line fitted over up to 20 columns, leaving out the 3 at the break (a
    // streak crossing there, a blob, the blurred end of a hole).
    float va = out.v[z(ua)], vb = out.v[z(ub)], sa = 0, sb = 0;
    const int a0 = run_u0_[z(i - 1)], b1 = run_u1_[z(i)];
    if (!ls_line_at(out, std::max(a0, ua - 20), ua - (ua - a0 >= 10 ? 3 : 0), 4, ua, va, sa)) {
      va = out.v[z(ua)];
      sa = end_slope(i - 1, true);
    }
    if (!ls_line_at(out, ub + (b1 - ub >= 10 ? 3 : 0), std::min(b1, ub + 20), 4, ub, vb, sb)) {
      vb = out.v[z(ub)];
      sb = end_slope(i, false);
    }
    const float sl = len(i - 1) >= len(i) ? sa : sb;
    const float dv = std::abs(vb - (va + sl * static_cast<float>(gap)));
    return dv <= 2.0f + 0.05f * static_cast<float>(gap) && (gap <= 12 || std::abs(sa - sb) <= 0.15f);
  };
  // Columns covered by run i and the runs smoothly joined to it in direction dir.
  auto extent = [&](int i, int dir) {
    int n = len(i);
    for (int k = i; dir < 0 ? k > 0 : k + 1 < nr; k += dir) {
      if (!smooth_link(dir < 0 ? k : k + 1)) break;
      n += len(k + dir);
    }
    return n;
  };
  // A stretch may be split into several runs (spatter on it): runs j-1 and j belong to one
  // stretch when they continue each other (a small jog, less than a jump, across a short gap).
  auto same_stretch = [&](int j) {
    if (smooth_link(j)) return true;
    const int ua = run_u1_[z(j - 1)], ub = run_u0_[z(j)];
    if (ub - ua > kDetourGapPx) return false;
    const float dv = out.v[z(ub)] - (out.v[z(ua)] + end_slope(j - 1, true) * static_cast<float>(ub - ua));
    return std::abs(dv) < 0.5f * kMinJumpPx;
  };
  // Is the stretch of runs [i, j] a detour? pass 0: it returns to the line (a step at both
  // ends, of opposite sign and nearly cancelling; or a step at one end and the line of that
  // side continuing, faint, just beyond the other end). pass 1 (single runs): a big step (or
  // no point near: a hole, the line's end) at both ends, at one of them the two stripes
  // overlapping, the run there not itself a detour and the line there longer than this one.
  auto detour = [&](int i, int j, int pass) {
    const int b0 = run_u0_[z(i)], b1 = run_u1_[z(j)];
    const int span = b1 - b0 + 1;
    if (span > p_.max_detour_px) return false;
    const int nl = i > 0 ? len(i - 1) : 0, nrt = j + 1 < nr ? len(j + 1) : 0;
    if (span >= nl + nrt) return false;
    // The steps at both ends, against the nearest measured point beyond (a surviving run or
    // a fragment dropped as a short run: the line may return in pieces) off the stretch's
    // line (else the nearest one on it).
    float sl = 0, sr = 0;
    bool step_l = false, step_r = false;
    const float s0 = end_slope(i, false), s1 = end_slope(j, true);
    int a0 = -1, c0 = -1;
    for (int u = b0 - 1; u >= std::max(0, b0 - kDetourGapPx); --u) {
      if (!out.ok(u) && out.state[z(u)] != ColumnState::short_run) continue;
      const float st_v = out.v[z(b0)] - (out.v[z(u)] + s0 * static_cast<float>(b0 - u));
      const bool st = std::abs(st_v) > 2.0f + 0.15f * static_cast<float>(b0 - u);
      if (a0 < 0 || st) {
        a0 = u;
        sl = st_v;
        step_l = st;
      }
      if (st) break;
    }
    for (int u = b1 + 1; u <= std::min(w_ - 1, b1 + kDetourGapPx); ++u) {
      if (!out.ok(u) && out.state[z(u)] != ColumnState::short_run) continue;
      const float st_v = out.v[z(u)] - (out.v[z(b1)] + s1 * static_cast<float>(u - b1));
      const bool st = std::abs(st_v) > 2.0f + 0.15f * static_cast<float>(u - b1);
      if (c0 < 0 || st) {
        c0 = u;
        sr = st_v;
        step_r = st;
      }
      if (st) break;
    }
    // Where the point is a neighbouring run's end: the step between the two runs' lines
    // (each fitted robustly near its end, the neighbour's may slope differently: a bevel).
    if (step_l && i > 0 && a0 == run_u1_[z(i - 1)] && len(i - 1) >= 8) {
      float vn = 0, vs = 0;
      if (end_line(i - 1, true, b0, vn) && end_line(i, false, b0, vs)) sl = vs - vn;
    }
    if (step_r && j + 1 < nr && c0 == run_u0_[z(j + 1)] && len(j + 1) >= 8) {
      float vn = 0, vs = 0;
      if (end_line(j + 1, false, b1, vn) && end_line(j, true, b1, vs)) sr = vn - vs;
    }
    if (pass == 0) {
      // A step into a run already found a detour belongs to that detour.
      if (i > 0 && !run_keep_[z(i - 1)] && a0 >= run_u0_[z(i - 1)] && a0 <= run_u1_[z(i - 1)]) step_l = false;
      if (step_l && step_r && (sl > 0) != (sr > 0) &&
          std::abs(sl + sr) <= 0.25f * std::max(std::abs(sl), std::abs(sr)) + 1.5f) {
        return true;
      }
      if (step_l && c0 < 0 && i > 0 &&
          line_continues(img, a0, out.v[z(a0)], end_slope(i - 1, true), b1 + 1, b1 + kReturnReach)) {
        return true;
      }
      return step_r && a0 < 0 && j + 1 < nr &&
             line_continues(img, c0, out.v[z(c0)], end_slope(j + 1, false), b0 - kReturnReach, b0 - 1);
    }
    const bool side_l = (step_l && std::abs(sl) >= kMinJumpPx) || a0 < 0;
    const bool side_r = (step_r && std::abs(sr) >= kMinJumpPx) || c0 < 0;
    if (!side_l || !side_r) return false;
    const int self = extent(i, -1) + extent(j, +1) - (b1 - b0 + 1) + span;
    const bool ev_l = step_l && i > 0 && run_u1_[z(i - 1)] == a0 && run_keep_[z(i - 1)] &&
                      extent(i - 1, -1) > self &&
                      overlapping_step(img, a0, out.v[z(a0)], end_slope(i - 1, true), b0, out.v[z(b0)], s0,
                                       col_contrast_[z(std::max(run_u0_[z(i - 1)], a0 - 4))]);
    return ev_l || (step_r && j + 1 < nr && run_u0_[z(j + 1)] == c0 && run_keep_[z(j + 1)] &&
                    extent(j + 1, +1) > self &&
                    overlapping_step(img, b1, out.v[z(b1)], s1, c0, out.v[z(c0)], end_slope(j + 1, false),
                                     col_contrast_[z(std::min(run_u1_[z(j + 1)], c0 + 4))]));
  };
  for (int i = 0; i < nr; ++i) run_keep_[z(i)] = 1;
  for (int i = 0; i < nr; ++i) {  // pass 0: stretches that return (strong evidence)
    for (int j = i; j < nr && (j == i || same_stretch(j)); ++j) {
      if (!detour(i, j, 0)) continue;
      for (int k = i; k <= j; ++k) run_keep_[z(k)] = 0;
      i = j;
      break;
    }
  }
  for (int i = 0; i < nr; ++i) {  // pass 1: single runs with overlap evidence
    if (run_keep_[z(i)] && detour(i, i, 1)) run_keep_[z(i)] = 0;
  }
  m = 0;
  for (int i = 0; i < nr; ++i) {
    if (!run_keep_[z(i)]) {
      mark(i, ColumnState::jump);
      continue;
    }
    run_u0_[z(m)] = run_u0_[z(i)];
    run_u1_[z(m)] = run_u1_[z(i)];
    ++m;
  }
  nr = m;
  // Pieces: runs joined across holes up to max_hole_px. A smooth continuation (smooth_link)
  // joins any runs; a step joins only two runs both at least min_piece_px long. Pieces
  // covering fewer than min_piece_px columns are dropped.
  int p0 = 0, covered = 0;
  for (int i = 0; i <= nr; ++i) {
    bool join = false;
    if (i > 0 && i < nr && run_u0_[z(i)] - run_u1_[z(i - 1)] <= p_.max_hole_px + 1) {
      join = smooth_link(i) || (len(i - 1) >= p_.min_piece_px && len(i) >= p_.min_piece_px);
    }
    if (i > 0 && !join) {
      if (covered < p_.min_piece_px) {
        for (int k = p0; k < i; ++k) mark(k, ColumnState::short_run);
      }
      p0 = i;
      covered = 0;
    }
    if (i < nr) covered += len(i);
  }
}

void CenterLineExtractor::prior_angle_gate(const CenterLine& prior, CenterLine& out) const {
  const int ns = std::max(1, p_.prior_segments);
  const int a = prior.u_min, b = prior.u_max;
  if (b - a < 2 * ns) return;
  const double max_deg = p_.prior_angle_deg;
  for (int s = 0; s < ns; ++s) {
    const int u0 = a + (b - a + 1) * s / ns;
    const int u1 = a + (b - a + 1) * (s + 1) / ns - 1;
    double sp = 0, sc = 0;
    const int min_n = std::max(8, (u1 - u0 + 1) / 8);
    // Both fitted over the columns valid in both (holes in either frame do not bias it).
    if (!ls_slope(prior, u0, u1, min_n, sp, &out)) continue;
    if (!ls_slope(out, u0, u1, min_n, sc, &prior)) continue;
    const double dth = std::abs(std::atan(sc) - std::atan(sp)) * 180.0 / 3.14159265358979323846;
    if (dth <= max_deg) continue;
    for (int u = u0; u <= u1; ++u) {
      if (out.ok(u)) out.state[z(u)] = ColumnState::prior;
    }
  }
}

void CenterLineExtractor::finish(CenterLine& out) const {
  int n = 0, lo = -1, hi = -1;
  for (int u = 0; u < out.width; ++u) {
    if (!out.ok(u)) continue;
    ++n;
    if (lo < 0) lo = u;
    hi = u;
  }
  out.valid_count = n;
  out.u_min = lo < 0 ? 0 : lo;
  out.u_max = hi;
}

// ---------------------------------------------------------------------------------------

int CenterLineExtractor::extract(const GrayView& img, const CenterLine* prior, CenterLine& out) {
  if (out.width != img.width || out.state.size() != z(std::max(0, img.width))) {
    out.allocate(img.width);  // first use only (allocates); afterwards the size matches
  } else {
    out.clear();
  }
  if (img.empty() || img.width > w_ || img.height > h_ || img.stride < img.width || img.width < kGroup) {
    return 0;
  }
  out.image = img;
  // The extractor's buffers are for w_ x h_; a smaller image uses the first columns / rows.
  const int w_full = w_, ng_full = ng_;
  w_ = img.width;
  ng_ = std::max(1, w_ / kGroup);
  struct Restore {
    int& w;
    int& ng;
    int w0, ng0;
    ~Restore() {
      w = w0;
      ng = ng0;
    }
  } restore{w_, ng_, w_full, ng_full};

  const float fwhm = std::max(1.0f, p_.expected_fwhm_px);
  ridge_d_ = std::clamp(iround(2.5f * fwhm), 3, 60);
  {
    const float sigma = std::clamp(p_.steger_sigma_px > 0 ? p_.steger_sigma_px : std::max(1.5f, 0.5f * fwhm), 0.7f, 8.0f);
    kernel_r_ = std::clamp(iceil(3.0f * sigma), 2, 25);
    double s0 = 0, s1 = 0, s2 = 0;
    const double inv = 1.0 / (2.0 * static_cast<double>(sigma) * static_cast<double>(sigma));
    for (int i = -kernel_r_; i <= kernel_r_; ++i) {
      const double x = i;
      const double g = std::exp(-x * x * inv);
      k0_[z(25 + i)] = static_cast<float>(g);
      s0 += g;
    }
    for (int i = -kernel_r_; i <= kernel_r_; ++i) k0_[z(25 + i)] = static_cast<float>(static_cast<double>(k0_[z(25 + i)]) / s0);
    for (int i = -kernel_r_; i <= kernel_r_; ++i) {
      const double x = i, g = static_cast<double>(k0_[z(25 + i)]);
      s1 += x * x * g;
    }
    for (int i = -kernel_r_; i <= kernel_r_; ++i) {
      const double x = i, g = static_cast<double>(k0_[z(25 + i)]);
      k1_[z(25 + i)] = static_cast<float>(x * g / s1);
    }
    // Second derivative: (x^2 - m) g with zero sum, scaled so that x^2 / 2 gives 1.
    double m2 = 0;
    for (int i = -kernel_r_; i <= kernel_r_; ++i) m2 += static_cast<double>(i * i) * static_cast<double>(k0_[z(25 + i)]);
    for (int i = -kernel_r_; i <= kernel_r_; ++i) {
      const double x = i, g = static_cast<double>(k0_[z(25 + i)]);
      const double k = (x * x - m2) * g;
      k2_[z(25 + i)] = static_cast<float>(k);
      s2 += k * x * x * 0.5;
    }
    for (int i = -kernel_r_; i <= kernel_r_; ++i) k2_[z(25 + i)] = static_cast<float>(static_cast<double>(k2_[z(25 + i)]) / s2);
  }

  const bool tracking = prior != nullptr && prior->width == img.width &&
                        prior->state.size() == z(img.width) && prior->valid_count >= std::max(1, p_.min_piece_px) &&
                        prior->u_max >= prior->u_min;
  out.from_prior = tracking;

  // 0. Corrupt-frame screen, over the rows that matter (tracking: down to the band's end).
  int y_end = img.height;
  if (tracking) {
    float vmax = -1;
    for (int u = prior->u_min; u <= prior->u_max; ++u) {
      if (prior->ok(u)) vmax = std::max(vmax, prior->v[z(u)]);
    }
    y_end = std::min(img.height, iceil(vmax + static_cast<float>(p_.band_half_px + ridge_d_)) + 1);
  }
  int y_cut = img.height;
  bool all_bad = false;
  const bool corrupt = screen_frame(img, y_end, y_cut, all_bad);
  if (all_bad || y_cut < 8) {
    std::fill(out.state.begin(), out.state.end(), ColumnState::corrupt);
    out.roi_v0 = 0;
    out.roi_v1 = y_end - 1;
    return 0;
  }

  // 1. Search rows.
  y_limit_ = y_cut;
  if (tracking) {
    set_band_from_prior(*prior, y_cut);
  } else {
    set_band_full(y_cut);
  }
  int r0 = std::numeric_limits<int>::max(), r1 = -1;
  for (int c = 0; c < ng_; ++c) {
    if (grp_lo_[z(c)] > grp_hi_[z(c)]) continue;
    r0 = std::min(r0, grp_lo_[z(c)]);
    r1 = std::max(r1, grp_hi_[z(c)]);
  }
  out.roi_v0 = r1 >= 0 ? r0 : 0;
  out.roi_v1 = r1 >= 0 ? r1 : 0;
  // 2., 3. Coarse candidates and the best path.
  find_candidates(img);
  if (best_path()) {
    path_to_columns();
    // 4. Fine.
    measure_columns(img, out);
    relative_width_gate(out);
    // 5.-7.
    if (tracking) prior_distance_gate(*prior, out);
    filter_runs(img, out);
    if (tracking) prior_angle_gate(*prior, out);
  }
  if (corrupt) {
    // A torn frame: the rows below the cut were not searched; say so for the columns
    // without a point.
    for (int u = 0; u < w_; ++u) {
      if (out.state[z(u)] == ColumnState::none) out.state[z(u)] = ColumnState::corrupt;
    }
  }
  finish(out);
  return out.valid_count;
}

}  // namespace seamtrack::extract
