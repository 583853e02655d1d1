// The v_groove joint model (RTTW §4.2 steps 3-6), as a search (issue 20): every deep enough
// valley of the stripe is a candidate groove; each is fitted locally (the top surface on
// windows next to its bevel edges, so plates that are curved in the image do not make the
// two top-surface lines disagree), checked and scored against the V-groove template, and the
// best answers when it scores well enough and clearly beats every other groove. Without a
// sensor model both orientations of the image are tried (the groove may open toward -v: a
// sensor mounted the other way up); with one, the deeper direction comes from it.
// See include/seamtrack/extract/features.hpp and docs/extraction-features.md.
//
// Image conventions: u is the column (the stripe runs along u), v the row (down); larger v is
// farther from the camera (deeper). "left" / "_l" always means the smaller u (image left).
// Inside the search the points are taken in the groove's orientation: v is negated when the
// groove opens toward -v, and the results are mirrored back.
#include "fit.hpp"

namespace seamtrack::extract {

using namespace detail;

namespace {

constexpr double kMinGrooveDepthPx = 10;   // shallower valleys are not told from a bump
constexpr double kCandidateSpacingPx = 25; // candidate bottoms at least this far apart
constexpr double kSameGroovePx = 10;       // answers this close are the same groove
constexpr int kMaxCandidates = 8;

struct Groove {
  bool ok = false;
  const char* reason = "";
  bool have_outer = false, have_all = false;
  Line f1, f2, f3, f4;
  Vec2 tl = Vec2::Zero(), tr = Vec2::Zero(), tb = Vec2::Zero(), tc = Vec2::Zero();
  double score = 0;
  double sign = 1;  // +1: the groove opens toward +v (deeper = larger v); -1: mirrored
};

// Mirrors a line v = a + b (u - uc) of the oriented frame back into the image.
Line mirrored(const Line& l, double sg) {
  Line r = l;
  r.a = sg * l.a;
  r.b = sg * l.b;
  return r;
}

}  // namespace

bool FeatureExtractor::v_groove(int n, JointFeatures& out) {
  const double tol = D(p_.inlier_tol_px);
  const int min_pts = std::max(3, p_.min_points_per_line);
  const int min_bevel = std::max(4, min_pts / 3);
  if (n < 4 * min_pts) {
    out.reason = "too few points";
    return false;
  }
  double* su = su_.data();
  double* sv = sv_.data();
  double* fu = fu_.data();
  double* fv = fv_.data();
  std::uint8_t* m = flag_.data();
  const Pts P{su, sv, n};
  auto explain_tol = [&](double du) { return D(p_.explain_tol_px) + kBendPerPx * du; };
  const double R = std::max(50, p_.vgroove_search_px);
  const double W = p_.local_fit_px, cm = D(p_.corner_margin_px);
  const double dv_bottom = D(p_.bottom_exclude_px);
  const double min_ang = D(p_.min_angle_between_lines_deg) * kDeg;
  double sg = 1;  // the orientation being searched

  // Metric constructions take image coordinates: mirror back first.
  auto unflip = [&](const Vec2& q) { return Vec2(q.x(), sg * q.y()); };
  auto mdir = [&](const Line& l, double u) { return metric_dir(l.uc, sg * l.a, sg * l.b, u); };
  auto mid = [&](const Vec2& a, const Vec2& b, Vec2& o) {
    Vec2 r;
    if (!midpoint(unflip(a), unflip(b), r)) return false;
    o = unflip(r);
    return true;
  };

  // Candidate bottoms: the points deepest below the shallowest stripe points within R on
  // both sides (sliding-window minima, a monotonic deque), the deepest first, kept apart.
  int cand[kMaxCandidates];
  auto find_candidates = [&]() {
    double* lmin = mom_.data();
    double* rmin = lmin + n;
    double* prom = rmin + n;
    int* dq = run_b_.data();
    int h = 0, t = 0;
    for (int i = 0; i < n; ++i) {
      if (i > 0) {
        while (t > h && sv[dq[t - 1]] >= sv[i - 1]) --t;
        dq[t++] = i - 1;
      }
      while (t > h && su[dq[h]] < su[i] - R) ++h;
      lmin[i] = t > h ? sv[dq[h]] : std::numeric_limits<double>::infinity();
    }
    h = t = 0;
    for (int i = n - 1; i >= 0; --i) {
      if (i < n - 1) {
        while (t > h && sv[dq[t - 1]] >= sv[i + 1]) --t;
        dq[t++] = i + 1;
      }
      while (t > h && su[dq[h]] > su[i] + R) ++h;
      rmin[i] = t > h ? sv[dq[h]] : std::numeric_limits<double>::infinity();
    }
    for (int i = 0; i < n; ++i) {
      const double d = std::min(sv[i] - lmin[i], sv[i] - rmin[i]);
      prom[i] = std::isfinite(d) ? d : -1.0;
    }
    const int kmax = std::clamp(p_.vgroove_max_candidates, 1, kMaxCandidates);
    int k = 0;
    while (k < kmax) {
      int best = -1;
      for (int i = 0; i < n; ++i) {
        if (prom[i] < kMinGrooveDepthPx || (best >= 0 && prom[i] <= prom[best])) continue;
        bool near = false;
        for (int c = 0; c < k && !near; ++c) near = std::abs(su[i] - su[cand[c]]) < kCandidateSpacingPx;
        if (!near) best = i;
      }
      if (best < 0) break;
      cand[k++] = best;
    }
    return k;
  };

  // One candidate groove around the bottom point ib0, in the oriented frame.
  auto evaluate = [&](int ib0, Groove& g) -> bool {
    g = Groove{};
    g.sign = sg;
    const double ub0 = su[ib0], vb0 = sv[ib0];
    int i_lo = ib0, i_hi = ib0;
    while (i_lo > 0 && su[i_lo - 1] >= ub0 - R) --i_lo;
    while (i_hi < n - 1 && su[i_hi + 1] <= ub0 + R) ++i_hi;
    const Pts Q{su + i_lo, sv + i_lo, i_hi - i_lo + 1};
    const int jb0 = ib0 - i_lo;
    // Rough lines of each side: the best two-line split (plate, bevel) of its points above
    // the bottom band, robust lines on both parts.
    auto side = [&](bool left, Line& plate, Line& bevel) {
      int k = 0;
      const int j0 = left ? 0 : jb0 + 1, j1 = left ? jb0 : Q.n;
      for (int j = j0; j < j1; ++j) {
        if (Q.v[j] >= vb0 - dv_bottom) continue;
        fu[k] = Q.u[j];
        fv[k] = Q.v[j];
        ++k;
      }
      if (k < min_pts + min_bevel) return false;
      const int ks = best_split(Pts{fu, fv, k}, mom_.data(), min_bevel);
      if (ks < 0) return false;
      const int np = left ? ks : k - ks;
      if (np < min_pts) return false;
      Line a, b;
      if (!robust_fit(fu, fv, ks, tol, m, a) || !robust_fit(fu + ks, fv + ks, k - ks, tol, m, b)) return false;
      plate = left ? a : b;
      bevel = left ? b : a;
      return plate.n >= std::max(min_pts, (6 * np) / 10);
    };
    Line f1, f2, f3, f4;
    if (!side(true, f1, f2) || !side(false, f4, f3)) {
      g.reason = "outer lines not found";
      return false;
    }
    g.f1 = f1;
    g.f4 = f4;
    g.have_outer = true;
    Vec2 tl, tr;
    if (!cross(f1, f2, tl, min_ang) || !cross(f3, f4, tr, min_ang) || !(tl.x() < tr.x())) {
      g.reason = "bevel lines not found";
      return false;
    }
    // Step 4: the valley bottom (deepest point below the top surface) between the edges.
    auto top = [&](double u) { return 0.5 * (f1.v(u) + f4.v(u)); };
    int jb = -1;
    double dmax = -std::numeric_limits<double>::max();
    for (int j = 0; j < Q.n; ++j) {
      if (Q.u[j] <= tl.x() || Q.u[j] >= tr.x()) continue;
      const double d = Q.v[j] - top(Q.u[j]);
      if (d > dmax) {
        dmax = d;
        jb = j;
      }
    }
    const double da = std::min(D(p_.bevel_distance_px), 0.4 * (dmax - dv_bottom));
    if (jb < 0 || dmax < std::max(kMinGrooveDepthPx, da + dv_bottom + 2 * tol)) {
      g.reason = "no groove found";
      return false;
    }
    const double ub = Q.u[jb];
    const double bottom_limit = dmax - dv_bottom;
    // Step 5: bevel points are farther than da from f1 / f4 (eq. 14), above the bottom band,
    // between the rough edges and the bottom.
    auto cand2 = [&](int j) {
      return j < jb && Q.u[j] >= tl.x() - cm && f1.depth(Q.u[j], Q.v[j]) > da && Q.v[j] - top(Q.u[j]) < bottom_limit;
    };
    auto cand3 = [&](int j) {
      return j > jb && Q.u[j] <= tr.x() + cm && f4.depth(Q.u[j], Q.v[j]) > da && Q.v[j] - top(Q.u[j]) < bottom_limit;
    };
    if (!fit_where(Q, cand2, fu, fv, m, tol, f2) || !fit_where(Q, cand3, fu, fv, m, tol, f3) ||
        f2.n < min_bevel || f3.n < min_bevel) {
      g.reason = "bevel lines not found";
      return false;
    }
    // Step 6 (first pass) and a refinement on windows next to each corner: the top surface
    // on the local_fit_px columns outside each edge (a curved plate is straight there).
    for (int pass = 0; pass < 3; ++pass) {
      if (!cross(f1, f2, tl, min_ang) || !cross(f3, f4, tr, min_ang)) {
        g.reason = "lines nearly parallel";
        return false;
      }
      if (pass == 2) break;
      const Line r1 = f1, r2 = f2, r3 = f3, r4 = f4;
      const double ul = tl.x(), ur = tr.x();
      auto near = [&](const Line& l, int j) { return l.dist(Q.u[j], Q.v[j]) <= 3 * tol; };
      // A bevel that ends above the bottom band ends at a corner (hi-lo: the higher plate's
      // root face): leave corner_margin_px out there too, as at the top corners.
      double u2_end = 1e9, u3_end = -1e9;
      {
        double d2 = -1e9, d3 = -1e9, e2 = -1e9, e3 = 1e9;
        for (int j = 0; j < Q.n; ++j) {
          const double d = Q.v[j] - top(Q.u[j]);
          if (d >= bottom_limit) continue;
          if (j < jb && Q.u[j] >= ul && r2.dist(Q.u[j], Q.v[j]) <= tol && Q.u[j] > e2) {
            e2 = Q.u[j];
            d2 = d;
          }
          if (j > jb && Q.u[j] <= ur && r3.dist(Q.u[j], Q.v[j]) <= tol && Q.u[j] < e3) {
            e3 = Q.u[j];
            d3 = d;
          }
        }
        if (d2 > -1e9 && d2 < bottom_limit - 2) u2_end = e2 - cm;
        if (d3 > -1e9 && d3 < bottom_limit - 2) u3_end = e3 + cm;
      }
      bool ok = fit_window(Q, ul - cm - W, ul - cm, true, min_pts, [&](int j) { return near(r1, j); }, fu, fv, m,
                           tol, f1);
      ok = ok && fit_window(Q, ur + cm, ur + cm + W, false, min_pts, [&](int j) { return near(r4, j); }, fu, fv,
                            m, tol, f4);
      ok = ok && fit_where(Q, [&](int j) {
        return j < jb && Q.u[j] >= ul + cm && Q.u[j] <= u2_end && near(r2, j) && Q.v[j] - top(Q.u[j]) < bottom_limit;
      }, fu, fv, m, tol, f2) && f2.n >= min_bevel;
      ok = ok && fit_where(Q, [&](int j) {
        return j > jb && Q.u[j] <= ur - cm && Q.u[j] >= u3_end && near(r3, j) && Q.v[j] - top(Q.u[j]) < bottom_limit;
      }, fu, fv, m, tol, f3) && f3.n >= min_bevel;
      if (!ok) {
        g.reason = "too few points";
        return false;
      }
    }
    g.f1 = f1;
    g.f2 = f2;
    g.f3 = f3;
    g.f4 = f4;
    g.have_all = true;
    Vec2 tb;
    if (!cross(f2, f3, tb, min_ang)) {
      g.reason = "lines nearly parallel";
      return false;
    }
    // The top surface either side, compared next to the groove only: parallel, and at the
    // groove offset by at most the fit tolerance plus the hi-lo allowance.
    if (angle_deg(f1, f4) > D(p_.max_outer_angle_deg) ||
        std::abs(f1.v(ub) - f4.v(ub)) > D(p_.max_outer_offset_px) + D(p_.max_hi_lo_px)) {
      g.reason = "outer lines disagree";
      return false;
    }
    // Shape: the bevels go down from the top surface into the groove and meet below it.
    const double a12 = f2.angle() - f1.angle(), a43 = f4.angle() - f3.angle();
    if (a12 < min_ang || a43 < min_ang || !(tl.x() < tb.x() && tb.x() < tr.x()) ||
        tb.y() - top(tb.x()) < bottom_limit - 2 * tol) {
      g.reason = "groove shape inconsistent";
      return false;
    }
    const Line* lines[4] = {&f1, &f2, &f3, &f4};
    for (const Line* l : lines) {
      if (l->rms > D(p_.max_line_rms_px)) {
        g.reason = "residual too large";
        return false;
      }
    }
    // Each half of the groove is seen (not bridged across a hole by extrapolated lines).
    if (coverage(Q, tl.x(), tb.x()) < D(p_.min_groove_coverage) ||
        coverage(Q, tb.x(), tr.x()) < D(p_.min_groove_coverage)) {
      g.reason = "groove not seen";
      return false;
    }
    // The top surface is seen next to each edge (not a plate cut short by its end, or
    // bridged across a hole by a window grown farther out).
    if (coverage(Q, tl.x() - cm - 0.5 * W, tl.x() - cm) < D(p_.min_groove_coverage) ||
        coverage(Q, tr.x() + cm, tr.x() + cm + 0.5 * W) < D(p_.min_groove_coverage)) {
      g.reason = "top surface not seen";
      return false;
    }
    // The template: both bevels make the same angle with the top surface; the included
    // angle is a V-groove's (and the expected one, when given).
    const double bl = std::acos(std::clamp(mdir(f1, tl.x()).dot(mdir(f2, tl.x())), -1.0, 1.0));
    const double br = std::acos(std::clamp(mdir(f4, tr.x()).dot(mdir(f3, tr.x())), -1.0, 1.0));
    // Without the sensor model the angles come through depth_aspect only (perspective is
    // ignored, up to ~7 deg off at the edge of the test poses): looser bounds.
    const bool metric = sensor_ != nullptr;
    double c_sym = 1;
    if (p_.max_bevel_asymmetry_deg > 0) {
      // An oblique cut shears the section but leaves both bevels straight; a ghost or a
      // reflection replacing part of a bevel bends it: only straight bevels get the wider bound.
      const bool straight = std::max(f2.rms, f3.rms) <= std::max(0.45, 1.5 * std::max(f1.rms, f4.rms));
      const double deg = straight ? std::max(p_.max_bevel_asymmetry_deg, p_.max_oblique_asymmetry_deg)
                                  : p_.max_bevel_asymmetry_deg;
      const double lim = deg * (metric ? 1.0 : 3.0) * kDeg;
      if (std::abs(bl - br) > lim) {
        g.reason = "groove not symmetric";
        return false;
      }
      c_sym = 1.0 - 0.5 * std::abs(bl - br) / lim;
    }
    const double included = (std::numbers::pi - bl - br) / kDeg;
    double c_tmpl = 1;
    if (p_.groove_angle_deg > 0) {
      const double tol_deg = D(p_.groove_angle_tolerance_deg) * (metric ? 1.0 : 2.0);
      const double off = std::abs(included - D(p_.groove_angle_deg));
      if (off > tol_deg) {
        g.reason = "groove angle off the template";
        return false;
      }
      c_tmpl = 1.0 - 0.5 * off / tol_deg;
    } else if (included < (metric ? 20.0 : 10.0) || included > (metric ? 150.0 : 170.0)) {
      g.reason = "groove angle off the template";
      return false;
    }
    // How much of the line the model explains (the bottom band counts as explained). Next to
    // the groove the four lines; farther out each plate's stripe is followed by a quadratic
    // (the plates are curved in the image when the seam bends), grown from the local line.
    const double ql0 = tl.x() - cm - W, qr0 = tr.x() + cm + W;
    Quad qa, qb, ql, qr;
    {
      auto dl = [&](int i) { return tl.x() - su[i]; };
      auto dr = [&](int i) { return su[i] - tr.x(); };
      fit_quad(P, 0, n, tl.x(), min_pts, [&](int i) {
        return su[i] < tl.x() - cm && su[i] >= tl.x() - cm - 3 * W && f1.dist(su[i], sv[i]) <= explain_tol(dl(i));
      }, qa);
      if (qa.ok) {
        fit_quad(P, 0, n, tl.x(), min_pts, [&](int i) {
          return su[i] < tl.x() - cm && std::abs(sv[i] - qa.v(su[i])) <= explain_tol(dl(i));
        }, ql);
      }
      fit_quad(P, 0, n, tr.x(), min_pts, [&](int i) {
        return su[i] > tr.x() + cm && su[i] <= tr.x() + cm + 3 * W && f4.dist(su[i], sv[i]) <= explain_tol(dr(i));
      }, qb);
      if (qb.ok) {
        fit_quad(P, 0, n, tr.x(), min_pts, [&](int i) {
          return su[i] > tr.x() + cm && std::abs(sv[i] - qb.v(su[i])) <= explain_tol(dr(i));
        }, qr);
      }
    }
    auto explained_uv = [&](double u, double v) {
      const double et = explain_tol(std::max({0.0, tl.x() - u, u - tr.x()}));
      if (u < ql0 && ql.ok) return std::abs(v - ql.v(u)) <= et;
      if (u > qr0 && qr.ok) return std::abs(v - qr.v(u)) <= et;
      const Line& l = u <= tl.x() ? f1 : (u <= tb.x() ? f2 : (u <= tr.x() ? f3 : f4));
      const double d = v - top(u);
      return l.dist(u, v) <= et || (d >= bottom_limit - et && d <= dmax + et);
    };
    auto explained_at = [&](int i) { return explained_uv(su[i], sv[i]); };
    // At the top corners nothing may be unexplained (a stray run there fakes a bevel), except
    // short runs off the model between explained points: spatter touching the stripe, left
    // out of the (robust) fits.
    auto tight_at = [&](int i) {
      const double u = su[i], v = sv[i];
      const Line& l = u <= tl.x() ? f1 : (u <= tb.x() ? f2 : (u <= tr.x() ? f3 : f4));
      const double d = v - top(u);
      return l.dist(u, v) <= 2 * tol || (d >= bottom_limit - 2 * tol && d <= dmax + 2 * tol);
    };
    const int max_run = std::max(0, p_.vgroove_max_outlier_run);
    // Share of the points in [u0, u1] with ok(i), leaving out isolated short runs without it
    // (at most max_run points, explained points on both sides, at most a quarter of them).
    auto share_robust = [&](double u0, double u1, auto ok) {
      int i = 0;
      while (i < n && su[i] < u0) ++i;
      int c = 0, tot = 0, skipped = 0;
      while (i < n && su[i] <= u1) {
        if (ok(i)) {
          ++c;
          ++tot;
          ++i;
          continue;
        }
        int e = i;
        while (e < n && su[e] <= u1 && !ok(e)) ++e;
        const int len = e - i;
        const bool inside = i > 0 && su[i - 1] >= u0 && e < n && su[e] <= u1;
        if (inside && len <= max_run) {
          skipped += len;
        } else {
          tot += len;
        }
        i = e;
      }
      if (tot == 0) return 0.0;
      if (skipped > (tot + skipped) / 4) return static_cast<double>(c) / (tot + skipped);
      return static_cast<double>(c) / tot;
    };
    const double share = share_in(P, -1e9, 1e9, explained_at);
    const double local = share_robust(tl.x() - 0.5 * W, tr.x() + 0.5 * W, explained_at);
    const double zone = D(p_.edge_zone_px);
    const double near_l = share_robust(tl.x() - zone, tl.x() + zone, tight_at);
    const double near_r = share_robust(tr.x() - zone, tr.x() + zone, tight_at);
    if (share < D(p_.min_explained)) {
      g.reason = "shape does not fit";
      return false;
    }
    if (local < D(p_.min_explained_local) || near_l < D(p_.min_explained_edge) ||
        near_r < D(p_.min_explained_edge)) {
      g.reason = "stray points at the joint";
      return false;
    }
    Vec2 tc;
    if (!mid(tl, tr, tc)) {
      g.reason = "outside the sensor's view";
      return false;
    }
    g.tl = tl;
    g.tr = tr;
    g.tb = tb;
    g.tc = tc;
    const int mins[4] = {min_pts, min_bevel, min_bevel, min_pts};
    const double ang = std::min(a12, a43) / kDeg;
    const double c_ang = clamp01((ang - D(p_.min_angle_between_lines_deg)) /
                                 std::max(1e-6, static_cast<double>(p_.min_angle_between_lines_deg)));
    const double c_depth = clamp01((dmax - kMinGrooveDepthPx) / kMinGrooveDepthPx);
    g.score = fit_confidence(lines, 4, mins, p_, share) * (0.5 + 0.5 * c_ang) * c_sym * c_tmpl *
              (0.75 + 0.25 * c_depth);
    g.ok = true;
    return true;
  };

  // The orientations to search: from the sensor model (the direction of +v at the stripe's
  // middle point: farther from the camera or not), else both, +v first.
  double signs[2] = {1, -1};
  int n_signs = 2;
  if (sensor_ != nullptr) {
    n_signs = 1;
    const Vec2 q(su[n / 2], sv[n / 2]);
    const Triangulated a = sensor_->pixel_to_camera(q), b = sensor_->pixel_to_camera(q + Vec2(0, 5));
    if (a.ok() && b.ok() && b.p.norm() < a.p.norm()) signs[0] = -1;
  }
  Groove best, second, first_try, cur;
  bool tried = false;
  for (int o = 0; o < n_signs; ++o) {
    sg = signs[o];
    if (sg < 0) {
      for (int i = 0; i < n; ++i) sv[i] = -sv[i];
    }
    const int k = find_candidates();
    double done_u0[kMaxCandidates], done_u1[kMaxCandidates];
    int done = 0;
    for (int c = 0; c < k; ++c) {
      // A candidate bottom inside a groove already found is that groove again.
      bool seen = false;
      for (int d = 0; d < done && !seen; ++d) seen = su[cand[c]] > done_u0[d] && su[cand[c]] < done_u1[d];
      if (seen) continue;
      evaluate(cand[c], cur);
      if (cur.ok) {
        done_u0[done] = cur.tl.x();
        done_u1[done] = cur.tr.x();
        ++done;
      }
      if (!tried) {
        first_try = cur;
        tried = true;
      }
      if (!cur.ok) continue;
      // Two answers are distinct grooves when they differ in orientation or place.
      const bool distinct = best.ok && (best.sign != cur.sign || (best.tc - cur.tc).norm() > kSameGroovePx);
      if (!best.ok || cur.score > best.score) {
        if (distinct) second = best;
        best = cur;
      } else if (distinct && (!second.ok || cur.score > second.score)) {
        second = cur;
      }
    }
    if (sg < 0) {
      for (int i = 0; i < n; ++i) sv[i] = -sv[i];
    }
  }
  sg = 1;
  // Lines (for drawing) in the image's orientation.
  auto set_lines = [&](const Groove& g) {
    if (g.have_outer) {
      out.lines.set("f1", to_fitted(mirrored(g.f1, g.sign)));
      if (g.have_all) {
        out.lines.set("f2", to_fitted(mirrored(g.f2, g.sign)));
        out.lines.set("f3", to_fitted(mirrored(g.f3, g.sign)));
      }
      out.lines.set("f4", to_fitted(mirrored(g.f4, g.sign)));
    }
  };
  if (!best.ok) {
    out.reason = tried ? first_try.reason : "no groove found";
    if (tried) set_lines(first_try);
    return false;
  }
  set_lines(best);
  if (best.score < D(p_.vgroove_min_score)) {
    out.reason = "groove score too low";
    return false;
  }
  if (second.ok && best.score - second.score < D(p_.vgroove_min_margin)) {
    out.reason = "ambiguous groove";
    return false;
  }
  auto img_pt = [&](const Vec2& q) { return Vec2(q.x(), best.sign * q.y()); };
  out.points.set("Te_l", img_pt(best.tl));
  out.points.set("Te_r", img_pt(best.tr));
  out.points.set("Te_b", img_pt(best.tb));
  out.points.set("Te_c", img_pt(best.tc));
  out.points.set("ed_l", Vec2(su[0], sv[0]));
  out.points.set("ed_r", Vec2(su[n - 1], sv[n - 1]));
  out.seam_px = img_pt(best.tc);
  out.confidence = best.score;
  return true;
}

}  // namespace seamtrack::extract
