// The lap joint model: the upper sheet's edge and the root on the lower plate.
// See include/seamtrack/extract/features.hpp and docs/extraction-features.md.
//
// Image conventions: u is the column (the stripe runs along u), v the row (down); larger v is
// farther from the camera (deeper). "left" / "_l" always means the smaller u (image left).
#include "fit.hpp"

namespace seamtrack::extract {

using namespace detail;

bool FeatureExtractor::lap(int n, JointFeatures& out) {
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
  const double W = p_.local_fit_px, cm = D(p_.corner_margin_px);
  const double us0 = 0.5 * (P.u[k - 1] + P.u[k]);
  Vec2 root, edge;
  bool face_seen = false;
  Line F;
  bool upper_left = true;
  int edge_iu = -1, edge_il = -1;  // the last point before and the first after the edge
  double edge_gap = 0;             // columns missing at a hidden edge (its uncertainty)
  double face_halo = 0;            // a face seen edge-on: its smeared columns reach this far
  // With the frame (and a step tall enough to hold face rows clear of the plates' blur):
  // the corner from the image, else from the centre line alone.
  bool use_img = !img_.empty() && line_ != nullptr;
  // Face rows lie this far (px) inside the two plates' lines, clear of their stripes' blur:
  // a wide (saturated) stripe's flanks reach farther than kRowMargin.
  double row_margin = kRowMargin;
  if (use_img) {
    for (int i = 0; i < n; ++i) fu[i] = D(line_->stripe_width[at(static_cast<int>(P.u[i]))]);
    std::nth_element(fu, fu + n / 2, fu + n);
    row_margin = std::max(kRowMargin, 0.5 * fu[n / 2] + 2.0);
  }
  FittedLine face_img;
  static constexpr const char* kNoFaceRows = "no face rows";
  auto lap_image_corner = [&](const Line& up, const Line& lo, bool up_left, double u_up_end,
                              double u_lo_end) -> const char* {
    const GrayView& g = img_;
    const int dir_up = up_left ? -1 : 1;  // the upper segment lies on this side of its end
    const int dir_lo = -dir_up;
    const int ue_up = iround_d(u_up_end), ue_lo = iround_d(u_lo_end);
    const int a_up = std::min(ue_up + dir_up * 10, ue_up + dir_up * 30), b_up = std::max(ue_up + dir_up * 10, ue_up + dir_up * 30);
    const int a_lo = std::min(ue_lo + dir_lo * 10, ue_lo + dir_lo * 30), b_lo = std::max(ue_lo + dir_lo * 10, ue_lo + dir_lo * 30);
    const double bg = 0.5 * (local_bg(g, up, a_up, b_up) + local_bg(g, lo, a_lo, b_lo));
    const double ref = std::min(line_peak(g, up, a_up, b_up), line_peak(g, lo, a_lo, b_lo)) - bg;
    if (ref < 20) return "edge not seen";
    const double ua = std::min(u_up_end, u_lo_end) - 8, ub = std::max(u_up_end, u_lo_end) + 8;
    const double uc = 0.5 * (u_up_end + u_lo_end);
    const double v0 = std::min(up.v(uc), lo.v(uc)) + row_margin, v1 = std::max(up.v(uc), lo.v(uc)) - row_margin;
    constexpr int kMaxRows = 64;
    double cu[kMaxRows], cv[kMaxRows];
    int rows = 0, lit = 0, dark = 0;
    for (int v = iceil_d(v0); v <= ifloor_d(v1) && rows < kMaxRows; ++v, ++rows) {
      double c[4];
      const int nr = row_ridges(g, v, ifloor_d(ua), iceil_d(ub), bg, 0.5 * ref, 16, c, 4);
      double mx = 0;
      for (int u = std::max(0, ifloor_d(ua)); u <= std::min(g.width - 1, iceil_d(ub)); ++u) mx = std::max(mx, px(g, u, v) - bg);
      if (nr == 1) {
        cu[lit] = c[0];
        cv[lit] = v;
        ++lit;
      } else if (nr == 0 && mx < 0.5 * ref) {
        ++dark;
      }
    }
    if (rows < 1) return kNoFaceRows;  // the stripes' blur fills the step: centre line only
    if (lit == rows) {
      // The face is seen: its rows' centres, along the plates' normal.
      Vec2 mid;
      double s_meas = 0;
      fit_u_of_v(cu, cv, lit, mid, s_meas);
      if (!face_foot(lo.uc, lo.a, lo.b, mid, root) || !face_foot(up.uc, up.a, up.b, mid, edge)) return "edge not seen";
      const double dv = root.y() - edge.y();
      if (std::abs(dv) < 1) return "edge not seen";
      const double s_mod = (root.x() - edge.x()) / dv;
      if (lit >= 3 && std::abs(s_meas - s_mod) > 0.25) return "edge not seen";  // not along the normal
      if (std::min(root.x(), edge.x()) < ua || std::max(root.x(), edge.x()) > ub) return "edge not seen";
      face_seen = true;
      face_img = face_fitted(edge, root, lit);
      return nullptr;
    }
    if (dark != rows) return "edge not seen";  // neither a face nor a clean shadow
    // The face is hidden: the upper segment ends at the top edge; the root lies below it.
    double eu = 0, sig = 0;
    if (!cap_end(g, up, u_up_end, dir_up, bg, -dir_up * 1e9, eu, sig) && !cap_end_rows(g, up, u_up_end, dir_up, eu, sig)) return "edge not seen";
    edge = Vec2(eu, up.v(eu));
    if (!face_foot(lo.uc, lo.a, lo.b, edge, root)) return "edge not seen";
    // The lower plate is hidden from the root to where it is seen again (the sheet's shadow):
    // its segment must not reach past the root.
    double su = 0, ssig = 0;
    if (cap_end(g, lo, u_lo_end, dir_lo, bg, -dir_lo * 1e9, su, ssig)) {
      if ((su - root.x()) * dir_lo < -1.0) return "edge not seen";
    } else if ((u_lo_end - root.x()) * dir_lo < -2.5) {
      return "edge not seen";
    }
    face_seen = false;
    return nullptr;
  };
  // The face through the point where the centre line between iu and il crosses half way
  // between the two plate lines; root and edge along the plates' normal from it, both within
  // the points' columns (one column of slack).
  auto face_at_mid = [&](const Line& up, const Line& lo, int iu, int il, Vec2& root_out, Vec2& edge_out) {
    // Only a face seen edge-on: few columns, and wide ones (the face's rows smeared into
    // them), at least twice the stripe's usual width. A stray run (a reflection, a ghost
    // line) between the levels has the stripe's own width.
    if (line_ == nullptr || line_->stripe_width.size() != line_->v.size() || P.u[il] - P.u[iu] > 12) return false;
    for (int i = 0; i < n; ++i) fu[i] = D(line_->stripe_width[at(static_cast<int>(P.u[i]))]);
    std::nth_element(fu, fu + n / 2, fu + n);
    const double w_med = fu[n / 2];
    int wide = 0;
    for (int i = iu + 1; i < il; ++i) {
      if (D(line_->stripe_width[at(static_cast<int>(P.u[i]))]) >= 2 * w_med) ++wide;
    }
    if (!(w_med > 0) || 2 * wide < il - iu - 1) return false;
    for (int i = iu; i < il; ++i) {
      const double f0 = P.v[i] - 0.5 * (up.v(P.u[i]) + lo.v(P.u[i]));
      const double f1 = P.v[i + 1] - 0.5 * (up.v(P.u[i + 1]) + lo.v(P.u[i + 1]));
      if (f0 == f1 || f0 * f1 > 0) continue;
      const double t = f0 / (f0 - f1);
      const Vec2 q(P.u[i] + t * (P.u[i + 1] - P.u[i]), 0.5 * (up.v(P.u[i]) + lo.v(P.u[i])));
      if (!face_foot(lo.uc, lo.a, lo.b, q, root_out) || !face_foot(up.uc, up.a, up.b, q, edge_out)) return false;
      return std::min(root_out.x(), edge_out.x()) >= P.u[iu] - 1 && std::max(root_out.x(), edge_out.x()) <= P.u[il] + 1;
    }
    return false;
  };
  for (int pass = 0; pass < 2; ++pass) {
    if (angle_deg(L, R) > D(p_.lap_max_angle_deg)) {
      out.reason = "lines not parallel";
      return false;
    }
    const double us = pass == 0 ? us0 : edge.x();
    if (pass == 0) {
      // The rough lines span whole segments; a bent or perspective-curved stripe leaves their
      // ends off them. Refit each on a window next to the split first (kept when they fit).
      const Line rl = L, rr = R;
      Line l2, r2;
      if (fit_window(P, us - W, us - cm, true, min_pts, [&](int i) { return rl.dist(P.u[i], P.v[i]) <= 3 * tol; },
                     fu, fv, m, tol, l2) &&
          fit_window(P, us + cm, us + W, false, min_pts, [&](int i) { return rr.dist(P.u[i], P.v[i]) <= 3 * tol; },
                     fu, fv, m, tol, r2)) {
        L = l2;
        R = r2;
      }
    }
    const double step = R.v(us) - L.v(us);  // > 0: the right part is lower (deeper)
    if (std::abs(step) < std::max(static_cast<double>(p_.lap_min_step_px), 2 * tol)) {
      out.reason = "no step found";
      return false;
    }
    upper_left = step > 0;
    if (pass == 0 && std::abs(step) < 2 * kRowMargin + 2) use_img = false;  // no face rows
    out.lines.clear();
    out.lines.set("upper", to_fitted(upper_left ? L : R));
    out.lines.set("lower", to_fitted(upper_left ? R : L));
    // The edge lies between the left line's last inlier and the right line's first one
    // (three in a row, so that a stray point does not count), near the split.
    auto inl = [&](const Line& l, int i) { return i >= 0 && i < n && l.dist(P.u[i], P.v[i]) <= tol; };
    int il = -1, iu = -1;
    for (int i = 0; i + 2 < n; ++i) {
      if (P.u[i] < us - W) continue;
      if (inl(R, i) && inl(R, i + 1) && inl(R, i + 2)) {
        il = i;
        break;
      }
    }
    if (il < 0) {
      out.reason = "edge not seen";
      return false;
    }
    for (int i = il - 1; i >= 2; --i) {
      if (inl(L, i) && inl(L, i - 1) && inl(L, i - 2)) {
        iu = i;
        break;
      }
    }
    if (iu < 0) {
      out.reason = "edge not seen";
      return false;
    }
    edge_iu = iu;
    edge_il = il;
    // The edge zone is compact: no hole in it wider than max_edge_gap_px (with the image: than
    // the corner's blurred columns, which the centre line may refuse as too wide).
    // A lit face seen edge-on is refused column by column as too wide: up to twice that
    // when the face rows are measured in the image.
    const double max_hole = use_img ? std::max(p_.max_edge_gap_px, 2 * kCornerBlurPx)
                            : !img_.empty() ? std::max(p_.max_edge_gap_px, kCornerBlurPx)
                                            : p_.max_edge_gap_px;
    for (int i = iu + 1; i <= il; ++i) {
      if (P.u[i] - P.u[i - 1] - 1 > max_hole) {
        out.reason = "edge not seen";
        return false;
      }
    }
    const Line& up = upper_left ? L : R;
    const Line& lo = upper_left ? R : L;
    if (use_img) {
      const double u_up_end = upper_left ? P.u[iu] : P.u[il];
      const double u_lo_end = upper_left ? P.u[il] : P.u[iu];
      if (pass == 0) {
        // Rough, for the refinement windows only.
        const double ue = 0.5 * (P.u[iu] + P.u[il]);
        edge = Vec2(ue, up.v(ue));
        root = Vec2(ue, lo.v(ue));
      } else {
        const char* why = lap_image_corner(up, lo, upper_left, u_up_end, u_lo_end);
        if (why == kNoFaceRows) {
          use_img = false;
        } else if (why != nullptr) {
          out.reason = why;
          return false;
        }
      }
    }
    if (!use_img) {
    // Points between the two: the edge face when they step monotonically from one line to
    // the other.
    const int nb = il - iu - 1;
    bool mono = nb >= 1;
    for (int i = iu + 1; i < il && mono; ++i) {
      const double vu = up.v(P.u[i]), vl = lo.v(P.u[i]);
      const double lo_v = std::min(vu, vl) + 0.5 * tol, hi_v = std::max(vu, vl) - 0.5 * tol;
      if (P.v[i] < lo_v || P.v[i] > hi_v) mono = false;
      if (i > iu + 1 && (P.v[i] - P.v[i - 1]) * (vl - vu) * (upper_left ? 1 : -1) <= 0) mono = false;
    }
    face_seen = false;
    Vec2 model_root;
    if (mono && nb >= 2 && ols(P.u + iu + 1, P.v + iu + 1, nullptr, nb, F) &&
        std::abs(F.angle() - up.angle()) > 30 * kDeg && cross(F, lo, root) && cross(F, up, edge) &&
        root.x() >= P.u[iu] - 1 && root.x() <= P.u[il] + 1) {
      // A face runs along the plates' normal: the fitted one must agree with that direction.
      if (!face_foot(lo.uc, lo.a, lo.b, edge, model_root) ||
          std::abs(model_root.x() - root.x()) > 2.0) {
        out.reason = "edge not seen";
        return false;
      }
      face_seen = true;
    } else if (mono && nb >= 2 && face_at_mid(up, lo, iu, il, root, edge)) {
      // A face seen nearly edge-on (its columns wide, their centres smeared along it): the
      // face through where the centre line crosses half way between the two levels, along
      // the plates' normal. Its smeared columns are explained as the face.
      face_seen = false;
      face_halo = 0.5 * (P.u[il] - P.u[iu]) + 0.5;
    } else if (mono && nb == 1) {
      // One point of the face: the face through it along the plates' normal. It must sit
      // right between the two segments, and the face through it must meet both there.
      const Vec2 q(P.u[iu + 1], P.v[iu + 1]);
      if (P.u[iu + 1] - P.u[iu] > 2 || P.u[il] - P.u[iu + 1] > 2 ||
          !face_foot(lo.uc, lo.a, lo.b, q, root) || !face_foot(up.uc, up.a, up.b, q, edge) ||
          std::min(root.x(), edge.x()) < P.u[iu] - 0.5 || std::max(root.x(), edge.x()) > P.u[il] + 0.5) {
        out.reason = "edge not seen";
        return false;
      }
    } else if (nb > 0) {
      out.reason = "edge not seen";  // stray points at the edge: no face, no clean step
      return false;
    } else {
      // Face hidden: the top edge is where the upper segment ends and the lower one begins
      // (the same image point); the root lies below it along the plates' normal.
      const double gap = P.u[il] - P.u[iu] - 1;
      if (gap > max_hole) {
        out.reason = "edge not seen";
        return false;
      }
      edge_gap = gap;
      const double ue = 0.5 * (P.u[iu] + P.u[il]);
      edge = Vec2(ue, up.v(ue));
      // With the frame: the upper segment's end measured in the image (the lower plate's
      // stripe is often shadowed short of the root, so the midpoint of the two ends is not
      // the edge). Without it (or when that fails) a gap wider than max_edge_gap_px is refused.
      double eu = 0, sig = 0;
      if (!img_.empty() &&
          cap_end_rows(img_, up, upper_left ? P.u[iu] : P.u[il], upper_left ? -1 : 1, eu, sig) &&
          std::abs(eu - ue) <= gap + 3) {
        edge = Vec2(eu, up.v(eu));
        edge_gap = 0;
      } else if (gap > p_.max_edge_gap_px) {
        out.reason = "edge not seen";
        return false;
      }
      if (!face_foot(lo.uc, lo.a, lo.b, edge, root)) {
        out.reason = "edge not seen";
        return false;
      }
    }
    }  // centre line only
    if (pass == 1) break;
    // Refine both lines on windows next to the edge, each on its own side.
    const Line rl = L, rr = R;
    const double ul = std::min(edge.x(), root.x()), ur = std::max(edge.x(), root.x());
    const double ulast = P.u[iu], ufirst = P.u[il];
    // With the image, the corner's blurred columns (both sides) stay out of the plate fits.
    const double ml = use_img ? std::max(cm, static_cast<double>(kCornerBlurPx)) : cm;
    const double ul_end = use_img ? std::min(ul, ulast) - ml : std::min(ul - cm, static_cast<double>(ulast));
    const double ur_beg = use_img ? std::max(ur, ufirst) + ml : std::max(ur + cm, static_cast<double>(ufirst));
    const bool ok =
        fit_window(P, ul_end - W, ul_end, true, min_pts,
                   [&](int i) { return rl.dist(P.u[i], P.v[i]) <= 3 * tol; }, fu, fv, m, tol, L) &&
        fit_window(P, ur_beg, ur_beg + W, false, min_pts,
                   [&](int i) { return rr.dist(P.u[i], P.v[i]) <= 3 * tol; }, fu, fv, m, tol, R);
    if (!ok) {
      out.reason = "too few points";
      return false;
    }
  }
  const Line& up = upper_left ? L : R;
  const Line& lo = upper_left ? R : L;
  out.lines.clear();
  out.lines.set("upper", to_fitted(up));
  out.lines.set("lower", to_fitted(lo));
  if (face_seen) out.lines.set("face", use_img ? face_img : to_fitted(F));
  if (L.rms > D(p_.max_line_rms_px) || R.rms > D(p_.max_line_rms_px)) {
    out.reason = "residual too large";
    return false;
  }
  const double ue = edge.x();
  // Points between the two levels next to the edge: the face (with the image: its blurred
  // columns, about 3 px either side of it).
  const double bz = std::max(use_img && face_seen ? 4.0 : 1.0, face_halo);
  int explained = 0;
  for (int i = 0; i < n; ++i) {
    const double u = P.u[i], v = P.v[i];
    const Line& l = i <= edge_iu ? L : R;  // each segment against its own line (an end's blur may pass ue)
    const bool between = u >= std::min(ue, root.x()) - bz && u <= std::max(ue, root.x()) + bz &&
                         v >= std::min(up.v(u), lo.v(u)) - tol && v <= std::max(up.v(u), lo.v(u)) + tol;
    if (l.dist(u, v) <= explain_tol(std::abs(u - ue)) || between) ++explained;
  }
  const double share = static_cast<double>(explained) / n;
  const double local = share_in(P, ue - W, ue + W, [&](int i) {
    const double u = P.u[i], v = P.v[i];
    const Line& l = i <= edge_iu ? L : R;
    const bool between = u >= std::min(ue, root.x()) - bz && u <= std::max(ue, root.x()) + bz &&
                         v >= std::min(up.v(u), lo.v(u)) - tol && v <= std::max(up.v(u), lo.v(u)) + tol;
    return l.dist(u, v) <= explain_tol(std::abs(u - ue)) || between;
  });
  // Right at the edge nothing may be unexplained: a stray run there can fake a step.
  const double near_px = D(p_.edge_zone_px);
  const double near = share_in(P, std::min(ue, root.x()) - near_px, std::max(ue, root.x()) + near_px,
                               [&](int i) {
    const double u = P.u[i], v = P.v[i];
    const Line& l = i <= edge_iu ? L : R;
    const bool between = u >= std::min(ue, root.x()) - bz && u <= std::max(ue, root.x()) + bz &&
                         v >= std::min(up.v(u), lo.v(u)) - tol && v <= std::max(up.v(u), lo.v(u)) + tol;
    return l.dist(u, v) <= 2 * tol || between;
  });
  if (share < D(p_.min_explained)) {
    out.reason = "shape does not fit";
    return false;
  }
  if (local < D(p_.min_explained_local) || near < D(p_.min_explained_edge)) {
    out.reason = "stray points at the joint";
    return false;
  }
  // Both segments are seen next to the edge (not an edge inferred across a hole), without
  // holes (removed jumping points count) close to it, and each fits its line there as well
  // as it does farther away (a stray run that continues a segment to a false edge does not).
  const double ea = std::min(ue, root.x()), eb = std::max(ue, root.x());
  if (coverage(P, ea - near_px, ea) < 0.6 || coverage(P, eb, eb + near_px) < 0.6) {
    out.reason = "edge not seen";
    return false;
  }
  for (int i = 1; i < n; ++i) {
    if (P.u[i] < ea - 0.5 * near_px || P.u[i - 1] > eb + 0.5 * near_px) continue;
    if (i > edge_iu && i <= edge_il) continue;  // the edge zone itself (checked above)
    if (P.u[i] - P.u[i - 1] - 1 > p_.max_edge_gap_px) {
      out.reason = "edge not seen";
      return false;
    }
  }
  {
    const double lim = std::max(2.5 * std::max(L.rms, R.rms), 0.6);
    double s2l = 0, s2r = 0;
    int cl = 0, cr = 0;
    const double blur = std::max(use_img ? static_cast<double>(kCornerBlurPx) : 0.0, face_halo);
    for (int i = 0; i < n; ++i) {
      if (i <= edge_iu && P.u[i] >= ea - 0.5 * near_px && P.u[i] < ea - blur) {
        const double d = L.dist(P.u[i], P.v[i]);
        s2l += d * d;
        ++cl;
      } else if (i >= edge_il && P.u[i] > eb + blur && P.u[i] <= eb + 0.5 * near_px) {
        const double d = R.dist(P.u[i], P.v[i]);
        s2r += d * d;
        ++cr;
      }
    }
    if ((cl > 0 && std::sqrt(s2l / cl) > lim) || (cr > 0 && std::sqrt(s2r / cr) > lim)) {
      out.reason = "stray points at the joint";
      return false;
    }
  }
  const double d = D(p_.p12_distance_px);
  const double away = upper_left ? -1.0 : 1.0;  // from the step onto the upper sheet
  out.points.set("p0", root);
  out.points.set("p1", edge + away * d * up.dir());
  out.points.set("p2", root - away * d * lo.dir());
  out.points.set("edge", edge);
  out.seam_px = root;
  const Line* lines[2] = {&L, &R};
  const int mins[2] = {min_pts, min_pts};
  const double step = std::abs(lo.v(ue) - up.v(ue));
  const double c_step = clamp01((step - D(p_.lap_min_step_px)) / std::max(1e-6, static_cast<double>(p_.lap_min_step_px)));
  // A hidden edge between columns that are missing is that much less certain.
  const double c_edge = face_seen ? 1.0 : std::max(0.5, 1.0 - 0.15 * edge_gap);
  out.confidence = fit_confidence(lines, 2, mins, p_, share) * (0.5 + 0.5 * c_step) * c_edge;
  return true;
}

// ---------------------------------------------------------------------------------------
// butt: square edges with a gap; the stripe dips into it (or has a hole there).

}  // namespace seamtrack::extract
