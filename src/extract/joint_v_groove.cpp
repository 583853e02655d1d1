// The v_groove joint model (RTTW §4.2 steps 3-6).
// See include/seamtrack/extract/features.hpp and docs/extraction-features.md.
//
// Image conventions: u is the column (the stripe runs along u), v the row (down); larger v is
// farther from the camera (deeper). "left" / "_l" always means the smaller u (image left).
#include "fit.hpp"

namespace seamtrack::extract {

using namespace detail;

bool FeatureExtractor::v_groove(int n, JointFeatures& out) {
  const Pts P{su_.data(), sv_.data(), n};
  auto explain_tol = [&](double du) { return D(p_.explain_tol_px) + kBendPerPx * du; };
  const double tol = D(p_.inlier_tol_px);
  const int min_pts = std::max(3, p_.min_points_per_line);
  const int min_bevel = std::max(4, min_pts / 3);
  if (n < 4 * min_pts) {
    out.reason = "too few points";
    return false;
  }
  double* fu = fu_.data();
  double* fv = fv_.data();
  std::uint8_t* m = flag_.data();
  // Step 3: outer lines on the first n1 and the last n4 points.
  const int n1 = std::clamp(p_.outer_fit_px, min_pts, n / 4);
  Line f1, f4;
  const bool ok1 = fit_where(P, [&](int i) { return i < n1; }, fu, fv, m, tol, f1);
  const bool ok4 = fit_where(P, [&](int i) { return i >= n - n1; }, fu, fv, m, tol, f4);
  if (!ok1 || !ok4 || f1.n < std::max(min_pts, (6 * n1) / 10) ||
      f4.n < std::max(min_pts, (6 * n1) / 10)) {
    out.reason = "outer lines not found";
    return false;
  }
  if (angle_deg(f1, f4) > D(p_.max_outer_angle_deg)) {
    out.reason = "outer lines disagree";
    return false;
  }
  // Step 4: the valley bottom (deepest point below the top surface), rows scanned from it.
  auto top = [&](double u) { return 0.5 * (f1.v(u) + f4.v(u)); };
  int ib = -1;
  double dmax = -std::numeric_limits<double>::max();
  for (int i = 0; i < n; ++i) {
    const double d = P.v[i] - top(P.u[i]);
    if (d > dmax) {
      dmax = d;
      ib = i;
    }
  }
  // da of eq. 14, shrunk for a shallow groove (a thin plate, or a sensor that sees depth
  // compressed) so that the bevels keep points between da and the bottom band; a groove
  // shallower than kMinGrooveDepthPx is not told from a bump of the surface.
  constexpr double kMinGrooveDepthPx = 10;
  const double dv_bottom = D(p_.bottom_exclude_px);
  const double da = std::min(D(p_.bevel_distance_px), 0.4 * (dmax - dv_bottom));
  if (ib < 0 || dmax < std::max(kMinGrooveDepthPx, da + dv_bottom + 2 * tol)) {
    out.reason = "no groove found";
    return false;
  }
  const double ub = P.u[ib];
  if (std::abs(f1.v(ub) - f4.v(ub)) > D(p_.max_outer_offset_px)) {
    out.reason = "outer lines disagree";
    return false;
  }
  const double bottom_limit = dmax - dv_bottom;
  // Step 5: bevel points are farther than da from f1 / f4 (eq. 14), above the bottom band.
  Line f2, f3;
  auto cand2 = [&](int i) {
    return i < ib && f1.depth(P.u[i], P.v[i]) > da && P.v[i] - top(P.u[i]) < bottom_limit;
  };
  auto cand3 = [&](int i) {
    return i > ib && f4.depth(P.u[i], P.v[i]) > da && P.v[i] - top(P.u[i]) < bottom_limit;
  };
  if (!fit_where(P, cand2, fu, fv, m, tol, f2) || !fit_where(P, cand3, fu, fv, m, tol, f3) ||
      f2.n < min_bevel || f3.n < min_bevel) {
    out.lines.set("f1", to_fitted(f1));
    out.lines.set("f4", to_fitted(f4));
    out.reason = "bevel lines not found";
    return false;
  }
  // Step 6 (first pass) and a refinement on windows next to each corner.
  const double W = p_.local_fit_px, cm = D(p_.corner_margin_px);
  Vec2 tl, tr;
  for (int pass = 0; pass < 2; ++pass) {
    if (!cross(f1, f2, tl, D(p_.min_angle_between_lines_deg) * kDeg) ||
        !cross(f3, f4, tr, D(p_.min_angle_between_lines_deg) * kDeg)) {
      out.reason = "lines nearly parallel";
      return false;
    }
    if (pass == 1) break;
    const Line r1 = f1, r2 = f2, r3 = f3, r4 = f4;
    const double ul = tl.x(), ur = tr.x();
    auto near = [&](const Line& l, int i) { return l.dist(P.u[i], P.v[i]) <= 3 * tol; };
    bool ok = fit_window(P, ul - cm - W, ul - cm, true, min_pts, [&](int i) { return near(r1, i); },
                         fu, fv, m, tol, f1);
    ok = ok && fit_window(P, ur + cm, ur + cm + W, false, min_pts,
                          [&](int i) { return near(r4, i); }, fu, fv, m, tol, f4);
    ok = ok && fit_where(P, [&](int i) {
      return i < ib && P.u[i] >= ul + cm && near(r2, i) && P.v[i] - top(P.u[i]) < bottom_limit;
    }, fu, fv, m, tol, f2) && f2.n >= min_bevel;
    ok = ok && fit_where(P, [&](int i) {
      return i > ib && P.u[i] <= ur - cm && near(r3, i) && P.v[i] - top(P.u[i]) < bottom_limit;
    }, fu, fv, m, tol, f3) && f3.n >= min_bevel;
    if (!ok) {
      out.reason = "too few points";
      return false;
    }
  }
  out.lines.set("f1", to_fitted(f1));
  out.lines.set("f2", to_fitted(f2));
  out.lines.set("f3", to_fitted(f3));
  out.lines.set("f4", to_fitted(f4));
  Vec2 tb;
  if (!cross(f2, f3, tb, D(p_.min_angle_between_lines_deg) * kDeg)) {
    out.reason = "lines nearly parallel";
    return false;
  }
  // Shape: the bevels go down from the top surface into the groove and meet below it.
  const double a12 = f2.angle() - f1.angle(), a43 = f4.angle() - f3.angle();
  if (a12 < D(p_.min_angle_between_lines_deg) * kDeg || a43 < D(p_.min_angle_between_lines_deg) * kDeg ||
      !(tl.x() < tb.x() && tb.x() < tr.x()) || tb.y() - top(tb.x()) < bottom_limit - 2 * tol ||
      angle_deg(f1, f4) > D(p_.max_outer_angle_deg)) {
    out.reason = "groove shape inconsistent";
    return false;
  }
  const Line* lines[4] = {&f1, &f2, &f3, &f4};
  for (const Line* l : lines) {
    if (l->rms > D(p_.max_line_rms_px)) {
      out.reason = "residual too large";
      return false;
    }
  }
  // Each half of the groove is seen (not bridged across a hole by extrapolated lines).
  if (coverage(P, tl.x(), tb.x()) < D(p_.min_groove_coverage) ||
      coverage(P, tb.x(), tr.x()) < D(p_.min_groove_coverage)) {
    out.reason = "groove not seen";
    return false;
  }
  // A V-groove is symmetric: both bevels make the same angle with the top surface.
  if (p_.max_bevel_asymmetry_deg > 0) {
    const double bl = std::acos(std::clamp(metric_dir(f1.uc, f1.a, f1.b, tl.x())
                                               .dot(metric_dir(f2.uc, f2.a, f2.b, tl.x())), -1.0, 1.0));
    const double br = std::acos(std::clamp(metric_dir(f4.uc, f4.a, f4.b, tr.x())
                                               .dot(metric_dir(f3.uc, f3.a, f3.b, tr.x())), -1.0, 1.0));
    // Without the sensor model the angles come through depth_aspect only (perspective is
    // ignored, up to ~7 deg off at the edge of the test poses): a looser bound.
    const double lim = D(p_.max_bevel_asymmetry_deg) * (sensor_ != nullptr ? 1.0 : 3.0);
    if (std::abs(bl - br) > lim * kDeg) {
      out.reason = "groove not symmetric";
      return false;
    }
  }
  // How much of the line the model explains (the bottom band counts as explained), over
  // the whole line and around the groove.
  auto explained_at = [&](int i) {
    const double u = P.u[i], v = P.v[i];
    const Line& l = u <= tl.x() ? f1 : (u <= tb.x() ? f2 : (u <= tr.x() ? f3 : f4));
    const double d = v - top(u);
    const double et = explain_tol(std::max({0.0, tl.x() - u, u - tr.x()}));
    return l.dist(u, v) <= et || (d >= bottom_limit - et && d <= dmax + et);
  };
  const double share = share_in(P, -1e9, 1e9, explained_at);
  const double local = share_in(P, tl.x() - 0.5 * W, tr.x() + 0.5 * W, explained_at);
  // At the top corners nothing may be unexplained: a stray run there fakes a bevel.
  auto tight_at = [&](int i) {
    const double u = P.u[i], v = P.v[i];
    const Line& l = u <= tl.x() ? f1 : (u <= tb.x() ? f2 : (u <= tr.x() ? f3 : f4));
    const double d = v - top(u);
    return l.dist(u, v) <= 2 * tol || (d >= bottom_limit - 2 * tol && d <= dmax + 2 * tol);
  };
  const double zone = D(p_.edge_zone_px);
  const double near_l = share_in(P, tl.x() - zone, tl.x() + zone, tight_at);
  const double near_r = share_in(P, tr.x() - zone, tr.x() + zone, tight_at);
  if (share < D(p_.min_explained)) {
    out.reason = "shape does not fit";
    return false;
  }
  if (local < D(p_.min_explained_local) || near_l < D(p_.min_explained_edge) ||
      near_r < D(p_.min_explained_edge)) {
    out.reason = "stray points at the joint";
    return false;
  }
  Vec2 tc;
  if (!midpoint(tl, tr, tc)) {
    out.reason = "outside the sensor's view";
    return false;
  }
  out.points.set("Te_l", tl);
  out.points.set("Te_r", tr);
  out.points.set("Te_b", tb);
  out.points.set("Te_c", tc);
  out.points.set("ed_l", Vec2(P.u[0], P.v[0]));
  out.points.set("ed_r", Vec2(P.u[n - 1], P.v[n - 1]));
  out.seam_px = tc;
  const int mins[4] = {min_pts, min_bevel, min_bevel, min_pts};
  const double ang = std::min(a12, a43) / kDeg;
  const double c_ang = clamp01((ang - D(p_.min_angle_between_lines_deg)) /
                               std::max(1e-6, static_cast<double>(p_.min_angle_between_lines_deg)));
  out.confidence = fit_confidence(lines, 4, mins, p_, share) * (0.5 + 0.5 * c_ang);
  return true;
}

// ---------------------------------------------------------------------------------------
// fillet: an inside corner, two lines meeting at p0 (MULTI §3.1.1).

}  // namespace seamtrack::extract
