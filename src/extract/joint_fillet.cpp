// The fillet joint model (MULTI §3.1.1): two legs meeting at an inside corner. It searches,
// then chooses: every place where the stripe turns toward the deeper side (at two scales) and
// every step in it is a candidate; each is refined (robust legs fitted away from the corner,
// the corner from their intersection, or the deeper end of a step at the root), checked and
// scored against the template (turn, leg length, straightness, the points explained next to
// it); the best is the answer when its score beats the runner-up's by min_score_margin.
// Without a sensor model (or params.deeper) both mountings are tried: the deeper side is
// +v or -v.
// See include/seamtrack/extract/features.hpp and docs/extraction-features.md.
//
// Image conventions: u is the column (the stripe runs along u), v the row (down); with the
// reference mounting larger v is farther from the camera (deeper). "left" / "_l" always means
// the smaller u (image left).
#include "fit.hpp"

namespace seamtrack::extract {

using namespace detail;

namespace {

constexpr int kMaxCandidates = 8;  // per mounting
constexpr int kScales[2] = {25, 120};  // points per window of the turn detector
constexpr int kLegBreak = 12;          // this many unexplained points in a row end a leg
constexpr double kGlareEdgePx = 15;    // columns next to a stripe's end in glare: centres shifted

struct Candidates {
  int k[kMaxCandidates];
  double turn[kMaxCandidates];
  int n = 0;
  double most_negative = 0;  // the strongest turn the other way (an outside corner), rad

  // Adds index k with turn t: merged with a candidate within `near` points (the stronger
  // stays), else kept if there is room or it beats the weakest.
  void add(int idx, double t, int near) {
    for (int j = 0; j < n; ++j) {
      if (std::abs(k[j] - idx) <= near) {
        if (t > turn[j]) {
          k[j] = idx;
          turn[j] = t;
        }
        return;
      }
    }
    if (n < kMaxCandidates) {
      k[n] = idx;
      turn[n++] = t;
      return;
    }
    int w = 0;
    for (int j = 1; j < n; ++j) w = turn[j] < turn[w] ? j : w;
    if (t > turn[w]) {
      k[w] = idx;
      turn[w] = t;
    }
  }
};

// The turn of the stripe at point k (between k - 1 and k) at window w: the angle of the
// least-squares line of the w points before minus that of the w points after (positive: an
// inside corner, the stripe turning toward smaller v); false when a side has too few points
// or spans a long hole.
bool turn_at(const Pts& P, const double* mom, int k, int w, double& t) {
  const int a = std::max(0, k - w), b = std::min(P.n, k + w);
  const int need = std::max(8, w / 2);
  if (k - a < need || b - k < need) return false;
  if (P.u[k - 1] - P.u[a] > 3.0 * w || P.u[b - 1] - P.u[k] > 3.0 * w) return false;
  Line l, r;
  if (!range_line(P, mom, a, k, l) || !range_line(P, mom, k, b, r)) return false;
  t = l.angle() - r.angle();
  return true;
}

// Every place the stripe turns toward the deeper side by at least min_turn (local maxima of
// the turn at two scales), and every step in it (a jump between neighbours) where the two
// sides turn that way. tmp: n doubles of scratch.
void find_candidates(const Pts& P, const double* mom, const FeatureParams& p, double min_turn,
                     double* tmp, Candidates& c) {
  for (const int w : kScales) {
    for (int k = 0; k < P.n; ++k) {
      double t = 0;
      tmp[k] = turn_at(P, mom, k, w, t) ? t : 0.0;
      c.most_negative = std::min(c.most_negative, tmp[k]);
    }
    const int half = std::max(4, w / 2);
    for (int k = 1; k < P.n; ++k) {
      if (tmp[k] < min_turn) continue;
      bool peak = true;
      for (int j = std::max(0, k - half); j < std::min(P.n, k + half + 1) && peak; ++j) {
        peak = tmp[j] < tmp[k] || (tmp[j] == tmp[k] && j >= k);
      }
      if (peak) c.add(k, tmp[k], half);
    }
  }
  // Steps: a jump between neighbours no higher than the template's root step.
  for (int k = 1; k < P.n; ++k) {
    const double du = P.u[k] - P.u[k - 1], dv = std::abs(P.v[k] - P.v[k - 1]);
    if (dv <= D(p.jump_tol_px) + D(p.jump_slope) * du || dv > D(p.fillet_max_step_px)) continue;
    double t = 0;
    if (turn_at(P, mom, k, kScales[0], t) && t >= min_turn) c.add(k, t, 2);
  }
}

struct Corner {
  Line L, R;
  Vec2 p0 = Vec2::Zero();
  bool stepped = false;
  double turn_deg = 0, leg_l = 0, leg_r = 0, local = 0, round_px = 0, glare_px = 0, score = 0;
  double l_end = 0, r_start = 0;  // where the legs' stripes end next to the corner
  const char* reason = "";
};

// The extent of a leg's stripe: from index i0 (inside the leg's fit window) walking in
// direction dir (+1 toward larger u), the u of the last point the leg explains before
// kLegBreak unexplained points in a row or a hole wider than max_hole columns.
// i0 itself need not be explained: the walk starts at the first explained point from i0 on
// (none: the u of i0).
template <class Explained>
double leg_end(const Pts& P, int i0, int dir, double max_hole, Explained explained) {
  int i = i0;
  while (i >= 0 && i < P.n && !explained(i) && std::abs(i - i0) < kLegBreak) i += dir;
  if (i < 0 || i >= P.n || !explained(i)) return P.u[i0];
  double last = P.u[i];
  int miss = 0;
  for (; i >= 0 && i < P.n; i += dir) {
    if (std::abs(P.u[i] - last) > max_hole + miss) break;
    if (explained(i)) {
      last = P.u[i];
      miss = 0;
    } else if (++miss >= kLegBreak) {
      break;
    }
  }
  return last;
}

// The index of the first point with u >= x (P.n when none).
int first_at(const Pts& P, double x) {
  int lo = 0, hi = P.n;
  while (lo < hi) {
    const int mid = (lo + hi) / 2;
    if (P.u[mid] < x) lo = mid + 1; else hi = mid;
  }
  return lo;
}

// Refines and scores candidate k (the corner between points k - 1 and k).
// The share of the image along line l over columns [a, b] that is saturated (the brightest
// pixel within 3 rows of the line at or above kSatGray): a stretch of stripe lost in arc glare,
// not a stretch where the plates are missing. dir: -1 when the points were mirrored (v -> -v).
double saturated_along(const GrayView& g, const Line& l, double a, double b, int dir) {
  int n = 0, sat = 0;
  for (int u = static_cast<int>(std::ceil(a)); u <= static_cast<int>(std::floor(b)); u += 2) {
    if (u < 0 || u >= g.width) continue;
    const int vc = static_cast<int>(std::lround(dir * l.v(u)));
    int mx = 0;
    for (int v = std::max(0, vc - 3); v <= std::min(g.height - 1, vc + 3); ++v) mx = std::max(mx, static_cast<int>(g.at(u, v)));
    ++n;
    sat += mx >= kSatGray ? 1 : 0;
  }
  return n > 0 ? static_cast<double>(sat) / n : 0.0;
}

// Where a leg's stripe really ends in the image: from its last centre-line point u_from
// along the leg's line in direction step (+1: toward larger u), while the brightest pixel
// within 4 rows of the line stays above frac of the leg's own peak there (two dimmer columns
// in a row end it), at most max_px columns. The centre line can stop short of a step: its cold
// search skips the columns next to one (a step costs more than a few skipped groups), so at
// test100's stepped root it ended 24 columns early.
double image_end(const GrayView& g, const Line& l, double u_from, int step, int dir, double max_px,
                 double frac = 0.5) {
  auto peak_at = [&](int u) {
    if (u < 0 || u >= g.width) return -1;
    const int vc = static_cast<int>(std::lround(dir * l.v(u)));
    int mx = 0;
    for (int v = std::max(0, vc - 4); v <= std::min(g.height - 1, vc + 4); ++v) mx = std::max(mx, static_cast<int>(g.at(u, v)));
    return mx;
  };
  const int u0 = static_cast<int>(std::lround(u_from));
  int ref = 0;
  for (int k = 0; k < 5; ++k) ref = std::max(ref, peak_at(u0 - step * k));
  if (ref <= 0) return u_from;
  int last = u0, miss = 0;
  for (int k = 1; k <= static_cast<int>(max_px); ++k) {
    const int pk = peak_at(u0 + step * k);
    if (pk < 0) break;
    if (pk >= frac * ref) {
      last = u0 + step * k;
      miss = 0;
    } else if (++miss >= 2) {
      break;
    }
  }
  return last;
}

Corner refine(const Pts& P, int k, const FeatureParams& p, const GrayView& img, int dir, double* fu, double* fv,
              std::uint8_t* m) {
  const bool have_frame = !img.empty();
  Corner c;
  const double tol = D(p.inlier_tol_px), W = p.local_fit_px, cm = D(p.corner_margin_px);
  const int min_pts = std::max(3, p.min_points_per_line);
  const double min_turn = D(p.min_angle_between_lines_deg) * kDeg;
  const double etol = D(p.explain_tol_px);
  auto explain_tol = [&](double du) { return etol + kBendPerPx * du; };
  const double uk = 0.5 * (P.u[k - 1] + P.u[k]);
  // Rough legs next to the candidate; the margin left out at the corner grows until both
  // legs are straight there (a rounded or flat-bottomed root).
  const double margins[3] = {cm, 4 * cm, 12 * cm};
  auto all = [](int) { return true; };
  bool straight = false;
  double margin = cm;
  for (const double mg : margins) {
    if (!fit_window(P, uk - mg - W, uk - mg, true, min_pts, all, fu, fv, m, tol, c.L) ||
        !fit_window(P, uk + mg, uk + mg + W, false, min_pts, all, fu, fv, m, tol, c.R)) {
      continue;
    }
    margin = mg;
    if (c.L.inlier_share() >= 0.8 && c.R.inlier_share() >= 0.8) {
      straight = true;
      break;
    }
  }
  if (!c.L.ok || !c.R.ok || c.L.n < min_pts || c.R.n < min_pts) {
    c.reason = "too few points";
    return c;
  }
  if (!straight) {
    c.reason = "legs not straight";
    return c;
  }
  for (int pass = 0; pass < 2; ++pass) {
    const double turn = c.L.angle() - c.R.angle();
    c.turn_deg = turn / kDeg;
    if (turn < min_turn) {
      c.reason = turn < -min_turn ? "not an inside corner" : "lines nearly parallel";
      return c;
    }
    if (c.turn_deg > D(p.fillet_max_angle_deg)) {
      c.reason = "legs fold back";
      return c;
    }
    Vec2 x;
    if (!cross(c.L, c.R, x, min_turn)) {
      c.reason = "lines nearly parallel";
      return c;
    }
    // Each leg's stripe: where it ends at the corner and how far it reaches outward.
    const Line L = c.L, R = c.R;
    auto by_l = [&](int i) { return L.dist(P.u[i], P.v[i]) <= explain_tol(std::abs(P.u[i] - x.x())); };
    auto by_r = [&](int i) { return R.dist(P.u[i], P.v[i]) <= explain_tol(std::abs(P.u[i] - x.x())); };
    // Start inside each leg's fit window, at its middle (leg_end walks from there to the
    // first point the leg explains), never past the corner: across a hole the next point
    // may be the other leg's.
    const double ca = std::min(uk, x.x()) - margin, cb = std::max(uk, x.x()) + margin;
    const int il = std::max(0, std::min({P.n - 1, first_at(P, ca - 0.5 * W), first_at(P, ca) - 1}));
    const int ir = std::max(0, std::min(P.n - 1, std::max(first_at(P, cb + 0.5 * W), first_at(P, cb))));
    const double hole = D(p.fillet_max_round_px);
    double l_end = leg_end(P, il, +1, hole, by_l);
    const double l_far = leg_end(P, il, -1, hole, by_l);
    double r_start = leg_end(P, ir, -1, hole, by_r);
    const double r_far = leg_end(P, ir, +1, hole, by_r);
    // A clean corner: the legs' stripes end at the intersection (each explains the other's
    // first few points, where the two lines are still close); a step at the root: one leg's
    // stripe runs on past the intersection and ends at a jump to the other.
    const double overlap = etol / std::max(0.05, std::sin(turn)) + 4;
    c.stepped = l_end > x.x() + overlap || r_start < x.x() - overlap;
    // The corner lost in arc glare: both legs end short of their crossing, and the image is
    // saturated along them from their ends to it. The legs' crossing is the corner (the plates
    // do not end there: their stripe is drowned), up to fillet_max_glare_px from either end.
    bool glare = false;
    if (have_frame && l_end < x.x() + overlap && r_start > x.x() - overlap &&
        r_start - l_end > D(p.edge_zone_px) && x.x() - l_end <= D(p.fillet_max_glare_px) &&
        r_start - x.x() <= D(p.fillet_max_glare_px)) {
      glare = saturated_along(img, L, l_end + 2, std::max(l_end + 2, x.x()), dir) >= 0.8 &&
              saturated_along(img, R, std::min(r_start - 2, x.x()), r_start - 2, dir) >= 0.8;
      if (glare) c.stepped = false;
    }
    c.glare_px = glare ? r_start - l_end : 0;
    c.l_end = l_end;
    c.r_start = r_start;
    double ul = l_end, ur = r_start;
    if (c.stepped) {
      // From the centre line alone a step at the root is the same shape as a stretch of
      // stripe shifted next to the corner (a reflection, spatter): only read with the frame.
      if (!have_frame) {
        c.reason = "step at the root (needs the frame)";
        return c;
      }
      // The break between the two pieces: where the image still shows each leg's stripe (a
      // faint end the centre line dropped counts: test105_5's curved leg fades over its last
      // 50 columns).
      const double zone = D(p.edge_zone_px);
      const double l_seen = std::min(image_end(img, L, l_end, +1, dir, 3 * zone, 0.2), r_start);
      const double r_seen = std::max(image_end(img, R, r_start, -1, dir, 3 * zone, 0.2), l_end);
      if (r_seen - l_seen > zone || r_start < l_end - 2 * overlap) {
        c.reason = "corner not seen";
        return c;
      }
      // The deeper leg's end where the image shows it (the centre line may stop short).
      const bool left_deeper = L.v(l_end) >= R.v(r_start);
      double ue = left_deeper ? l_end : r_start;
      // ... up to the other piece's first (last) centre-line point.
      if (left_deeper) {
        const int j = first_at(P, l_end + 0.5);
        const double cap = j < P.n ? P.u[j] - 1 : l_end + D(p.edge_zone_px);
        ue = std::max(l_end, std::min(image_end(img, L, l_end, +1, dir, D(p.edge_zone_px), 0.3), cap));
      } else {
        const int j = first_at(P, r_start - 0.5) - 1;
        const double cap = j >= 0 ? P.u[j] + 1 : r_start - D(p.edge_zone_px);
        ue = std::min(r_start, std::max(image_end(img, R, r_start, -1, dir, D(p.edge_zone_px), 0.3), cap));
      }
      if (left_deeper) l_end = ue; else r_start = ue;
      // The step's two sides at the break (each leg's stripe as far as the image shows it).
      const double ul_b = std::max(l_end, std::min(l_seen, r_start)), ur_b = std::min(r_start, std::max(r_seen, l_end));
      const Vec2 el(left_deeper ? l_end : ul_b, L.v(left_deeper ? l_end : ul_b));
      const Vec2 er(left_deeper ? ur_b : r_start, R.v(left_deeper ? ur_b : r_start));
      if (std::abs(el.y() - er.y()) > D(p.fillet_max_step_px)) {
        c.reason = "step at the root too high";
        return c;
      }
      c.p0 = el.y() >= er.y() ? el : er;  // the deeper end: the root
      c.round_px = 0;
    } else {
      // No long hole across the corner (not a corner extrapolated over missing stripe).
      const int j = first_at(P, x.x());
      const double before = j > 0 ? P.u[j - 1] : -1e9, after = j < P.n ? P.u[j] : 1e9;
      if (after - before > D(p.edge_zone_px) && !glare) {
        c.reason = "corner not seen";
        return c;
      }
      c.p0 = x;
      ul = std::min(l_end, x.x());
      ur = std::max(r_start, x.x());
      c.round_px = glare ? 0.0 : std::max(0.0, r_start - l_end);
      if (c.round_px > D(p.fillet_max_round_px)) {
        c.reason = "root too wide";
        return c;
      }
    }
    c.leg_l = ul - l_far;
    c.leg_r = r_far - ur;
    // A fillet's legs are the plates: a leg whose stripe goes on past its far end (it turns
    // there) is a bevel, and two of them make a groove, not a corner.
    const int jl = first_at(P, l_far) - 1, jr = first_at(P, r_far + 1);
    const bool turns_l = jl >= kLegBreak && P.u[jl] > l_far - D(p.edge_zone_px);
    const bool turns_r = P.n - jr >= kLegBreak && P.u[jr] < r_far + D(p.edge_zone_px);
    if (turns_l && turns_r) {
      c.reason = "a groove, not a corner";
      return c;
    }
    if (pass == 1) break;
    // Refit both legs on windows next to the corner (the rough ones were placed around the
    // candidate), on the points near the rough legs.
    const double a = c.stepped ? l_end : c.p0.x(), b = c.stepped ? r_start : c.p0.x();
    const bool ok =
        fit_window(P, a - margin - W, a - margin, true, min_pts,
                   [&](int i) { return L.dist(P.u[i], P.v[i]) <= 3 * tol; }, fu, fv, m, tol, c.L) &&
        fit_window(P, b + margin, b + margin + W, false, min_pts,
                   [&](int i) { return R.dist(P.u[i], P.v[i]) <= 3 * tol; }, fu, fv, m, tol, c.R);
    if (!ok) {
      c.reason = "too few points";
      return c;
    }
  }
  if (c.L.rms > D(p.max_line_rms_px) || c.R.rms > D(p.max_line_rms_px)) {
    c.reason = "residual too large";
    return c;
  }
  if (std::min(c.leg_l, c.leg_r) < D(p.fillet_min_leg_px)) {
    c.reason = "legs too short";
    return c;
  }
  // The points next to the corner: on a leg, or in a rounded root between the legs' ends
  // (inside the corner: not deeper than the legs).
  const double x0 = c.p0.x();
  const double round_a = x0 - (c.stepped ? 0 : 0.5 * c.round_px) - 1, round_b = x0 + (c.stepped ? 0 : 0.5 * c.round_px) + 1;
  auto explained_at = [&](int i) {
    const double u = P.u[i], v = P.v[i];
    const Line& l = u <= x0 ? c.L : c.R;
    if (l.dist(u, v) <= explain_tol(std::abs(u - x0))) return true;
    if (c.stepped && std::abs(u - x0) <= 3) return true;  // the step's blurred columns
    // Next to where a leg's stripe drowns in glare, the glare's slope shifts its centre.
    if (c.glare_px > 0 && (std::abs(u - c.l_end) <= kGlareEdgePx || std::abs(u - c.r_start) <= kGlareEdgePx)) return true;
    return u >= round_a && u <= round_b && c.L.depth(u, v) <= etol && c.R.depth(u, v) <= etol;
  };
  c.local = share_in(P, x0 - W - 0.5 * c.round_px, x0 + W + 0.5 * c.round_px, explained_at);
  if (c.local < D(p.min_explained_local)) {
    c.reason = "stray points at the joint";
    return c;
  }
  const double min_ang = D(p.min_angle_between_lines_deg);
  const double c_ang = clamp01((c.turn_deg - min_ang) / std::max(1e-6, D(p.fillet_full_angle_deg) - min_ang));
  const double c_sup = clamp01(std::min(c.leg_l, c.leg_r) / (2.0 * std::max(1.0, D(p.fillet_min_leg_px))));
  const double c_rms = clamp01(1.0 - std::max(c.L.rms, c.R.rms) / std::max(1e-6, D(p.max_line_rms_px)));
  const double c_loc = clamp01((c.local - D(p.min_explained_local)) / std::max(1e-6, 1.0 - D(p.min_explained_local)));
  const double c_round = clamp01(1.0 - c.round_px / (2.0 * std::max(1.0, D(p.fillet_max_round_px))));
  const double c_glare = clamp01(1.0 - 0.5 * c.glare_px / std::max(1.0, D(p.fillet_max_glare_px)));
  c.score = (0.5 + 0.5 * c_ang) * c_sup * std::sqrt(c_rms) * (0.5 + 0.5 * c_loc) *
            (c.stepped ? 0.8 : 1.0) * c_round * c_glare;
  c.reason = "";
  return c;
}

// Mirrors a line or a point of the -v mounting back into the image.
Line mirrored(Line l) {
  l.a = -l.a;
  l.b = -l.b;
  return l;
}

}  // namespace

bool FeatureExtractor::fillet(int n, JointFeatures& out) {
  const int min_pts = std::max(3, p_.min_points_per_line);
  if (n < 2 * min_pts + 1) {
    out.reason = "too few points";
    return false;
  }
  const double min_turn = D(p_.min_angle_between_lines_deg) * kDeg;
  const int fixed = deeper_sign();
  Corner best, second;
  int best_dir = 0;
  bool have_best = false, have_second = false;
  const char* first_reason = "";
  double first_turn = -1;
  double most_negative = 0;
  int scored = 0;
  for (const int dir : {1, -1}) {
    if (fixed != 0 && dir != fixed) continue;
    const Pts P = mounted(su_.data(), sv_.data(), alt_v_.data(), n, dir, mom_.data());
    Candidates cand;
    find_candidates(P, mom_.data(), p_, min_turn, fu_.data(), cand);
    most_negative = std::min(most_negative, cand.most_negative);
    for (int j = 0; j < cand.n; ++j) {
      Corner c = refine(P, cand.k[j], p_, img_, dir, fu_.data(), fv_.data(), flag_.data());
      if (c.reason[0] != '\0') {
        if (cand.turn[j] > first_turn) {
          first_turn = cand.turn[j];
          first_reason = c.reason;
        }
        continue;
      }
      if (dir < 0) {
        c.L = mirrored(c.L);
        c.R = mirrored(c.R);
        c.p0.y() = -c.p0.y();
      }
      c.score *= prior_weight(c.p0);  // the previous frames' seam point chooses
      // The same corner found from two candidates counts once.
      if (have_best && (c.p0 - best.p0).norm() <= 10) {
        if (c.score > best.score) {
          best = c;
          best_dir = dir;
        }
        continue;
      }
      if (have_second && (c.p0 - second.p0).norm() <= 10) {
        if (c.score > second.score) second = c;
        continue;
      }
      ++scored;
      if (!have_best || c.score > best.score) {
        if (have_best) {
          second = best;
          have_second = true;
        }
        best = c;
        best_dir = dir;
        have_best = true;
      } else if (!have_second || c.score > second.score) {
        second = c;
        have_second = true;
      }
    }
  }
  out.candidates = scored;
  if (have_second) {
    out.runner_up_px = second.p0;
    out.runner_up_score = second.score;
  }
  if (!have_best) {
    if (first_reason[0] != '\0') {
      out.reason = first_reason;
    } else {
      out.reason = most_negative < -min_turn ? "not an inside corner" : "lines nearly parallel";
    }
    return false;
  }
  out.deeper = best_dir;
  out.lines.set("left", to_fitted(best.L));
  out.lines.set("right", to_fitted(best.R));
  if (have_second && best.score - second.score < D(p_.min_score_margin)) {
    out.reason = "ambiguous: two corners score alike";
    return false;
  }
  const Vec2 p0 = best.p0;
  const double d = D(p_.p12_distance_px);
  out.points.set("p0", p0);
  out.points.set("p1", p0 - d * best.L.dir());
  out.points.set("p2", p0 + d * best.R.dir());
  out.seam_px = p0;
  out.confidence = best.score;
  return true;
}

}  // namespace seamtrack::extract
