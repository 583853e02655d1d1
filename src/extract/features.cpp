// Joint feature points from a stripe centre line: v_groove (RTTW §4.2), fillet, lap and butt
// (MULTI §3.1.1). See include/seamtrack/extract/features.hpp and docs/extraction-features.md.
//
// Image conventions: u is the column (the stripe runs along u), v the row (down); larger v is
// farther from the camera (deeper). "left" / "_l" always means the smaller u (image left).
//
// Every line is a least-squares fit v = a + b (u - uc) (the centre line's noise is in v: one
// row per column), found robustly: a deterministic MSAC over point pairs, then least squares
// on the inliers, twice. Feature points come from intersections of lines fitted on windows
// next to the feature, so the lens distortion's slight bending of long lines does not bias
// them. No allocation, no exceptions: every buffer is sized in the constructor.
#include "seamtrack/extract/features.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>

namespace seamtrack::extract {

namespace {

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

FittedLine to_fitted(const Line& l) {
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
bool cross(const Line& p, const Line& q, Vec2& out, double min_rad = 1e-3) {
  if (!p.ok || !q.ok || std::abs(p.angle() - q.angle()) < min_rad) return false;
  // p.a + p.b (u - p.uc) = q.a + q.b (u - q.uc)
  const double u = (q.a - p.a + p.b * p.uc - q.b * q.uc) / (p.b - q.b);
  out = Vec2(u, p.v(u));
  return std::isfinite(u);
}

/// Intersection of line l with the line through q along d (d.y() != 0 or not parallel).
bool cross_dir(const Line& l, const Vec2& q, const Vec2& d, Vec2& out) {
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
bool ols(const double* u, const double* v, const std::uint8_t* m, int n, Line& l) {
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
bool robust_fit(const double* u, const double* v, int n, double tol, std::uint8_t* m, Line& l) {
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

double clamp01(double x) { return std::clamp(x, 0.0, 1.0); }

}  // namespace

// ---------------------------------------------------------------------------------------
// FittedLine

bool FittedLine::intersect(const FittedLine& o, Vec2& out) const {
  const double den = dir.x() * o.dir.y() - dir.y() * o.dir.x();
  if (std::abs(den) < 1e-6) return false;
  const Vec2 w = o.point - point;
  const double t = (w.x() * o.dir.y() - w.y() * o.dir.x()) / den;
  out = point + t * dir;
  return std::isfinite(out.x()) && std::isfinite(out.y());
}

double FittedLine::distance(const Vec2& p) const {
  const Vec2 w = p - point;
  return std::abs(dir.x() * w.y() - dir.y() * w.x());
}

// ---------------------------------------------------------------------------------------
// FeatureExtractor

FeatureExtractor::FeatureExtractor(Joint joint, int max_width, const FeatureParams& params)
    : joint_(joint), p_(params), max_width_(std::max(0, max_width)) {
  const auto w = at(max_width_);
  su_.assign(w, 0.0);
  sv_.assign(w, 0.0);
  raw_.assign(w, 0);
  fu_.assign(w, 0.0);
  fv_.assign(w, 0.0);
  flag_.assign(w, 0);
  run_b_.assign(w + 1, 0);
  run_e_.assign(w + 1, 0);
  run_prev_.assign(w + 1, 0);
  run_next_.assign(w + 1, 0);
  mom_.assign(5 * (w + 1), 0.0);
}

std::size_t FeatureExtractor::scratch_fingerprint() const {
  std::size_t h = 1469598103934665603ull;
  auto mix = [&h](std::size_t x) { h = (h ^ x) * 1099511628211ull; };
  auto add = [&mix](const auto& vec) {
    mix(reinterpret_cast<std::uintptr_t>(vec.data()));
    mix(vec.capacity());
  };
  add(su_);
  add(sv_);
  add(raw_);
  add(fu_);
  add(fv_);
  add(flag_);
  add(run_b_);
  add(run_e_);
  add(run_prev_);
  add(run_next_);
  add(mom_);
  return h;
}

int FeatureExtractor::collect(const CenterLine& line) {
  int n = 0;
  const int w = std::min({line.width, max_width_, static_cast<int>(line.v.size()),
                          static_cast<int>(line.state.size())});
  for (int u = 0; u < w; ++u) {
    if (line.state[at(u)] != ColumnState::ok) continue;
    const float v = line.v[at(u)];
    if (!std::isfinite(v)) continue;
    su_[at(n)] = static_cast<double>(u);
    sv_[at(n)] = static_cast<double>(v);
    raw_[at(n)] = n;
    ++n;
  }
  return n;
}

// RTTW step 2 (eq. 13), made two-sided so that a real step does not turn everything after it
// into "jumping points": the points are cut into runs where |dv| > jump_slope du + tol; a
// short run whose two neighbouring runs continue each other is dropped, and they merge.
int FeatureExtractor::remove_spikes(int n, int max_run) {
  if (n == 0) return 0;
  double* u = su_.data();
  double* v = sv_.data();
  std::uint8_t* keep = flag_.data();
  for (int i = 0; i < n; ++i) keep[i] = 1;
  int runs = 0;
  run_b_[0] = 0;
  for (int i = 1; i < n; ++i) {
    if (std::abs(v[i] - v[i - 1]) > D(p_.jump_slope) * (u[i] - u[i - 1]) + D(p_.jump_tol_px)) {
      run_e_[at(runs)] = i;
      ++runs;
      run_b_[at(runs)] = i;
    }
  }
  run_e_[at(runs)] = n;
  ++runs;
  for (int r = 0; r < runs; ++r) {
    run_prev_[at(r)] = r - 1;
    run_next_[at(r)] = r + 1 < runs ? r + 1 : -1;
  }
  auto kept_len = [&](int r) {
    int c = 0;
    for (int i = run_b_[at(r)]; i < run_e_[at(r)]; ++i) c += keep[i];
    return c;
  };
  // Local line over up to 8 kept points at the end (from_end) or the start of run r.
  auto local = [&](int r, bool from_end, double& u0, double& v0, double& slope) {
    double s0 = 0, su = 0, sv = 0, suu = 0, suv = 0;
    int got = 0;
    const int b = run_b_[at(r)], e = run_e_[at(r)];
    for (int k = 0; k < e - b && got < 8; ++k) {
      const int i = from_end ? e - 1 - k : b + k;
      if (keep[i] == 0) continue;
      if (got == 0) {
        u0 = u[i];
        v0 = v[i];
      }
      const double du = u[i] - u0, dv = v[i] - v0;
      s0 += 1;
      su += du;
      sv += dv;
      suu += du * du;
      suv += du * dv;
      ++got;
    }
    const double den = s0 * suu - su * su;
    slope = (got >= 2 && den > 1e-9) ? (s0 * suv - su * sv) / den : 0.0;
    return got;
  };
  auto connects = [&](int l, int r) {
    double ul = 0, vl = 0, sl = 0, ur = 0, vr = 0, sr = 0;
    const int nl = local(l, true, ul, vl, sl);
    const int nr = local(r, false, ur, vr, sr);
    if (nl == 0 || nr == 0) return false;
    if (nl < 3) sl = nr >= 3 ? sr : 0.0;
    if (nr < 3) sr = nl >= 3 ? sl : 0.0;
    const double du = ur - ul;
    const double tol = D(p_.jump_tol_px) + 0.05 * du;
    // Either side's line continues into the other (at a corner only one of them does).
    return std::abs(vl + sl * du - vr) <= tol || std::abs(vr - sr * du - vl) <= tol;
  };
  auto unlink = [&](int r) {
    const int l = run_prev_[at(r)], nx = run_next_[at(r)];
    if (l != -1) run_next_[at(l)] = nx;
    if (nx != -1) run_prev_[at(nx)] = l;
  };
  // Shortest first (single jumping points before short spurious runs), so that a run is
  // never judged against a neighbour that is itself a jump.
  int head = 0;
  for (int lim = 1; max_run > 0; lim = std::min(max_run, lim * 2)) {
    bool changed = true;
    for (int pass = 0; pass < 8 && changed; ++pass) {
      changed = false;
      for (int r = head; r != -1;) {
        const int len = kept_len(r);
        const int l = run_prev_[at(r)], nx = run_next_[at(r)];
        if (len > lim) {
          r = nx;
          continue;
        }
        if (l == -1 || nx == -1) {
          // A run of one or two points at an end of the line, cut off from the rest.
          const int other = l == -1 ? nx : l;
          if (other != -1 && len <= 2 && kept_len(other) > 2 * len) {
            for (int i = run_b_[at(r)]; i < run_e_[at(r)]; ++i) keep[i] = 0;
            unlink(r);
            if (r == head) head = nx;
            changed = true;
          }
          r = nx;
          continue;
        }
        if (!connects(l, nx)) {
          r = nx;
          continue;
        }
        for (int i = run_b_[at(r)]; i < run_e_[at(r)]; ++i) keep[i] = 0;
        // Merge: l takes r and nx.
        run_e_[at(l)] = run_e_[at(nx)];
        run_next_[at(l)] = run_next_[at(nx)];
        if (run_next_[at(nx)] != -1) run_prev_[at(run_next_[at(nx)])] = l;
        changed = true;
        r = run_next_[at(l)];
      }
    }
    if (lim >= max_run) break;
  }
  int m = 0;
  for (int i = 0; i < n; ++i) {
    if (keep[i] == 0) continue;
    u[m] = u[i];
    v[m] = v[i];
    raw_[at(m)] = raw_[at(i)];
    ++m;
  }
  return m;
}

void FeatureExtractor::segments(int n, JointFeatures& out) const {
  out.segment_count = 0;
  out.total_length_px = 0;
  out.segment_length_px.fill(0.f);
  if (n < 2) return;
  double len = 0, total = 0;
  int pts = 1;
  auto push = [&]() {
    if (pts >= 2) {
      const auto L = static_cast<float>(len);
      if (out.segment_count < kMaxSegments) {
        out.segment_length_px[at(out.segment_count++)] = L;
      } else {
        out.segment_length_px[at(kMaxSegments - 1)] += L;  // the rest, merged
      }
      total += len;
    }
    len = 0;
    pts = 1;
  };
  for (int i = 1; i < n; ++i) {
    const double du = su_[at(i)] - su_[at(i - 1)];
    const double dv = sv_[at(i)] - sv_[at(i - 1)];
    // Columns without any point (removed spikes do not count as missing).
    const double missing = (du - 1) - (raw_[at(i)] - raw_[at(i - 1)] - 1);
    const bool brk = missing > p_.segment_gap_px ||
                     std::abs(dv) > D(p_.jump_slope) * du + D(p_.jump_tol_px);
    if (brk) {
      push();
    } else {
      len += std::sqrt(du * du + dv * dv);
      ++pts;
    }
  }
  push();
  out.total_length_px = static_cast<float>(total);
}

bool FeatureExtractor::extract(const CenterLine& line, JointFeatures& out) {
  out.valid = false;
  out.reason = "";
  out.seam_px = Vec2::Zero();
  out.points.clear();
  out.lines.clear();
  out.confidence = 0;
  out.segment_length_px.fill(0.f);
  out.segment_count = 0;
  out.total_length_px = 0;
  if (line.width > max_width_) {
    out.reason = "line wider than the extractor";
    return false;
  }
  img_ = (line.image.empty() || line.image.width != line.width || line.peak.size() != line.v.size())
             ? GrayView{}
             : line.image;
  line_ = &line;
  int n = collect(line);
  const int max_run = joint_ == Joint::butt ? std::min(2, p_.spike_max_run) : p_.spike_max_run;
  n = remove_spikes(n, max_run);
  segments(n, out);
  bool ok = false;
  switch (joint_) {
    case Joint::v_groove: ok = v_groove(n, out); break;
    case Joint::fillet: ok = fillet(n, out); break;
    case Joint::lap: ok = lap(n, out); break;
    case Joint::butt: ok = img_.empty() ? butt(n, out) : butt_image(n, out); break;
  }
  img_ = GrayView{};
  line_ = nullptr;
  if (!ok) {
    if (out.reason[0] == '\0') out.reason = "no joint found";
    out.valid = false;
    out.confidence = 0;
    out.seam_px = Vec2::Zero();
    out.points.clear();  // the lines stay, for drawing and debugging
    return false;
  }
  out.valid = true;
  out.reason = "";
  out.confidence = clamp01(out.confidence);
  return true;
}

// ---------------------------------------------------------------------------------------
// Shared pieces, as free functions over the extractor's scratch.

namespace {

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
double sse(const double* mom, int i0, int i1) {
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

// Index k in [lo, n - lo] minimising SSE[0, k) + SSE[k, n): the two-line split.
int best_split(const Pts& p, double* mom, int lo) {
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

// Image direction of the plates' normal (pointing deeper, +v) for plates of image slope s:
// perpendicular to them in the laser plane's metric, (u, v) scaled by (1, depth_aspect).
Vec2 normal_dir(double s, double depth_aspect) {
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
double coverage(const Pts& p, double u0, double u1) {
  const double cols = std::floor(u1) - std::ceil(u0) + 1;
  if (cols <= 0) return 0.0;
  int c = 0;
  for (int i = 0; i < p.n; ++i) {
    if (p.u[i] >= u0 && p.u[i] <= u1) ++c;
  }
  return c / cols;
}

double angle_deg(const Line& a, const Line& b) { return std::abs(a.angle() - b.angle()) / kDeg; }

// Confidence from the fits: residuals, inlier shares, support and the explained share.
double fit_confidence(const Line* const* lines, int count, const int* min_pts,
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
double local_bg(const GrayView& g, const Line& l, int c0, int c1) {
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
double line_peak(const GrayView& g, const Line& l, int c0, int c1) {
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
bool cap_end(const GrayView& g, const Line& l, double u_last, int dir, double bg, double u_limit,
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
bool cap_end_rows(const GrayView& g, const Line& l, double u_last, int dir, double& eu, double& sigma) {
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
int row_ridges(const GrayView& g, int v, int a, int b, double bg, double min_pk, double max_w,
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
void fit_u_of_v(const double* u, const double* v, int n, Vec2& m, double& s) {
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

FittedLine face_fitted(const Vec2& a, const Vec2& b, int rows) {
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

}  // namespace

// ---------------------------------------------------------------------------------------
// Metric constructions (exact with a sensor model, image approximations without).

// The point of the plate line (v = a + b (u - uc)) reached from q along the plates' normal:
// the foot of the perpendicular in the laser plane, or along normal_dir() in the image.
bool FeatureExtractor::face_foot(double plate_uc, double plate_a, double plate_b, const Vec2& q,
                                 Vec2& out) const {
  Line pl;
  pl.uc = plate_uc;
  pl.a = plate_a;
  pl.b = plate_b;
  pl.ok = true;
  if (sensor_ != nullptr) {
    const double du = 10.0;
    const Triangulated p1 = sensor_->pixel_to_camera(Vec2(q.x() - du, pl.v(q.x() - du)));
    const Triangulated p2 = sensor_->pixel_to_camera(Vec2(q.x() + du, pl.v(q.x() + du)));
    const Triangulated pq = sensor_->pixel_to_camera(q);
    if (p1.ok() && p2.ok() && pq.ok() && (p2.p - p1.p).norm() > 1e-9) {
      const Vec3 d = (p2.p - p1.p).normalized();
      const Vec3 foot = p1.p + d * (pq.p - p1.p).dot(d);
      if (const auto px = sensor_->camera().project(foot)) {
        out = *px;
        return true;
      }
    }
    return false;
  }
  return cross_dir(pl, q, normal_dir(plate_b, D(p_.depth_aspect)), out);
}

// Direction (toward +u) of the line v = a + b (u - uc) at column u: in the laser plane (mm,
// camera frame) with a sensor model, else in the image with v scaled by 1 / depth_aspect.
Vec3 FeatureExtractor::metric_dir(double uc, double a, double b, double u) const {
  if (sensor_ != nullptr) {
    const double du = 10.0;
    const Triangulated p1 = sensor_->pixel_to_camera(Vec2(u - du, a + b * (u - du - uc)));
    const Triangulated p2 = sensor_->pixel_to_camera(Vec2(u + du, a + b * (u + du - uc)));
    if (p1.ok() && p2.ok() && (p2.p - p1.p).norm() > 1e-12) return (p2.p - p1.p).normalized();
  }
  const double k = D(p_.depth_aspect) > 0 ? D(p_.depth_aspect) : 1.0;
  return Vec3(1.0, b / k, 0.0).normalized();
}

// Midpoint of two stripe points: in 3D on the laser plane (then projected) with a sensor
// model, else in the image.
bool FeatureExtractor::midpoint(const Vec2& a, const Vec2& b, Vec2& out) const {
  if (sensor_ != nullptr) {
    const Triangulated pa = sensor_->pixel_to_camera(a);
    const Triangulated pb = sensor_->pixel_to_camera(b);
    if (!pa.ok() || !pb.ok()) return false;
    const auto px = sensor_->camera().project(0.5 * (pa.p + pb.p));
    if (!px) return false;
    out = *px;
    return true;
  }
  out = 0.5 * (a + b);
  return true;
}

// ---------------------------------------------------------------------------------------
// v_groove: RTTW §4.2 steps 3-6.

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
      if (got[side] != seen[side]) consistent = false;
      if (got[side] && r > 0 && std::abs(cu[side] - wu[side][wn[side] - 1]) > kWallStepPx) consistent = false;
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

}  // namespace seamtrack::extract
