#include "seamtrack/core/posture.hpp"

#include "seamtrack/core/job_motion.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace seamtrack {

namespace {

constexpr std::size_t kMaxFitPoints = 64;

/// Unit vector, or zero when v is (nearly) zero or not finite.
Vec3 unit_or_zero(const Vec3& v, double min_norm = 1e-9) {
  const double n = v.norm();
  if (!(n > min_norm) || !std::isfinite(n)) return Vec3::Zero();
  return v / n;
}

/// The component of v normal to the unit vector t.
Vec3 reject_from(const Vec3& v, const Vec3& t) { return v - v.dot(t) * t; }

/// One cubic for the whole window; u_j = (s_j - s_mid) / half_span. Fills u (n entries).
bool fit_window(std::span<const Vec3> pts, std::span<double> u, Poly3d& poly, double& half_span, int max_degree) {
  const std::size_t n = pts.size();
  if (n < 2 || n > kMaxFitPoints || u.size() < n) return false;
  u[0] = 0;
  for (std::size_t j = 1; j < n; ++j) u[j] = u[j - 1] + (pts[j] - pts[j - 1]).norm();
  const double total = u[n - 1];
  if (!(total > 1e-9) || !std::isfinite(total)) return false;
  half_span = 0.5 * total;
  for (std::size_t j = 0; j < n; ++j) u[j] = (u[j] - half_span) / half_span;
  // Cubic with >= 5 points (some smoothing); with fewer, one degree less than interpolation.
  const int degree = std::min(max_degree, n >= 5 ? 3 : static_cast<int>(n) - 2);
  if (!fit_polynomial(std::span<const double>(u.data(), n), pts, {}, std::max(degree, 1), poly)) return false;
  return poly.degree >= 1;
}

CurveFit evaluate(const Poly3d& poly, double half_span, double u) {
  CurveFit f;
  f.position = poly.value(u);
  const Vec3 d = poly.derivative(u) / half_span;
  const Vec3 t = unit_or_zero(d, 1e-9);
  f.degree = poly.degree;
  f.ok = !t.isZero() && f.position.allFinite();
  if (f.ok) f.tangent = t;
  return f;
}

}  // namespace

// ---- DownSampler ----

bool DownSampler::accept(const Vec3& p) noexcept {
  if (!p.allFinite()) return false;
  if (have_ && (p - last_).norm() < d_) return false;
  last_ = p;
  have_ = true;
  return true;
}

// ---- local cubic ----

CurveFit fit_local_cubic(std::span<const Vec3> pts, int at, int degree) noexcept {
  std::array<double, kMaxFitPoints> u{};
  Poly3d poly;
  double half = 0;
  if (at < 0 || static_cast<std::size_t>(at) >= pts.size()) return {};
  if (degree < 1 || degree > 3 || !fit_window(pts, u, poly, half, degree)) return {};
  return evaluate(poly, half, u[static_cast<std::size_t>(at)]);
}

// ---- posture ----

const char* to_string(ZSource s) {
  switch (s) {
    case ZSource::bisector: return "bisector";
    case ZSource::stripe_normal: return "stripe_normal";
    case ZSource::hint: return "hint";
    case ZSource::none: return "none";
  }
  return "?";
}

const char* to_string(XSource s) {
  switch (s) {
    case XSource::toward_m: return "toward_m";
    case XSource::tangent: return "tangent";
  }
  return "?";
}

Posture torch_posture(const PostureInput& in) noexcept {
  Posture out;
  const Vec3 tau = unit_or_zero(in.tangent);
  if (tau.isZero() || !in.point_mm.allFinite()) return out;

  // Reference direction into the material for Z's sign: the camera's line of sight (a
  // camera always sees the surface from outside), else the hint.
  Vec3 ref = Vec3::Zero();
  if (in.has_camera && in.camera_mm.allFinite()) ref = unit_or_zero(in.point_mm - in.camera_mm);
  const Vec3 hint = unit_or_zero(in.z_hint);
  const bool camera_ref = !ref.isZero();
  if (!camera_ref) ref = hint;

  // eq. 13-14: sides projected on the posture plane pi_1 (normal tau), as unit vectors.
  const Vec3 ul = unit_or_zero(reject_from(unit_or_zero(in.side_l), tau), 1e-6);
  const Vec3 ur = unit_or_zero(reject_from(unit_or_zero(in.side_r), tau), 1e-6);
  Vec3 z = Vec3::Zero();
  if (!ul.isZero() && !ur.isZero()) {
    // In the 2D plane pi_1, the bisector of two unit vectors is normal to their difference:
    // Z = +-(tau x (ul - ur)), well defined even when the sides are nearly opposite.
    const Vec3 across = ul - ur;
    const Vec3 bis = ul + ur;
    if (across.norm() > 1e-6) {
      z = unit_or_zero(tau.cross(across));
      if (bis.norm() > 0.2) {  // included angle < ~168 deg: a real bisector
        out.z_source = ZSource::bisector;
        // Concave joint (groove, corner): the bisector points out of the material. The
        // camera's line of sight, when known, decides (convex joints too).
        const double s = camera_ref ? z.dot(ref) : -z.dot(bis);
        if (s < 0) z = -z;
      } else {
        out.z_source = ZSource::stripe_normal;
        if (ref.isZero()) {
          z.setZero();
        } else if (z.dot(ref) < 0) {
          z = -z;
        }
      }
    }
  }
  if (z.isZero()) {
    z = unit_or_zero(reject_from(hint, tau), 1e-6);
    out.z_source = z.isZero() ? ZSource::none : ZSource::hint;
  }
  if (z.isZero()) {
    out.z_source = ZSource::none;
    return out;
  }
  z = unit_or_zero(reject_from(z, tau));  // exactly normal to tau

  // eq. 15: X toward M_i, the ray O_c -> P_(i+1) met with the plane pi_2 (through P_i,
  // normal Z). Fall back to the tangent when that is degenerate.
  Vec3 x = Vec3::Zero();
  out.x_source = XSource::tangent;
  if (in.has_next && in.has_camera && in.next_mm.allFinite() && in.camera_mm.allFinite()) {
    const Vec3 dir = in.next_mm - in.camera_mm;
    const double den = dir.dot(z);
    const double dn = dir.norm();
    if (dn > 1e-9 && std::abs(den) > 1e-6 * dn) {
      const double lambda = (in.point_mm - in.camera_mm).dot(z) / den;
      if (lambda > 0 && std::isfinite(lambda)) {
        const Vec3 m = in.camera_mm + lambda * dir;
        const Vec3 v = reject_from(m - in.point_mm, z);
        const double vn = v.norm();
        if (vn > 1e-6 && v.dot(tau) > 0.5 * vn) {  // within 60 deg of the tangent
          x = v / vn;
          out.x_source = XSource::toward_m;
        }
      }
    }
  }
  if (x.isZero()) x = unit_or_zero(reject_from(tau, z));  // tau is normal to z already
  const Vec3 y = z.cross(x);
  out.r.col(0) = x;
  out.r.col(1) = y;
  out.r.col(2) = z;
  return out;
}

// ---- tracking offset ----

Transform tracking_offset(const TorchAngles& a) noexcept {
  const Mat3 r = rot_x(a.work_rad) * rot_y(a.travel_rad);
  return make_transform(r, -a.pitch_mm * r.col(2));
}

Transform tracking_target(const Transform& path_pose, const TorchAngles& a) noexcept {
  return path_pose * tracking_offset(a);
}

// ---- PathBuilder ----

PathBuilder::PathBuilder(const PathBuilderConfig& cfg)
    : cfg_(cfg), n_(0), offset_(tracking_offset(cfg.torch)), ds_(cfg.downsample_mm), z_prev_(cfg.z_hint) {
  if (!(cfg.downsample_mm > 0) || !std::isfinite(cfg.downsample_mm)) {
    throw std::invalid_argument("PathBuilderConfig.downsample_mm must be > 0");
  }
  if (cfg.forward_points < 1 || cfg.forward_points > cfg.fit_neighbours) {
    throw std::invalid_argument("PathBuilderConfig.forward_points must be in 1..fit_neighbours");
  }
  if (cfg.fit_degree < 1 || cfg.fit_degree > 3) throw std::invalid_argument("PathBuilderConfig.fit_degree must be in 1..3");
  if (cfg.fit_neighbours < 2 || cfg.fit_neighbours > 31) {
    throw std::invalid_argument("PathBuilderConfig.fit_neighbours must be in 2..31");
  }
  if (!cfg.z_hint.allFinite() || cfg.z_hint.norm() < 1e-9) {
    throw std::invalid_argument("PathBuilderConfig.z_hint must be a non-zero direction");
  }
  if (!std::isfinite(cfg.torch.travel_rad) || !std::isfinite(cfg.torch.work_rad) ||
      !std::isfinite(cfg.torch.pitch_mm)) {
    throw std::invalid_argument("PathBuilderConfig.torch must be finite");
  }
  if (!std::isfinite(cfg.change_at_mm) || !std::isfinite(cfg.torch_after.travel_rad) ||
      !std::isfinite(cfg.torch_after.work_rad) || !std::isfinite(cfg.torch_after.pitch_mm) ||
      !std::isfinite(cfg.change_blend_mm) || cfg.change_blend_mm < 0) {
    throw std::invalid_argument("PathBuilderConfig: the posture change (change_at_mm, torch_after, change_blend_mm >= 0) must be finite");
  }
  if (cfg.change_point_mm && !cfg.change_point_mm->allFinite())
    throw std::invalid_argument("PathBuilderConfig.change_point_mm must be finite");
  change_s_ = cfg.change_at_mm;
  n_ = static_cast<std::uint64_t>(2 * cfg.fit_neighbours + 1);
  const auto n = static_cast<std::size_t>(n_);
  ring_.resize(n);
  win_.resize(n);
  s_.resize(n);
  out_.resize(2 * n);
}

void PathBuilder::reset() noexcept {
  ds_.reset();
  acc_ = Accumulator{};
  last_kept_.setZero();
  have_kept_ = false;
  next_seq_ = next_emit_ = 0;
  z_prev_ = cfg_.z_hint;
  x_prev_.setZero();
  last_pos_.setZero();
  s_total_ = 0;
  have_last_pos_ = false;
  change_s_ = cfg_.change_at_mm;
  out_head_ = out_count_ = 0;
  stats_ = {};
}

bool PathBuilder::push(const SeamPoint& p) noexcept {
  ++stats_.pushed;
  if (!p.p_mm.allFinite() || !std::isfinite(p.t_s)) {
    ++stats_.invalid;
    return false;
  }
  if (have_kept_ && (p.p_mm - last_kept_).dot(x_prev_) < 0) {
    ++stats_.behind;  // the path goes on along the seam, never back
    return false;
  }
  SeamPoint q = p;
  if (!q.side_l.allFinite()) q.side_l.setZero();
  if (!q.side_r.allFinite()) q.side_r.setZero();
  if (!q.camera_mm.allFinite()) q.has_camera = false;
  if (cfg_.average_dropped) {
    acc_.n += 1;
    acc_.t += q.t_s;
    acc_.p += q.p_mm;
    acc_.l += unit_or_zero(q.side_l);
    acc_.r += unit_or_zero(q.side_r);
    if (q.has_camera) {
      acc_.cam += q.camera_mm;
      acc_.cam_n += 1;
    }
  }
  if (!ds_.accept(q.p_mm)) return false;  // eq. 11 on the measured points
  if (cfg_.average_dropped) {
    // The kept point is the mean of the points since the last kept one (this one included).
    const double n = acc_.n;
    q.t_s = acc_.t / n;
    q.p_mm = acc_.p / n;
    q.side_l = acc_.l;  // directions: the sum of unit vectors
    q.side_r = acc_.r;
    q.has_camera = acc_.cam_n > 0;
    q.camera_mm = q.has_camera ? Vec3(acc_.cam / static_cast<double>(acc_.cam_n)) : Vec3::Zero();
    acc_ = Accumulator{};
  }
  keep(q);
  return true;
}

void PathBuilder::keep(const SeamPoint& q) noexcept {
  ++stats_.kept;
  ring_[slot(next_seq_)] = q;
  ++next_seq_;
  last_kept_ = q.p_mm;
  have_kept_ = true;
  const auto m = static_cast<std::uint64_t>(cfg_.fit_neighbours);
  if (next_seq_ >= n_) {
    const std::uint64_t centre = next_seq_ - 1 - m;
    if (centre >= next_emit_) emit_up_to(centre);
  }
}

void PathBuilder::flush() noexcept {
  // The points after the last kept one: their mean, unless it is too close to be a point
  // of its own.
  if (cfg_.average_dropped && acc_.n > 0) {
    SeamPoint q;
    const double n = acc_.n;
    q.t_s = acc_.t / n;
    q.p_mm = acc_.p / n;
    q.side_l = acc_.l;
    q.side_r = acc_.r;
    q.has_camera = acc_.cam_n > 0;
    q.camera_mm = q.has_camera ? Vec3(acc_.cam / static_cast<double>(acc_.cam_n)) : Vec3::Zero();
    acc_ = Accumulator{};
    if (!have_kept_ || (q.p_mm - last_kept_).norm() >= 0.5 * cfg_.downsample_mm) keep(q);
  }
  if (next_emit_ < next_seq_) emit_up_to(next_seq_ - 1);
}

double PathBuilder::latency_mm() const noexcept {
  return have_kept_ && have_last_pos_ ? (last_kept_ - last_pos_).norm() : 0.0;
}

void PathBuilder::release(const PathPoint& p) noexcept {
  const std::size_t cap = out_.size();
  if (out_count_ == cap) {
    out_head_ = (out_head_ + 1) % cap;
    --out_count_;
    ++stats_.overflowed;
  }
  out_[(out_head_ + out_count_) % cap] = p;
  ++out_count_;
  ++stats_.emitted;
}

bool PathBuilder::pop(PathPoint& out) noexcept {
  if (out_count_ == 0) return false;
  out = out_[out_head_];
  out_head_ = (out_head_ + 1) % out_.size();
  --out_count_;
  return true;
}

void PathBuilder::emit_up_to(std::uint64_t last_seq) noexcept {
  const std::uint64_t first = next_seq_ > n_ ? next_seq_ - n_ : 0;
  const auto count = static_cast<std::size_t>(next_seq_ - first);
  for (std::size_t j = 0; j < count; ++j) win_[j] = ring_[slot(first + j)].p_mm;
  const std::span<const Vec3> pts(win_.data(), count);
  Poly3d poly;
  double half = 0;
  const bool fitted = count >= 2 && fit_window(pts, std::span<double>(s_.data(), count), poly, half, cfg_.fit_degree);

  // Mean stripe sides over the window (unit vectors; unknown sides skipped).
  Vec3 mean_l = Vec3::Zero(), mean_r = Vec3::Zero();
  if (cfg_.average_sides) {
    for (std::size_t j = 0; j < count; ++j) {
      const SeamPoint& sp = ring_[slot(first + j)];
      mean_l += unit_or_zero(sp.side_l);
      mean_r += unit_or_zero(sp.side_r);
    }
  }

  for (std::uint64_t q = next_emit_; q <= last_seq; ++q) {
    const auto j = static_cast<std::size_t>(q - first);
    const SeamPoint& sp = ring_[slot(q)];
    PostureInput in;
    Vec3 pos = sp.p_mm;
    Vec3 tangent = Vec3::Zero();
    if (fitted) {
      const CurveFit f = evaluate(poly, half, s_[j]);
      if (f.ok) {
        tangent = f.tangent;
        if (cfg_.smooth_position) pos = f.position;
      }
    }
    if (tangent.isZero()) {
      // No fit (a single point): the chord to a neighbour, if any.
      if (j + 1 < count) tangent = unit_or_zero(win_[j + 1] - win_[j]);
      else if (j > 0) tangent = unit_or_zero(win_[j] - win_[j - 1]);
    }
    in.point_mm = pos;
    in.tangent = tangent;
    in.side_l = cfg_.average_sides ? mean_l : sp.side_l;
    in.side_r = cfg_.average_sides ? mean_r : sp.side_r;
    // P_(i+k) for M_i (k = forward_points, within the window).
    const std::size_t jn = std::min(j + static_cast<std::size_t>(cfg_.forward_points), count - 1);
    if (jn > j) {
      const SeamPoint& nx = ring_[slot(first + jn)];
      in.has_next = true;
      in.next_mm = (fitted && cfg_.smooth_position) ? poly.value(s_[jn]) : nx.p_mm;
      in.has_camera = nx.has_camera;
      in.camera_mm = nx.camera_mm;
    } else {
      in.has_camera = sp.has_camera;
      in.camera_mm = sp.camera_mm;
    }
    in.z_hint = z_prev_;
    Posture post = torch_posture(in);
    if (post.ok() && !in.has_next && !x_prev_.isZero()) {
      // The seam's last point (flush()): no P_(i+k) to aim X at, and its window's sides come
      // from the stripes shortening at the plates' end. The torch keeps the previous point's
      // orientation for this last step (re-orienting 2 deg within it moved the tool point
      // 0.33 mm off on the bent V-groove, config/scenarios/v-groove-spatial-bent.yaml).
      Mat3 r;
      r.col(0) = x_prev_;
      r.col(2) = (z_prev_ - z_prev_.dot(x_prev_) * x_prev_).normalized();
      r.col(1) = r.col(2).cross(r.col(0));
      if (r.allFinite()) post.r = r;
    }
    if (!post.ok() || !pos.allFinite()) {
      ++stats_.failed;
      continue;
    }
    if (post.z_source != ZSource::bisector) ++stats_.z_fallback;
    if (post.x_source != XSource::toward_m) ++stats_.x_fallback;
    z_prev_ = post.r.col(2);
    x_prev_ = post.r.col(0);

    if (have_last_pos_) s_total_ += (pos - last_pos_).norm();
    last_pos_ = pos;
    have_last_pos_ = true;

    PathPoint pp;
    pp.s_mm = s_total_;
    pp.t_s = sp.t_s;
    pp.path = make_transform(post.r, pos);
    if (cfg_.change_point_mm) {
      // x_m ahead along this point's X: where the path will pass it (kept once passed).
      const double ahead = (*cfg_.change_point_mm - pos).dot(post.r.col(0));
      if (ahead >= 0 || change_s_ < 0) change_s_ = std::max(0.0, s_total_ + ahead);
    }
    pp.target = pp.path * (change_s_ < 0 ? offset_
                                         : tracking_offset(torch_angles_at(cfg_.torch, cfg_.torch_after, s_total_,
                                                                           change_s_, cfg_.change_blend_mm)));
    release(pp);
  }
  next_emit_ = last_seq + 1;
}

}  // namespace seamtrack
