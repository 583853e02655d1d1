// The butt joint model: the gap between two plate edges (centre line only, and with the frame).
// See include/seamtrack/extract/features.hpp and docs/extraction-features.md.
//
// Image conventions: u is the column (the stripe runs along u), v the row (down); larger v is
// farther from the camera (deeper). "left" / "_l" always means the smaller u (image left).
#include "fit.hpp"

namespace seamtrack::extract {

using namespace detail;

bool FeatureExtractor::butt(int n, JointFeatures& out) {
  const Pts P{su_.data(), sv_.data(), n};
  auto explain_tol = [&](double du) { return D(p_.explain_tol_px) + kBendPerPx * du; };
  const double tol = D(p_.inlier_tol_px);
  const int min_pts = std::max(3, p_.min_points_per_line);
  if (n < 2 * min_pts + 1) {
    out.reason = "too few points";
    return false;
  }
  double* fu = fu_.data();
  double* fv = fv_.data();
  std::uint8_t* m = flag_.data();
  // The top surface: both plates are coplanar, one line.
  const double tol_top = std::max(tol, 2.0);
  Line T;
  if (!fit_where(P, [](int) { return true; }, fu, fv, m, tol_top, T, 2 * kRoughCap) ||
      T.inlier_share() < 0.5) {
    out.reason = "no top surface";
    return false;
  }
  auto on = [&](int i) { return T.dist(P.u[i], P.v[i]) <= tol_top; };
  const double min_depth = std::max(D(p_.butt_min_depth_px), tol);
  const double min_gap = D(p_.butt_min_gap_px), max_gap = D(p_.butt_max_gap_px);
  // A clean dip between the top points ia and ib: a wall stepping down from each edge (steep,
  // monotonic), the rest a flat bottom; returns the number of wall points on each side.
  auto clean_dip = [&](int ia, int ib, int& wl, int& wr, double& gdeep) {
    wl = wr = 0;
    gdeep = 0;
    if (ib - ia - 1 < 2) return false;
    for (int j = ia + 1; j < ib; ++j) gdeep = std::max(gdeep, T.depth(P.u[j], P.v[j]));
    if (gdeep < min_depth) return false;
    auto wall = [&](int from, int step) {
      int c = 0;
      double last = 0;
      for (int j = from; j > ia && j < ib; j += step) {
        const double d = T.depth(P.u[j], P.v[j]);
        const double du = std::abs(P.u[j] - P.u[j - step]);
        if (du > 2 || d <= tol || d >= gdeep - 2 * tol) break;
        if (d - last < 1.5 * du) break;  // walls are steep
        last = d;
        ++c;
      }
      return c;
    };
    wl = wall(ia + 1, 1);
    wr = wall(ib - 1, -1);
    if (wl + wr > ib - ia - 1) return false;
    for (int j = ia + 1 + wl; j < ib - wr; ++j) {
      if (T.depth(P.u[j], P.v[j]) < gdeep - 2 * tol) return false;  // not on the bottom
    }
    return true;
  };
  // Every disturbance of the top line: intervals between consecutive top points with
  // points off the line or a hole. A clean dip of a plausible width is a candidate for the
  // gap; any disturbance at least as wide as the gap could be hides the gap or a second one,
  // so it makes the answer ambiguous (a single frame cannot tell which is the gap).
  const double expect = D(p_.butt_gap_px), etol = D(p_.butt_gap_tolerance_px);
  auto plausible = [&](double cols) {
    return cols >= min_gap && cols <= max_gap && (expect <= 0 || std::abs(cols - expect) <= etol);
  };
  const double hide_cols = expect > 0 ? std::max(1.0, expect - etol) : min_gap;
  int dips = 0, holes = 0, others = 0, ia = -1, ib = -1, ha = -1, hb = -1;
  bool wide = false;
  int prev_on = -1;
  for (int i = 0; i < n; ++i) {
    if (!on(i)) continue;
    if (prev_on >= 0) {
      const double cols = P.u[i] - P.u[prev_on] - 1;
      const int pts = i - prev_on - 1;
      const bool disturbed = cols >= hide_cols;
      if (disturbed) {
        ++others;
        int wl = 0, wr = 0;
        double gd = 0;
        if (pts == 0 && expect > 0 && plausible(cols)) {
          ++holes;
          ha = prev_on;
          hb = i;
        } else if (pts > 0 && clean_dip(prev_on, i, wl, wr, gd)) {
          if (plausible(cols)) {
            ++dips;
            ia = prev_on;
            ib = i;
          } else if (cols > max_gap) {
            wide = true;
          }
        }
      }
    }
    prev_on = i;
  }
  bool hole_gap = false;
  if (dips == 1 && others == 1) {
    // the gap
  } else if (dips >= 1) {
    out.reason = "ambiguous gap";
    return false;
  } else if (holes == 1 && others == 1) {
    // A gap that shows as a hole: only with the expected width, and nothing else disturbed.
    ia = ha;
    ib = hb;
    hole_gap = true;
  } else {
    out.reason = wide ? "gap too wide" : (others > 0 ? "gap not clean" : "no gap found");
    return false;
  }
  // The plates' lines on windows next to the gap.
  const double W = p_.local_fit_px;
  Line L, R;
  if (!fit_window(P, P.u[ia] - W, P.u[ia], true, min_pts, on, fu, fv, m, tol, L) ||
      !fit_window(P, P.u[ib], P.u[ib] + W, false, min_pts, on, fu, fv, m, tol, R)) {
    out.reason = "too few points";
    return false;
  }
  out.lines.set("left", to_fitted(L));
  out.lines.set("right", to_fitted(R));
  const double uc = 0.5 * (P.u[ia] + P.u[ib]);
  if (std::abs(L.v(uc) - R.v(uc)) > D(p_.butt_max_mismatch_px) ||
      angle_deg(L, R) > D(p_.max_outer_angle_deg)) {
    out.reason = "plates not level";
    return false;
  }
  int wl = 0, wr = 0;
  double gdeep = 0;
  if (!hole_gap) clean_dip(ia, ib, wl, wr, gdeep);
  // One plate edge: a wall seen next to it (fitted, or one point taken along the plates'
  // normal), else where the top segment ends and the next point (deep in the gap) begins.
  auto edge_at = [&](bool left_side, Vec2& e) -> bool {
    const Line& plate = left_side ? L : R;
    const int i_on = left_side ? ia : ib;
    const int step = left_side ? 1 : -1;
    const int nw = left_side ? wl : wr;
    const int first = i_on + step;
    if (nw >= 2) {
      const int s0 = left_side ? first : first - (nw - 1);
      Line wall;
      if (ols(P.u + s0, P.v + s0, nullptr, nw, wall) && cross(wall, plate, e, 20 * kDeg) &&
          std::abs(e.x() - P.u[i_on]) <= 2.0) {
        return true;
      }
    }
    if (nw >= 1) {
      const Vec2 q(P.u[first], P.v[first]);
      if (face_foot(plate.uc, plate.a, plate.b, q, e) && std::abs(e.x() - P.u[i_on]) <= 2.0) return true;
      return false;
    }
    if (hole_gap) {
      const double ue = P.u[i_on] + 0.5 * step;
      e = Vec2(ue, plate.v(ue));
      return true;
    }
    const double gap = std::abs(P.u[first] - P.u[i_on]) - 1;
    if (gap > p_.max_edge_gap_px) return false;
    const double ue = 0.5 * (P.u[i_on] + P.u[first]);
    e = Vec2(ue, plate.v(ue));
    return true;
  };
  Vec2 el, er;
  if (!edge_at(true, el) || !edge_at(false, er)) {
    out.reason = "gap edge not seen";
    return false;
  }
  const double width = er.x() - el.x();
  if (width < min_gap - 1 || width > max_gap + 1) {
    out.reason = width > max_gap ? "gap too wide" : "no gap found";
    return false;
  }
  if (L.rms > D(p_.max_line_rms_px) || R.rms > D(p_.max_line_rms_px)) {
    out.reason = "residual too large";
    return false;
  }
  const double near_px = D(p_.edge_zone_px);
  if (coverage(P, el.x() - near_px, el.x()) < 0.6 || coverage(P, er.x(), er.x() + near_px) < 0.6) {
    out.reason = "gap edge not seen";
    return false;
  }
  Vec2 p0;
  if (!midpoint(el, er, p0)) {
    out.reason = "outside the sensor's view";
    return false;
  }
  auto explained_at = [&](int i) {
    if (i > ia && i < ib) return true;
    const Line& l = P.u[i] <= p0.x() ? L : R;
    return l.dist(P.u[i], P.v[i]) <= explain_tol(std::max({0.0, el.x() - P.u[i], P.u[i] - er.x()}));
  };
  return butt_result(P, L, R, el, er, p0, width, W, min_pts, p_, explained_at, hole_gap ? 0.6 : 1.0, out);
}

// butt, with the frame: the gap is where the top line breaks; its edges come from the image.
// Seen from anywhere but right above the gap, one wall faces the camera (a steep ridge going
// down from that plate's edge) and the other plate's stripe simply ends at its edge (its wall
// faces away); from right above, both walls show. A break without any wall going down is a
// hole in the stripe, not the gap: refused.
bool FeatureExtractor::butt_image(int n, JointFeatures& out) {
  const Pts P{su_.data(), sv_.data(), n};
  auto explain_tol = [&](double du) { return D(p_.explain_tol_px) + kBendPerPx * du; };
  const double tol = D(p_.inlier_tol_px);
  const int min_pts = std::max(3, p_.min_points_per_line);
  if (n < 2 * min_pts + 1) {
    out.reason = "too few points";
    return false;
  }
  double* fu = fu_.data();
  double* fv = fv_.data();
  std::uint8_t* m = flag_.data();
  const double tol_top = std::max(tol, 2.0);
  Line T;
  if (!fit_where(P, [](int) { return true; }, fu, fv, m, tol_top, T, 2 * kRoughCap) ||
      T.inlier_share() < 0.5) {
    out.reason = "no top surface";
    return false;
  }
  // On the top surface: near its line and as bright as the stripe there (a plate's blurred
  // end and a wall's blurred corner keep a few dimmer centre-line points next to the gap).
  const auto peak_at = [&](int i) { return D(line_->peak[at(static_cast<int>(P.u[i]))]); };
  for (int i = 0; i < n; ++i) fu[i] = peak_at(i);
  std::nth_element(fu, fu + n / 2, fu + n);
  const double min_top_peak = 0.6 * fu[n / 2];
  auto on = [&](int i) { return T.dist(P.u[i], P.v[i]) <= tol_top && peak_at(i) >= min_top_peak; };
  const double min_gap = D(p_.butt_min_gap_px), max_gap = D(p_.butt_max_gap_px);
  // The breaks of the top line at least min_gap columns long: exactly one is the gap.
  int breaks = 0, ia = -1, ib = -1, prev_on = -1;
  for (int i = 0; i < n; ++i) {
    if (!on(i)) continue;
    if (prev_on >= 0 && P.u[i] - P.u[prev_on] - 1 >= min_gap) {
      ++breaks;
      ia = prev_on;
      ib = i;
    }
    prev_on = i;
  }
  if (breaks == 0) {
    out.reason = "no gap found";
    return false;
  }
  if (breaks > 1) {
    out.reason = "ambiguous gap";
    return false;
  }
  if (P.u[ib] - P.u[ia] - 1 > max_gap + 2 * kCornerBlurPx) {
    out.reason = "gap too wide";
    return false;
  }
  // The plates' lines on windows next to the gap, clear of the corners' blur.
  const double W = p_.local_fit_px, cb = kCornerBlurPx;
  Line L, R;
  if (!fit_window(P, P.u[ia] - cb - W, P.u[ia] - cb, true, min_pts, on, fu, fv, m, tol, L) ||
      !fit_window(P, P.u[ib] + cb, P.u[ib] + cb + W, false, min_pts, on, fu, fv, m, tol, R)) {
    out.reason = "too few points";
    return false;
  }
  out.lines.set("left", to_fitted(L));
  out.lines.set("right", to_fitted(R));
  const double uc = 0.5 * (P.u[ia] + P.u[ib]);
  if (std::abs(L.v(uc) - R.v(uc)) > D(p_.butt_max_mismatch_px) ||
      angle_deg(L, R) > D(p_.max_outer_angle_deg)) {
    out.reason = "plates not level";
    return false;
  }
  if (L.rms > D(p_.max_line_rms_px) || R.rms > D(p_.max_line_rms_px)) {
    out.reason = "residual too large";
    return false;
  }
  const GrayView& g = img_;
  const int a0 = iround_d(P.u[ia]), b0 = iround_d(P.u[ib]);
  const double bg = 0.5 * (local_bg(g, L, a0 - 30, a0 - 10) + local_bg(g, R, b0 + 10, b0 + 30));
  const double ref = std::min(line_peak(g, L, a0 - 30, a0 - 10), line_peak(g, R, b0 + 10, b0 + 30)) - bg;
  if (ref < 20) {
    out.reason = "gap edge not seen";
    return false;
  }
  // The walls: ridges in the rows just below the top surface, each near one plate's end.
  // The rows are taken down from the top while they keep the first row's pattern (the same
  // walls, each moving less than kWallStepPx per row): a shallow gap's bottom (or the far
  // wall's foot) merges with the walls' lower rows, which then end the run. At least
  // kMinWallRows consistent rows are needed; a wall that comes and goes within them is not
  // a gap's wall (spatter, a reflection).
  constexpr int kWallRows = 8, kMinWallRows = 4;
  constexpr double kWallStepPx = 1.5;
  double wu[2][kWallRows], wv[2][kWallRows];
  int wn[2] = {0, 0};
  const double vt = 0.5 * (L.v(uc) + R.v(uc));
  bool seen[2] = {false, false};
  for (int r = 0; r < kWallRows; ++r) {
    const int v = iceil_d(vt + kWallRowMargin) + r;
    double c[4];
    const int nr = row_ridges(g, v, a0 - 6, b0 + 6, bg, 0.5 * ref, 16, c, 4);
    bool consistent = nr >= 0 && nr <= 2;
    double cu[2] = {0, 0};
    bool got[2] = {false, false};
    for (int k = 0; consistent && k < nr; ++k) {
      const int side = std::abs(c[k] - P.u[ia]) <= std::abs(c[k] - P.u[ib]) ? 0 : 1;
      if (got[side]) consistent = false;
      got[side] = true;
      cu[side] = c[k];
    }
    for (int side = 0; consistent && side < 2; ++side) {
      if (r == 0) seen[side] = got[side];
      if (got[side] != seen[side]) {
        consistent = false;  // a wall that comes or goes (and none to compare with: wn may be 0)
      } else if (got[side] && r > 0 && std::abs(cu[side] - wu[side][wn[side] - 1]) > kWallStepPx) {
        consistent = false;
      }
    }
    if (!consistent) {
      if (r >= kMinWallRows) break;
      out.reason = "gap not clean";
      return false;
    }
    for (int side = 0; side < 2; ++side) {
      if (!got[side]) continue;
      wu[side][wn[side]] = cu[side];
      wv[side][wn[side]] = v;
      ++wn[side];
    }
  }
  if (wn[0] == 0 && wn[1] == 0) {
    out.reason = "no wall in the gap";  // a hole in the stripe, not the gap
    return false;
  }
  Vec2 el, er;
  // The walls first: a plate end next to a wall is measured clear of that wall's blur.
  const int order[2] = {wn[0] > 0 ? 0 : 1, wn[0] > 0 ? 1 : 0};
  for (const int side : order) {
    const Line& plate = side == 0 ? L : R;
    Vec2& e = side == 0 ? el : er;
    if (wn[side] > 0) {
      // The wall seen: through its rows' centres along the plates' normal, up to the plate.
      Vec2 mid;
      double s_meas = 0;
      fit_u_of_v(wu[side], wv[side], wn[side], mid, s_meas);
      if (!face_foot(plate.uc, plate.a, plate.b, mid, e) || std::abs(mid.y() - e.y()) < 1) {
        out.reason = "gap edge not seen";
        return false;
      }
      const double s_mod = (mid.x() - e.x()) / (mid.y() - e.y());
      if (std::abs(s_meas - s_mod) > 0.25) {
        out.reason = "gap edge not seen";  // not a wall along the plates' normal
        return false;
      }
    } else {
      // The wall faces away: the plate's stripe ends at the edge.
      double eu = 0, sig = 0;
      const int dir = side == 0 ? -1 : 1;
      const Vec2& other = side == 0 ? er : el;
      const double limit = wn[1 - side] > 0 ? other.x() + dir * kWallClearPx : -dir * 1e9;
      if (!cap_end(g, plate, side == 0 ? P.u[ia] : P.u[ib], dir, bg, limit, eu, sig)) {
        out.reason = "gap edge not seen";
        return false;
      }
      e = Vec2(eu, plate.v(eu));
    }
    if (e.x() < P.u[ia] - 4 || e.x() > P.u[ib] + 4) {
      out.reason = "gap edge not seen";
      return false;
    }
  }
  const double width = er.x() - el.x();
  const double expect = D(p_.butt_gap_px), etol = D(p_.butt_gap_tolerance_px);
  if (width < min_gap - 1 || width > max_gap + 1 || (expect > 0 && std::abs(width - expect) > etol)) {
    out.reason = width > max_gap ? "gap too wide" : "no gap found";
    return false;
  }
  const double near_px = D(p_.edge_zone_px);
  if (coverage(P, el.x() - near_px, el.x()) < 0.6 || coverage(P, er.x(), er.x() + near_px) < 0.6) {
    out.reason = "gap edge not seen";
    return false;
  }
  Vec2 p0;
  if (!midpoint(el, er, p0)) {
    out.reason = "outside the sensor's view";
    return false;
  }
  auto explained_at = [&](int i) {
    if (i > ia && i < ib) return true;
    if (P.u[i] > el.x() - cb && P.u[i] < er.x() + cb && T.dist(P.u[i], P.v[i]) <= tol_top) return true;
    const Line& l = P.u[i] <= p0.x() ? L : R;
    return l.dist(P.u[i], P.v[i]) <= explain_tol(std::max({0.0, el.x() - P.u[i], P.u[i] - er.x()}));
  };
  return butt_result(P, L, R, el, er, p0, width, W, min_pts, p_, explained_at,
                     wn[0] > 0 && wn[1] > 0 ? 1.0 : 0.9, out);
}

// ---------------------------------------------------------------------------------------
// butt, searched: when the gap model above finds no single clean gap (real stripes: speckle
// breaks, chamfered or rounded edges, one plate higher than the other), every place is a
// candidate for ONE feature between two level plates: a dip (the gap, or chamfered edges,
// seen as points deeper than both plates) or a hi-lo step (the plates misaligned by
// butt_min_step_px .. butt_max_hilo_px, no gap). The plates are least-squares lines on
// windows either side (prefix moments, O(1) each), the feature at four half-widths; each
// candidate is scored (depth or step against the noise, the plates' straightness and level),
// and the best is the answer when it beats the runner-up elsewhere by min_score_margin.
// Without a sensor model (or params.deeper) a dip may open toward +v or -v.

namespace {

struct ButtCand {
  double score = 0;
  bool step = false;
  Line L, R;
  Vec2 el = Vec2::Zero(), er = Vec2::Zero(), p0 = Vec2::Zero();
};

}  // namespace

bool FeatureExtractor::butt_search(int n, JointFeatures& out) {
  const int w = std::max(2 * p_.min_points_per_line, 60);  // plate window, points
  constexpr int kHalf[4] = {3, 8, 16, 30};                  // the feature's half-width, points
  if (n < 2 * w + 2 * kHalf[0] + 1) return false;
  const double tol = D(p_.inlier_tol_px), max_rms = 0.6 * D(p_.max_line_rms_px);
  const double min_depth = std::max(D(p_.butt_min_depth_px), tol);
  const int fixed = deeper_sign();
  ButtCand best, second;
  int best_dir = 1;
  for (const int dir : {1, -1}) {
    if (fixed != 0 && dir != fixed) continue;
    const Pts P = mounted(su_.data(), sv_.data(), alt_v_.data(), n, dir, mom_.data());
    for (const int h : kHalf) {
      for (int k = w + h; k + h + 1 + w <= n; ++k) {
        const int a0 = k - h - w, a1 = k - h, b0 = k + h + 1, b1 = k + h + 1 + w;
        if (P.u[a1 - 1] - P.u[a0] > 3.0 * w || P.u[b1 - 1] - P.u[b0] > 3.0 * w) continue;
        if (P.u[b0] - P.u[a1 - 1] > D(p_.butt_max_gap_px) + 2.0 * h) continue;
        Line L, R;
        if (!range_line(P, mom_.data(), a0, a1, L) || !range_line(P, mom_.data(), b0, b1, R)) continue;
        if (L.rms > max_rms || R.rms > max_rms || angle_deg(L, R) > D(p_.max_outer_angle_deg)) continue;
        const double uc = P.u[k];
        const double off = R.v(uc) - L.v(uc);
        const double c_str = std::sqrt(clamp01(1.0 - std::max(L.rms, R.rms) / max_rms));
        ButtCand c;
        c.L = L;
        c.R = R;
        if (std::abs(off) <= D(p_.butt_max_mismatch_px)) {
          // A dip: interior points deeper than both plates. Only with the frame, whose lit
          // wall tells a gap from a shifted stretch of stripe (checked below).
          if (img_.empty()) continue;
          double maxd = 0;
          for (int i = a1; i < b0; ++i) maxd = std::max(maxd, P.v[i] - std::max(L.v(P.u[i]), R.v(P.u[i])));
          if (maxd < min_depth) continue;
          // The plate edges: where the points leave each plate's line.
          int il = a1 - 1, ir = b0;
          while (il + 1 < b0 && L.depth(P.u[il + 1], P.v[il + 1]) <= tol) ++il;
          while (ir - 1 > il && R.depth(P.u[ir - 1], P.v[ir - 1]) <= tol) --ir;
          if (ir - il < 2) continue;
          // One valley: the depth grows to its deepest point and shrinks after it (a shifted
          // stretch or a spike next to the gap makes a second one).
          {
            int ideep = il + 1;
            auto depth = [&](int i) { return P.v[i] - 0.5 * (L.v(P.u[i]) + R.v(P.u[i])); };
            for (int i = il + 1; i < ir; ++i) ideep = depth(i) > depth(ideep) ? i : ideep;
            bool one = true;
            double lo = -1e9;
            for (int i = il + 1; i <= ideep && one; ++i) {
              one = depth(i) >= lo - tol;
              lo = std::max(lo, depth(i));
            }
            lo = -1e9;
            for (int i = ir - 1; i >= ideep && one; --i) {
              one = depth(i) >= lo - tol;
              lo = std::max(lo, depth(i));
            }
            if (!one) continue;
          }
          // The wall: where the centre line jumps between the dip and a plate, the image is
          // lit all the way (a gap's wall); a shifted stretch or a reflection leaves it dark.
          {
            bool lit = true;
            for (int i = il; i < ir && lit; ++i) {
              const double dv = std::abs(P.v[i + 1] - P.v[i]);
              if (dv <= D(p_.jump_tol_px) + D(p_.jump_slope) * (P.u[i + 1] - P.u[i])) continue;
              const double pk = 0.5 * (static_cast<double>(line_->peak[at(static_cast<int>(std::lround(su_[at(i)])))]) +
                                       static_cast<double>(line_->peak[at(static_cast<int>(std::lround(su_[at(i + 1)])))]));
              const int steps = static_cast<int>(std::ceil(dv)) + 1;
              for (int s = 0; s <= steps && lit; ++s) {
                const double t = static_cast<double>(s) / steps;
                const int uu = static_cast<int>(std::lround(su_[at(i)] + t * (su_[at(i + 1)] - su_[at(i)])));
                const int vv = static_cast<int>(std::lround(sv_[at(i)] + t * (sv_[at(i + 1)] - sv_[at(i)])));
                if (uu < 0 || vv < 0 || uu >= img_.width || vv >= img_.height) { lit = false; break; }
                int mx = 0;
                for (int du = -2; du <= 2; ++du) {
                  const int x = std::clamp(uu + du, 0, img_.width - 1);
                  mx = std::max(mx, static_cast<int>(img_.at(x, vv)));
                }
                lit = mx >= 0.3 * pk;
              }
            }
            if (!lit) continue;
          }
          const double ul = P.u[il] + 0.5, ur = P.u[ir] - 0.5;
          if (ur - ul < D(p_.butt_min_gap_px) - 1 || ur - ul > D(p_.butt_max_gap_px)) continue;
          c.el = Vec2(ul, L.v(ul));
          c.er = Vec2(ur, R.v(ur));
          c.p0 = 0.5 * (c.el + c.er);
          c.score = clamp01(maxd / (4.0 * min_depth)) * c_str *
                    (1.0 - 0.5 * std::abs(off) / std::max(1e-6, D(p_.butt_max_mismatch_px)));
        } else if (std::abs(off) >= D(p_.butt_min_step_px) && std::abs(off) <= D(p_.butt_max_hilo_px) && h <= 8) {
          // A hi-lo step: the interior goes from one level to the other, monotonically.
          const double mid_lv = 0.5 * off;  // relative to the left plate
          double us = -1;
          bool mono = true;
          double last = -1e9;
          for (int i = a1; i < b0; ++i) {
            const double rel = (P.v[i] - L.v(P.u[i])) * (off > 0 ? 1.0 : -1.0);
            if (rel < last - tol) mono = false;
            last = std::max(last, rel);
            if (us < 0 && rel >= std::abs(mid_lv) && i > a1) {
              const double r0 = (P.v[i - 1] - L.v(P.u[i - 1])) * (off > 0 ? 1.0 : -1.0);
              const double t = (std::abs(mid_lv) - r0) / std::max(1e-9, rel - r0);
              us = P.u[i - 1] + std::clamp(t, 0.0, 1.0) * (P.u[i] - P.u[i - 1]);
            }
          }
          if (!mono || us < 0 || P.u[b0] - P.u[a1 - 1] > 12) continue;
          const double vs = 0.5 * (L.v(us) + R.v(us));
          c.step = true;
          c.el = Vec2(us, L.v(us));
          c.er = Vec2(us, R.v(us));
          c.p0 = Vec2(us, vs);
          c.score = clamp01(std::abs(off) / (2.0 * D(p_.butt_min_step_px))) * c_str * 0.9;
        } else {
          continue;
        }
        if (dir < 0) {
          c.L.a = -c.L.a;
          c.L.b = -c.L.b;
          c.R.a = -c.R.a;
          c.R.b = -c.R.b;
          c.el.y() = -c.el.y();
          c.er.y() = -c.er.y();
          c.p0.y() = -c.p0.y();
        }
        c.score *= prior_weight(c.p0);  // the previous frames' seam point chooses
        // The same feature from several windows counts once (the best window).
        if (best.score > 0 && std::abs(c.p0.x() - best.p0.x()) <= 30) {
          if (c.score > best.score) {
            best = c;
            best_dir = dir;
          }
        } else if (c.score > best.score) {
          if (best.score > 0 && std::abs(best.p0.x() - c.p0.x()) > 30) second = best;
          best = c;
          best_dir = dir;
        } else if (c.score > second.score && std::abs(c.p0.x() - best.p0.x()) > 30) {
          second = c;
        }
      }
    }
  }
  if (second.score > 0 && std::abs(second.p0.x() - best.p0.x()) <= 30) second = ButtCand{};
  if (best.score < D(p_.min_candidate_score)) return false;
  // The one feature: every other point lies on a plate (a spike, a shifted stretch or a second
  // dip anywhere else makes the frame one this search cannot answer), and the feature itself
  // is seen (not a hole).
  {
    const Pts P{su_.data(), sv_.data(), n};
    const double etol = D(p_.explain_tol_px);
    const Line& L = best.L;
    const Line& R = best.R;
    const double ua = best.el.x(), ub = best.er.x();
    // Far from the feature a plate may bend (real plates, the lens): each side's robust line
    // over all its points explains what the local line no longer does.
    Line FL, FR;
    const double tol_far = std::max(tol, 2.0);
    const bool fl = fit_where(P, [&](int i) { return P.u[i] < ua; }, fu_.data(), fv_.data(), flag_.data(), tol_far, FL, kRoughCap);
    const bool fr = fit_where(P, [&](int i) { return P.u[i] > ub; }, fu_.data(), fv_.data(), flag_.data(), tol_far, FR, kRoughCap);
    auto on_plates = [&](int i) {
      const double u = P.u[i];
      if (u > ua - 1 && u < ub + 1) return true;
      const Line& l = u <= ua ? L : R;
      if (l.dist(u, P.v[i]) <= etol + kBendPerPx * std::max(ua - u, u - ub)) return true;
      const bool far_ok = u <= ua ? fl : fr;
      return far_ok && (u <= ua ? FL : FR).dist(u, P.v[i]) <= etol + 0.5 * kBendPerPx * std::max(ua - u, u - ub);
    };
    if (share_in(P, -1e9, 1e9, on_plates) < 0.97) {
      out.reason = out.reason[0] != '\0' ? out.reason : "gap not clean";
      return false;
    }
    if (!best.step && coverage(P, ua, ub) < 0.5) {
      out.reason = "gap not seen";
      return false;
    }
  }
  out.candidates = second.score > 0 ? 2 : 1;
  out.runner_up_px = second.p0;
  out.runner_up_score = second.score;
  out.deeper = best.step ? 0 : best_dir;
  out.lines.set("left", to_fitted(best.L));
  out.lines.set("right", to_fitted(best.R));
  if (best.score - second.score < D(p_.min_score_margin)) {
    out.reason = "ambiguous gap";
    return false;
  }
  const double d = D(p_.p12_distance_px);
  const double width = best.er.x() - best.el.x();
  out.points.set("p0", best.p0);
  out.points.set("p1", best.el - (d - 0.5 * width) * best.L.dir());
  out.points.set("p2", best.er + (d - 0.5 * width) * best.R.dir());
  out.points.set("edge_l", best.el);
  out.points.set("edge_r", best.er);
  out.seam_px = best.p0;
  out.confidence = 0.8 * best.score;
  out.reason = "";
  return true;
}

}  // namespace seamtrack::extract
