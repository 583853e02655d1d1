#pragma once
// Internal to the extraction library: the robust line fitting, the split search, the model
// checks and the image measurements at corners that every joint model shares (one file per
// joint model: joint_*.cpp; the extractor's common steps: features.cpp). Not installed.
//
// Every line is a least-squares fit v = a + b (u - uc) (the centre line's noise is in v: one
// row per column), found robustly: a deterministic MSAC over point pairs, then least squares
// on the inliers, twice. No allocation, no exceptions.
#include "seamtrack/extract/features.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>

namespace seamtrack::extract::detail {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr int kRoughCap = 200;  // points for a rough (first) line fit
// Long stripes bend (lens distortion, real plates): the tolerance of the "explained" checks
// grows by this much per px of distance from the joint.
constexpr double kBendPerPx = 0.01;

inline std::size_t at(int i) { return static_cast<std::size_t>(i); }
inline double D(float x) { return static_cast<double>(x); }

// v = a + b (u - uc), fitted on n of `total` offered points, columns [umin, umax].
struct Line {
  double uc = 0, a = 0, b = 0;
  double rms = 0;  // perpendicular rms of the inliers, px
  int n = 0;
  int total = 0;
  double umin = 0, umax = 0;
  bool ok = false;

  double v(double u) const { return a + b * (u - uc); }
  double norm() const { return std::sqrt(1.0 + b * b); }
  /// Signed perpendicular distance, positive below the line (larger v = deeper).
  double depth(double u, double vv) const { return (vv - v(u)) / norm(); }
  double dist(double u, double vv) const { return std::abs(depth(u, vv)); }
  Vec2 dir() const { return Vec2(1.0, b) / norm(); }  // toward +u
  double angle() const { return std::atan(b); }
  double inlier_share() const { return total > 0 ? static_cast<double>(n) / total : 0.0; }
};

inline FittedLine to_fitted(const Line& l) {
  FittedLine f;
  f.point = Vec2(l.uc, l.a);
  f.dir = l.dir();
  f.rms_px = l.rms;
  f.n = l.n;
  f.u0 = static_cast<int>(std::floor(l.umin));
  f.u1 = static_cast<int>(std::ceil(l.umax));
  return f;
}

/// Intersection of two lines; false when their angles differ by less than min_rad.
inline bool cross(const Line& p, const Line& q, Vec2& out, double min_rad = 1e-3) {
  if (!p.ok || !q.ok || std::abs(p.angle() - q.angle()) < min_rad) return false;
  // p.a + p.b (u - p.uc) = q.a + q.b (u - q.uc)
  const double u = (q.a - p.a + p.b * p.uc - q.b * q.uc) / (p.b - q.b);
  out = Vec2(u, p.v(u));
  return std::isfinite(u);
}

/// Intersection of line l with the line through q along d (d.y() != 0 or not parallel).
inline bool cross_dir(const Line& l, const Vec2& q, const Vec2& d, Vec2& out) {
  // q + t d on l: q.y + t d.y = l.a + l.b (q.x + t d.x - l.uc)
  const double den = d.y() - l.b * d.x();
  if (!l.ok || std::abs(den) < 1e-9) return false;
  const double t = (l.v(q.x()) - q.y()) / den;
  out = q + t * d;
  return std::isfinite(t);
}

// Sums for a least-squares line, relative to a reference point (for precision).
struct Sums {
  double u0 = 0, v0 = 0;
  double n = 0, su = 0, sv = 0, suu = 0, suv = 0, svv = 0;
  double lo = std::numeric_limits<double>::max(), hi = -std::numeric_limits<double>::max();
  void add(double u, double v) {
    const double du = u - u0, dv = v - v0;
    n += 1;
    su += du;
    sv += dv;
    suu += du * du;
    suv += du * dv;
    svv += dv * dv;
    lo = std::min(lo, u);
    hi = std::max(hi, u);
  }
  bool solve(Line& l) const {
    if (n < 2) return false;
    const double cuu = suu - su * su / n, cuv = suv - su * sv / n, cvv = svv - sv * sv / n;
    if (cuu <= 1e-9) return false;
    l.b = cuv / cuu;
    l.uc = u0 + su / n;
    l.a = v0 + sv / n;
    const double sse = std::max(0.0, cvv - cuv * cuv / cuu);
    l.rms = std::sqrt(sse / n) / l.norm();
    l.n = static_cast<int>(n);
    l.umin = lo;
    l.umax = hi;
    l.ok = true;
    return true;
  }
};

/// Ordinary least squares v on u over the points with m[i] != 0 (all when m == nullptr).
inline bool ols(const double* u, const double* v, const std::uint8_t* m, int n, Line& l) {
  if (n < 1) return false;
  Sums s;
  s.u0 = u[0];
  s.v0 = v[0];
  for (int i = 0; i < n; ++i) {
    if (m == nullptr || m[i] != 0) s.add(u[i], v[i]);
  }
  return s.solve(l);
}

/// Robust line: MSAC over deterministic point pairs (i, i + n/2) and (i, i + n/4), then least
/// squares on the inliers (perpendicular distance <= tol), twice. m: scratch of n flags (the
/// final inliers).
inline bool robust_fit(const double* u, const double* v, int n, double tol, std::uint8_t* m, Line& l) {
  l = Line{};
  l.total = n;
  if (n < 2) return false;
  const double tol2 = tol * tol;
  const int stride = std::max(1, n / 160);  // score on at most ~160 points
  double best = std::numeric_limits<double>::max();
  double bu = u[0], ba = v[0], bb = 0;
  const int spans[2] = {n / 2, n / 4};
  for (const int h : spans) {
    if (h < 1) continue;
    constexpr int kCandidates = 12;
    const int room = n - h;
    for (int k = 0; k < kCandidates; ++k) {
      const int i = static_cast<int>((static_cast<long>(k) * room) / kCandidates);
      const int j = i + h;
      if (j >= n || u[j] == u[i]) continue;
      const double b = (static_cast<double>(v[j]) - v[i]) / (static_cast<double>(u[j]) - u[i]);
      const double inv = 1.0 / (1.0 + b * b);
      double cost = 0;
      for (int q = 0; q < n; q += stride) {
        const double r = v[q] - v[i] - b * (u[q] - u[i]);
        cost += std::min(r * r * inv, tol2);
      }
      if (cost < best) {
        best = cost;
        bu = u[i];
        ba = v[i];
        bb = b;
      }
    }
  }
  Line cur;
  cur.uc = bu;
  cur.a = ba;
  cur.b = bb;
  cur.ok = true;
  for (int iter = 0; iter < 3; ++iter) {
    Sums s;
    s.u0 = cur.uc;
    s.v0 = cur.a;
    const double inv = 1.0 / cur.norm();
    for (int i = 0; i < n; ++i) {
      if (std::abs(v[i] - cur.v(u[i])) * inv <= tol) s.add(u[i], v[i]);
    }
    Line next;
    if (!s.solve(next)) return false;
    cur = next;
  }
  // Final inlier flags for the returned line.
  int cnt = 0;
  const double inv = 1.0 / cur.norm();
  for (int i = 0; i < n; ++i) {
    m[i] = std::abs(v[i] - cur.v(u[i])) * inv <= tol ? 1 : 0;
    cnt += m[i];
  }
  l = cur;
  l.total = n;
  l.n = std::min(l.n, cnt);
  return l.ok;
}

inline double clamp01(double x) { return std::clamp(x, 0.0, 1.0); }


struct Pts {
  const double* u;
  const double* v;
  int n;
};

// Fits a robust line to the points i in [0, n) with pred(i); fu, fv, m: scratch.
// With cap > 0, at most about cap points are used (every k-th): for the rough first fits,
// which are refined on local windows afterwards.
template <class Pred>
bool fit_where(const Pts& p, Pred pred, double* fu, double* fv, std::uint8_t* m, double tol,
               Line& l, int cap = 0) {
  int stride = 1;
  if (cap > 0) {
    int cnt = 0;
    for (int i = 0; i < p.n; ++i) cnt += pred(i) ? 1 : 0;
    stride = std::max(1, (cnt + cap - 1) / cap);
  }
  int k = 0, seen = 0;
  for (int i = 0; i < p.n; ++i) {
    if (!pred(i)) continue;
    if (seen++ % stride != 0) continue;
    fu[k] = p.u[i];
    fv[k] = p.v[i];
    ++k;
  }
  l = Line{};
  l.total = k;
  if (k < 2) return false;
  return robust_fit(fu, fv, k, tol, m, l);
}

// Fits on the columns [u0, u1] with pred(i); widens the window (x2, x4) until it holds at
// least min_pts points. The window grows away from `anchor` (u0 or u1 stays fixed).
template <class Pred>
bool fit_window(const Pts& p, double u0, double u1, bool grow_left, int min_pts, Pred pred,
                double* fu, double* fv, std::uint8_t* m, double tol, Line& l) {
  const double w = u1 - u0;
  for (int k = 0; k < 3; ++k) {
    const double f = static_cast<double>(1 << k);
    const double a = grow_left ? u1 - w * f : u0;
    const double b = grow_left ? u1 : u0 + w * f;
    auto in = [&](int i) { return p.u[i] >= a && p.u[i] <= b && pred(i); };
    if (fit_where(p, in, fu, fv, m, tol, l) && l.n >= min_pts) return true;
  }
  return false;
}

// Sum of squared vertical residuals of the least-squares line over [i0, i1), from the
// prefix moments mom (5 per prefix: du, dv, du2, dudv, dv2 relative to the first point).
inline double sse(const double* mom, int i0, int i1) {
  const double n = i1 - i0;
  if (n < 2) return 0;
  const double* a = mom + 5 * i0;
  const double* b = mom + 5 * i1;
  const double su = b[0] - a[0], sv = b[1] - a[1], suu = b[2] - a[2], suv = b[3] - a[3],
               svv = b[4] - a[4];
  const double cuu = suu - su * su / n, cuv = suv - su * sv / n, cvv = svv - sv * sv / n;
  if (cuu <= 1e-12) return std::max(0.0, cvv);
  return std::max(0.0, cvv - cuv * cuv / cuu);
}

// Prefix moments of the points (5 per prefix: du, dv, du2, dudv, dv2 relative to the first
// point), the least-squares line of any index range in O(1).
inline void prefix_moments(const Pts& p, double* mom) {
  mom[0] = mom[1] = mom[2] = mom[3] = mom[4] = 0;
  const double u0 = p.u[0], v0 = p.v[0];
  for (int i = 0; i < p.n; ++i) {
    const double du = p.u[i] - u0, dv = p.v[i] - v0;
    double* c = mom + 5 * (i + 1);
    const double* q = mom + 5 * i;
    c[0] = q[0] + du;
    c[1] = q[1] + dv;
    c[2] = q[2] + du * du;
    c[3] = q[3] + du * dv;
    c[4] = q[4] + dv * dv;
  }
}

// Index k in [lo, n - lo] minimising SSE[0, k) + SSE[k, n): the two-line split.
inline int best_split(const Pts& p, double* mom, int lo) {
  prefix_moments(p, mom);
  int best_k = -1;
  double best = std::numeric_limits<double>::max();
  for (int k = lo; k <= p.n - lo; ++k) {
    const double s = sse(mom, 0, k) + sse(mom, k, p.n);
    if (s < best) {
      best = s;
      best_k = k;
    }
  }
  return best_k;
}

// The least-squares line v = a + b (u - uc) of the points [i0, i1) from their prefix moments
// (rms: the vertical rms of the fit); false with fewer than 3 points or no spread in u.
inline bool range_line(const Pts& p, const double* mom, int i0, int i1, Line& l) {
  const double n = i1 - i0;
  if (n < 3) return false;
  const double* a = mom + 5 * i0;
  const double* c = mom + 5 * i1;
  const double su = c[0] - a[0], sv = c[1] - a[1], suu = c[2] - a[2], suv = c[3] - a[3];
  const double cuu = suu - su * su / n;
  if (cuu <= 1e-9) return false;
  l = Line{};
  l.b = (suv - su * sv / n) / cuu;
  l.uc = p.u[0] + su / n;
  l.a = p.v[0] + sv / n;
  l.rms = std::sqrt(sse(mom, i0, i1) / n);
  l.n = l.total = i1 - i0;
  l.umin = p.u[i0];
  l.umax = p.u[i1 - 1];
  l.ok = true;
  return true;
}

// The points as one mounting sees them: dir +1 as they are, -1 mirrored (v -> -v, into alt:
// a sensor mounted the other way up), with their prefix moments in mom.
inline Pts mounted(const double* u, const double* v, double* alt, int n, int dir, double* mom) {
  if (dir < 0) {
    for (int i = 0; i < n; ++i) alt[i] = -v[i];
    v = alt;
  }
  const Pts p{u, v, n};
  prefix_moments(p, mom);
  return p;
}

// Image direction of the plates' normal (pointing deeper, +v) for plates of image slope s:
// perpendicular to them in the laser plane's metric, (u, v) scaled by (1, depth_aspect).
inline Vec2 normal_dir(double s, double depth_aspect) {
  if (depth_aspect <= 0) return Vec2(0, 1);
  const double k2 = static_cast<double>(depth_aspect) * depth_aspect;
  return Vec2(-s / k2, 1.0).normalized();
}

// Share of the points with u in [u0, u1] for which ok(i) holds (0 when there are none).
template <class F>
double share_in(const Pts& p, double u0, double u1, F ok) {
  int c = 0, t = 0;
  for (int i = 0; i < p.n; ++i) {
    if (p.u[i] < u0 || p.u[i] > u1) continue;
    ++t;
    if (ok(i)) ++c;
  }
  return t > 0 ? static_cast<double>(c) / t : 0.0;
}

// Share of the columns in [u0, u1] that hold a point.
inline double coverage(const Pts& p, double u0, double u1) {
  const double cols = std::floor(u1) - std::ceil(u0) + 1;
  if (cols <= 0) return 0.0;
  int c = 0;
  for (int i = 0; i < p.n; ++i) {
    if (p.u[i] >= u0 && p.u[i] <= u1) ++c;
  }
  return c / cols;
}

inline double angle_deg(const Line& a, const Line& b) { return std::abs(a.angle() - b.angle()) / kDeg; }

// Confidence from the fits: residuals, inlier shares, support and the explained share.
inline double fit_confidence(const Line* const* lines, int count, const int* min_pts,
                      const FeatureParams& p, double explained) {
  double worst_rms = 0, inl = 1, sup = 1;
  for (int i = 0; i < count; ++i) {
    worst_rms = std::max(worst_rms, lines[i]->rms);
    inl = std::min(inl, lines[i]->inlier_share());
    sup = std::min(sup, static_cast<double>(lines[i]->n) / (2.0 * std::max(1, min_pts[i])));
  }
  const double c_rms = clamp01(1.0 - worst_rms / std::max(1e-6, static_cast<double>(p.max_line_rms_px)));
  const double c_exp = clamp01((explained - D(p.min_explained)) / std::max(1e-6, 1.0 - D(p.min_explained)));
  return std::sqrt(c_rms) * clamp01(sup) * inl * (0.5 + 0.5 * c_exp);
}


// The end of both butt models: the share of points the plates explain (all, and next to
// the gap), then the features (p1, p2 p12_distance_px from p0 along the plates) and the
// confidence (scaled by conf_factor).
template <class F>
bool butt_result(const Pts& P, const Line& L, const Line& R, const Vec2& el, const Vec2& er, const Vec2& p0,
                 double width, double W, int min_pts, const FeatureParams& p, F explained_at,
                 double conf_factor, JointFeatures& out) {
  const double share = share_in(P, -1e9, 1e9, explained_at);
  const double local = share_in(P, el.x() - W, er.x() + W, explained_at);
  if (share < D(p.min_explained)) {
    out.reason = "shape does not fit";
    return false;
  }
  if (local < D(p.min_explained_local)) {
    out.reason = "stray points at the joint";
    return false;
  }
  const double d = D(p.p12_distance_px);
  out.points.set("p0", p0);
  out.points.set("p1", el - (d - 0.5 * width) * L.dir());
  out.points.set("p2", er + (d - 0.5 * width) * R.dir());
  out.points.set("edge_l", el);
  out.points.set("edge_r", er);
  out.seam_px = p0;
  const Line* lines[2] = {&L, &R};
  const int mins[2] = {min_pts, min_pts};
  out.confidence = fit_confidence(lines, 2, mins, p, share) * conf_factor;
  return true;
}

// ---------------------------------------------------------------------------------------
// Image measurements at corners (lap, butt), when the centre line carries its frame. The
// per-column centres cannot locate a corner to a fraction of a pixel: a steep face crosses
// ~5 columns that are all wide, and a segment whose continuation is hidden ends in a round
// blur that keeps its last columns bright beyond the end. The image can: across a face the
// rows hold a symmetric ridge, and a segment's end blurs isotropically.

constexpr double kSatGray = 240;    // pixels this bright may be clipped (saturated core)
constexpr double kMinCapGray = 25;  // cap pixels used at least this far above the background
constexpr double kRowMargin = 4;    // face rows this far (px) from the plate lines (their blur)
constexpr double kWallRowMargin = 5.5;  // butt: wall rows start this far below the top
constexpr int kCornerBlurPx = 8;
constexpr double kWallClearPx = 6;    // a wall's blur reaches this far across the columns    // centre-line points this close to a corner are blurred

inline int iround_d(double x) { return static_cast<int>(std::lround(x)); }
inline int ifloor_d(double x) { return static_cast<int>(std::floor(x)); }
inline int iceil_d(double x) { return static_cast<int>(std::ceil(x)); }
inline double px(const GrayView& g, int u, int v) { return static_cast<double>(g.at(u, v)); }

// The unlit plate next to line l over columns [c0, c1]: the darker side's mean of the rows
// 10..14 px above / below it.
inline double local_bg(const GrayView& g, const Line& l, int c0, int c1) {
  double s[2] = {0, 0};
  int n[2] = {0, 0};
  for (int u = std::max(0, c0); u <= std::min(g.width - 1, c1); ++u) {
    const int vl = iround_d(l.v(u));
    for (int d = 10; d <= 14; ++d) {
      for (int side = 0; side < 2; ++side) {
        const int v = side == 0 ? vl - d : vl + d;
        if (v >= 0 && v < g.height) {
          s[side] += px(g, u, v);
          ++n[side];
        }
      }
    }
  }
  double bg = 255;
  for (int side = 0; side < 2; ++side) {
    if (n[side] > 0) bg = std::min(bg, s[side] / n[side]);
  }
  return n[0] + n[1] > 0 ? bg : 0.0;
}

// The stripe's peak gray on line l over columns [c0, c1] (the mean of the column maxima
// within 3 rows of the line).
inline double line_peak(const GrayView& g, const Line& l, int c0, int c1) {
  double s = 0;
  int n = 0;
  for (int u = std::max(0, c0); u <= std::min(g.width - 1, c1); ++u) {
    const int vl = iround_d(l.v(u));
    double m = 0;
    for (int v = std::max(0, vl - 3); v <= std::min(g.height - 1, vl + 3); ++v) m = std::max(m, px(g, u, v));
    s += m;
    ++n;
  }
  return n > 0 ? s / n : 0.0;
}

// The end of a segment of line l whose continuation is hidden: beyond the end the stripe
// blurs as I = A exp(-|x - e|^2 / (2 s^2)) (round, the stripe's own blur). A weighted
// log-quadratic fit of the unsaturated pixels beyond the end gives e (and s). The segment
// lies on side dir of its end (+1: at larger u); u_last is its last centre-line point there.
// Columns on the far side of u_limit (another structure's blur there) are left out.
inline bool cap_end(const GrayView& g, const Line& l, double u_last, int dir, double bg, double u_limit,
             double& eu, double& sigma) {
  // The centre line keeps the end's brightest blurred columns (a saturated stripe stays bright
  // ~2 px beyond its end): the end lies about that far back into the segment.
  double e = u_last + dir * 1.5;
  bool ok = false;
  for (int it = 0; it < 4; ++it) {
    Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
    Eigen::Vector4d y = Eigen::Vector4d::Zero();
    int cnt = 0;
    const double vr = l.v(e);
    for (int u = ifloor_d(e) - 8; u <= iceil_d(e) + 8; ++u) {
      if (u < 0 || u >= g.width) continue;
      const double x = u - e;
      if (x * dir > -0.5 || std::abs(x) > 7 || (u - u_limit) * dir < 0) continue;
      const double vl = l.v(u);
      for (int v = ifloor_d(vl - 6); v <= iceil_d(vl + 6); ++v) {
        if (v < 0 || v >= g.height) continue;
        const double raw = px(g, u, v), I = raw - bg;
        if (raw >= kSatGray || I < kMinCapGray) continue;
        const double zv = v - vr;
        const Eigen::Vector4d f(1.0, x, zv, x * x + zv * zv);
        const double w = I * I;
        M += w * f * f.transpose();
        y += w * std::log(I) * f;
        ++cnt;
      }
    }
    if (cnt < 8) return false;
    const Eigen::Vector4d c = M.ldlt().solve(y);
    if (!(c(3) < 0) || !c.allFinite()) return false;
    const double s2 = -0.5 / c(3);
    const double ne = e + c(1) * s2;
    if (!std::isfinite(ne) || std::abs(ne - u_last) > 5 || std::abs(c(2) * s2) > 1.5) return false;
    sigma = std::sqrt(s2);
    eu = ne;
    e = ne;
    ok = true;
  }
  return ok && sigma >= 0.8 && sigma <= 4.0;
}

// The end of a segment of line l whose continuation is hidden, from the rows of its
// unsaturated flanks (cap_end() fits all pixels at once; this goes row by row, so a glare
// gradient or a neighbour's blur that is flat along u does not shift it). Beyond its end the
// stripe blurs round (I = A exp(-(x^2 + z^2) / (2 s^2)), x the distance beyond the end, z
// across): in every row the profile along u, relative to the row's own floor (beyond the
// end) and plateau (inside the segment), is 1 inside and f = exp(-x^2 / (2 s^2)) beyond.
// s comes from the flank rows' plateaus (ln P = ln A - z^2 / (2 s^2)); then every falloff
// pixel gives the end as x = s sqrt(-2 ln f) away from it, and their weighted mean is the
// end. The segment lies on side dir of its end (+1: at larger u); u_last is its last
// centre-line point there. Returns false with too few flank rows or falloff pixels, or a
// blur out of range. Used when cap_end() fails (lap, face hidden) and for a small step.
inline bool cap_end_rows(const GrayView& g, const Line& l, double u_last, int dir, double& eu, double& sigma) {
  constexpr int kRows = 8, kIn0 = 4, kIn1 = 8, kOut0 = 6, kOut1 = 10, kFall = 6;
  constexpr double kMinContrast = 30;
  const int ue = static_cast<int>(std::lround(u_last));
  const int vc = static_cast<int>(std::lround(l.v(u_last)));
  const int lo_u = std::min(ue + dir * kIn1, ue - dir * kOut1), hi_u = std::max(ue + dir * kIn1, ue - dir * kOut1);
  if (lo_u < 0 || hi_u >= g.width) return false;
  const double v_in = l.v(ue + dir * 0.5 * (kIn0 + kIn1));  // the line's row at the plateau columns
  double rv[2 * kRows + 1], rfl[2 * kRows + 1], rP[2 * kRows + 1];
  int rows = 0;
  // The stripe's cross profile from its unsaturated flank rows: ln P = ln A - z^2 / (2 s^2).
  double sw = 0, sz = 0, sl = 0, szz = 0, szl = 0;
  for (int dv = -kRows; dv <= kRows; ++dv) {
    const int v = vc + dv;
    if (v < 0 || v >= g.height) continue;
    double pl = 0, fl = 0, mx = 0;
    for (int k = kIn0; k <= kIn1; ++k) {
      const double x = px(g, ue + dir * k, v);
      pl += x;
      mx = std::max(mx, x);
    }
    pl /= (kIn1 - kIn0 + 1);
    for (int k = kOut0; k <= kOut1; ++k) fl += px(g, ue - dir * k, v);
    fl /= (kOut1 - kOut0 + 1);
    const double P = pl - fl;
    if (mx >= kSatGray || P < kMinContrast) continue;
    const double z2 = (v - v_in) * (v - v_in), lp = std::log(P), w = P * P;
    sw += w;
    sz += w * z2;
    sl += w * lp;
    szz += w * z2 * z2;
    szl += w * z2 * lp;
    rv[rows] = v;
    rfl[rows] = fl;
    rP[rows] = P;
    ++rows;
  }
  if (rows < 3 || sw <= 0) return false;
  const double mz = sz / sw, ml = sl / sw, czz = szz / sw - mz * mz;
  if (czz <= 1e-9) return false;
  const double c = (szl / sw - mz * ml) / czz;
  if (!(c < 0)) return false;
  sigma = std::sqrt(-0.5 / c);
  if (!(sigma >= 0.6 && sigma <= 4.0)) return false;
  // Beyond the end, per row: f = exp(-x^2 / (2 s^2)), x = dir (u_end - u)... each falloff
  // pixel gives the end as u + dir s sqrt(-2 ln f).
  double we = 0, wue = 0;
  int cnt = 0;
  for (int r = 0; r < rows; ++r) {
    for (int k = -kFall; k <= kIn0 - 1; ++k) {
      const int u = ue + dir * k;
      const double f = (px(g, u, static_cast<int>(rv[r])) - rfl[r]) / rP[r];
      if (f < 0.15 || f > 0.85) continue;
      const double y = std::sqrt(-2.0 * std::log(f));
      const double w = (f * y) * (f * y) * rP[r] * rP[r];
      we += w;
      wue += w * (u + dir * sigma * y);
      ++cnt;
    }
  }
  if (cnt < 4 || we <= 0) return false;
  eu = wue / we;
  return std::isfinite(eu) && std::abs(eu - u_last) <= 5;
}

// Bright ridges across u in row v over columns [a, b]: the contiguous stretches above half
// of min_pk whose peak reaches min_pk above the background; within each, the runs
// above half that peak are the ridges (two walls whose blurs touch are one stretch but two
// runs); their centres (centroid above that half), up to cap of them. Returns the number
// found, -1 when a stretch touches the window's end or a run is wider than max_w (not a
// face: a plate or the gap's bottom).
inline int row_ridges(const GrayView& g, int v, int a, int b, double bg, double min_pk, double max_w,
               double* centres, int cap) {
  a = std::max(a, 0);
  b = std::min(b, g.width - 1);
  if (v < 0 || v >= g.height || b - a < 4) return -1;
  int found = 0;
  int u = a;
  const double thr0 = 0.5 * min_pk;  // stretches above this are candidates
  while (u <= b) {
    if (px(g, u, v) - bg <= thr0) {
      ++u;
      continue;
    }
    int e = u;
    double pk = 0;
    while (e <= b && px(g, e, v) - bg > thr0) {
      pk = std::max(pk, px(g, e, v) - bg);
      ++e;
    }
    // [u, e) is a stretch above thr0
    if (pk >= min_pk) {
      if (u == a || e > b) return -1;
      const double thr = 0.5 * pk;
      for (int i = u; i < e;) {
        if (px(g, i, v) - bg <= thr) {
          ++i;
          continue;
        }
        int j = i;
        double sw = 0, swu = 0;
        while (j < e && px(g, j, v) - bg > thr) {
          const double w = px(g, j, v) - bg - thr;
          sw += w;
          swu += w * j;
          ++j;
        }
        // [i, j) is a run above half the stretch's peak
        if (j - i > max_w) return -1;
        if (sw <= 0) return -1;
        if (found < cap) centres[found] = swu / sw;
        ++found;
        i = j;
      }
    }
    u = e;
  }
  return found;
}

// Least-squares u = um + s (v - vm) through (u_i, v_i).
inline void fit_u_of_v(const double* u, const double* v, int n, Vec2& m, double& s) {
  double su = 0, sv = 0;
  for (int i = 0; i < n; ++i) {
    su += u[i];
    sv += v[i];
  }
  m = Vec2(su / n, sv / n);
  double cvv = 0, cuv = 0;
  for (int i = 0; i < n; ++i) {
    cvv += (v[i] - m.y()) * (v[i] - m.y());
    cuv += (v[i] - m.y()) * (u[i] - m.x());
  }
  s = cvv > 1e-9 ? cuv / cvv : 0.0;
}

inline FittedLine face_fitted(const Vec2& a, const Vec2& b, int rows) {
  FittedLine f;
  f.point = 0.5 * (a + b);
  Vec2 d = b - a;
  if (d.x() < 0 || (d.x() == 0 && d.y() < 0)) d = -d;
  f.dir = d.norm() > 1e-9 ? Vec2(d / d.norm()) : Vec2(Vec2::UnitY());
  f.n = rows;
  f.u0 = static_cast<int>(std::floor(std::min(a.x(), b.x())));
  f.u1 = static_cast<int>(std::ceil(std::max(a.x(), b.x())));
  return f;
}

// ---------------------------------------------------------------------------------------
// Quadratic fits (v_groove: a plate's stripe far from the groove, curved when the seam bends).

// v = a + b x + c x^2 with x = (u - u0) / 100 (scaled for the normal equations).
struct Quad {
  double u0 = 0, a = 0, b = 0, c = 0;
  bool ok = false;
  double v(double u) const {
    const double x = (u - u0) * 0.01;
    return a + x * (b + x * c);
  }
};

// Least squares quadratic over the points i in [i0, i1) with pred(i); false with fewer than
// `min_pts` (>= 3) of them or a singular system.
template <class Pred>
bool fit_quad(const Pts& p, int i0, int i1, double u0, int min_pts, Pred pred, Quad& q) {
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  Eigen::Vector3d y = Eigen::Vector3d::Zero();
  int cnt = 0;
  for (int i = std::max(0, i0); i < std::min(p.n, i1); ++i) {
    if (!pred(i)) continue;
    const double x = (p.u[i] - u0) * 0.01;
    const Eigen::Vector3d f(1.0, x, x * x);
    M += f * f.transpose();
    y += p.v[i] * f;
    ++cnt;
  }
  q.ok = false;
  if (cnt < std::max(3, min_pts)) return false;
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(M);
  if (ldlt.info() != Eigen::Success) return false;
  const Eigen::Vector3d c = ldlt.solve(y);
  if (!c.allFinite()) return false;
  q.u0 = u0;
  q.a = c(0);
  q.b = c(1);
  q.c = c(2);
  q.ok = true;
  return true;
}

}  // namespace seamtrack::extract::detail
