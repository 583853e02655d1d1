// Joint feature points from a stripe centre line: the steps every joint shares (collect, clean,
// segments, dispatch) and the metric constructions; each joint model in its own file
// (joint_v_groove.cpp, joint_fillet.cpp, joint_lap.cpp, joint_butt.cpp), the shared fitting in
// fit.hpp. v_groove (RTTW §4.2), fillet, lap and butt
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
#include "fit.hpp"

namespace seamtrack::extract {

using namespace detail;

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
  alt_v_.assign(w, 0.0);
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
  add(alt_v_);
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
  out.candidates = 0;
  out.runner_up_px = Vec2::Zero();
  out.runner_up_score = 0;
  out.deeper = 0;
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
    case Joint::butt: {
      ok = img_.empty() ? butt(n, out) : butt_image(n, out);
      if (!ok) {
        // No single clean gap: search for one dip or one hi-lo step between level plates.
        const char* why = out.reason;
        out.lines.clear();
        ok = butt_search(n, out);
        if (!ok && out.reason[0] == '\0') out.reason = why;
      }
      break;
    }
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
// Metric constructions (exact with a sensor model, image approximations without).

// Which image direction is deeper: the params' choice, else the sensor model's (a point a
// few rows down the image centre column farther from the camera than one a few rows up: the
// reference mounting, +1), else 0 (the models try both).
int FeatureExtractor::deeper_sign() const {
  if (p_.deeper != 0) return p_.deeper > 0 ? 1 : -1;
  if (sensor_ == nullptr) return 0;
  const auto& k = sensor_->camera().intrinsics();
  const Triangulated a = sensor_->pixel_to_camera(Vec2(k.cx_px, k.cy_px - 20));
  const Triangulated b = sensor_->pixel_to_camera(Vec2(k.cx_px, k.cy_px + 20));
  if (!a.ok() || !b.ok()) return 0;
  return b.p.norm() >= a.p.norm() ? 1 : -1;
}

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

}  // namespace seamtrack::extract
