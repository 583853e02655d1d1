// The fillet joint model (MULTI §3.1.1): two lines meeting at an inside corner.
// See include/seamtrack/extract/features.hpp and docs/extraction-features.md.
//
// Image conventions: u is the column (the stripe runs along u), v the row (down); larger v is
// farther from the camera (deeper). "left" / "_l" always means the smaller u (image left).
#include "fit.hpp"

namespace seamtrack::extract {

using namespace detail;

bool FeatureExtractor::fillet(int n, JointFeatures& out) {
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
  const int k = best_split(P, mom_.data(), min_pts);
  Line L, R;
  if (k < 0 || !fit_where(P, [&](int i) { return i < k; }, fu, fv, m, tol, L, kRoughCap) ||
      !fit_where(P, [&](int i) { return i >= k; }, fu, fv, m, tol, R, kRoughCap) ||
      L.n < std::min(min_pts, kRoughCap / 2) || R.n < std::min(min_pts, kRoughCap / 2)) {
    out.reason = "too few points";
    return false;
  }
  const double min_rad = D(p_.min_angle_between_lines_deg) * kDeg;
  const double W = p_.local_fit_px, cm = D(p_.corner_margin_px);
  // The rough lines span whole plates: far from the corner, where the local lines are
  // extrapolated over hundreds of columns, a plate's points are explained by its rough line.
  const Line L0 = L, R0 = R;
  Vec2 p0;
  for (int pass = 0; pass < 2; ++pass) {
    out.lines.set("left", to_fitted(L));
    out.lines.set("right", to_fitted(R));
    if (!cross(L, R, p0, min_rad)) {
      out.reason = "lines nearly parallel";
      return false;
    }
    // Inside corner: going right, the stripe turns up (the left line is the steeper downward).
    if (L.angle() - R.angle() < min_rad) {
      out.reason = "not an inside corner";
      return false;
    }
    if (pass == 1) break;
    const Line rl = L, rr = R;
    const double u0 = p0.x();
    const bool ok =
        fit_window(P, u0 - cm - W, u0 - cm, true, min_pts,
                   [&](int i) { return rl.dist(P.u[i], P.v[i]) <= 3 * tol; }, fu, fv, m, tol, L) &&
        fit_window(P, u0 + cm, u0 + cm + W, false, min_pts,
                   [&](int i) { return rr.dist(P.u[i], P.v[i]) <= 3 * tol; }, fu, fv, m, tol, R);
    if (!ok) {
      out.reason = "too few points";
      return false;
    }
  }
  if (L.rms > D(p_.max_line_rms_px) || R.rms > D(p_.max_line_rms_px)) {
    out.reason = "residual too large";
    return false;
  }
  // The corner must lie where the data turns: each line has support on its own side, and
  // some of it close to the corner (not a corner extrapolated across a long hole).
  if (L.umax > p0.x() + 2 || R.umin < p0.x() - 2) {
    out.reason = "corner not between the lines";
    return false;
  }
  double before = -1e9, after = 1e9;
  for (int i = 0; i < n; ++i) {
    if (P.u[i] <= p0.x()) before = P.u[i];
    if (P.u[i] > p0.x()) {
      after = P.u[i];
      break;
    }
  }
  if (after - before > D(p_.edge_zone_px)) {
    out.reason = "corner not seen";
    return false;
  }
  auto explained_at = [&](int i) {
    const Line& l = P.u[i] <= p0.x() ? L : R;
    return l.dist(P.u[i], P.v[i]) <= explain_tol(std::abs(P.u[i] - p0.x()));
  };
  auto explained_far = [&](int i) {
    const Line& l0 = P.u[i] <= p0.x() ? L0 : R0;
    return explained_at(i) || l0.dist(P.u[i], P.v[i]) <= D(p_.explain_tol_px);
  };
  const double share = share_in(P, -1e9, 1e9, explained_far);
  const double local = share_in(P, p0.x() - W, p0.x() + W, explained_at);
  if (share < D(p_.min_explained)) {
    out.reason = "shape does not fit";
    return false;
  }
  if (local < D(p_.min_explained_local)) {
    out.reason = "stray points at the joint";
    return false;
  }
  const double d = D(p_.p12_distance_px);
  out.points.set("p0", p0);
  out.points.set("p1", p0 - d * L.dir());
  out.points.set("p2", p0 + d * R.dir());
  out.seam_px = p0;
  const Line* lines[2] = {&L, &R};
  const int mins[2] = {min_pts, min_pts};
  const double ang = (L.angle() - R.angle()) / kDeg;
  const double c_ang = clamp01((ang - D(p_.min_angle_between_lines_deg)) /
                               std::max(1e-6, static_cast<double>(p_.min_angle_between_lines_deg)));
  out.confidence = fit_confidence(lines, 2, mins, p_, share) * (0.5 + 0.5 * c_ang);
  return true;
}

// ---------------------------------------------------------------------------------------
// lap: the top sheet's edge on the lower plate: two nearly parallel lines with a step.

}  // namespace seamtrack::extract
