// SeamCurve: cubic spline through base-frame points, parametrised by arc length.
#include "seamtrack/sim/seam_curve.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace seamtrack::sim {

namespace {

constexpr double kMinPointDistanceMm = 1e-6;
constexpr double kTableStepMm = 0.1;  // arc-length table step in the chord-length parameter

// 5-point Gauss-Legendre nodes and weights on [-1, 1].
constexpr std::array<double, 5> kGaussX{-0.9061798459386640, -0.5384693101056831, 0.0,
                                        0.5384693101056831, 0.9061798459386640};
constexpr std::array<double, 5> kGaussW{0.2369268850561891, 0.4786286704993665,
                                        0.5688888888888889, 0.4786286704993665,
                                        0.2369268850561891};

std::string fmt_point(const Vec3& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%g, %g, %g)", p.x(), p.y(), p.z());
  return buf;
}

// Solves a tridiagonal system (sub[i] M[i-1] + diag[i] M[i] + sup[i] M[i+1] = rhs[i]) in
// place by the Thomas algorithm; the result is left in rhs.
void solve_tridiagonal(std::vector<double>& sub, std::vector<double>& diag,
                       std::vector<double>& sup, std::vector<Vec3>& rhs) {
  const std::size_t m = diag.size();
  for (std::size_t i = 1; i < m; ++i) {
    const double w = sub[i] / diag[i - 1];
    diag[i] -= w * sup[i - 1];
    rhs[i] -= w * rhs[i - 1];
  }
  rhs[m - 1] /= diag[m - 1];
  for (std::size_t i = m - 1; i-- > 0;) {
    rhs[i] = (rhs[i] - sup[i] * rhs[i + 1]) / diag[i];
  }
}

}  // namespace

std::string SeamCurve::validate(std::span<const Vec3> pts) {
  if (pts.size() < 2) {
    return "a seam curve needs at least 2 points (got " + std::to_string(pts.size()) + ")";
  }
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (!pts[i].allFinite()) {
      return "seam point " + std::to_string(i) + " " + fmt_point(pts[i]) + " is not finite";
    }
  }
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const double d = (pts[i + 1] - pts[i]).norm();
    if (d < kMinPointDistanceMm) {
      return "seam points " + std::to_string(i) + " and " + std::to_string(i + 1) + " " +
             fmt_point(pts[i]) + " coincide (a repeated point; consecutive points must be at "
             "least 1e-6 mm apart)";
    }
  }
  return {};
}

SeamCurve::SeamCurve(std::span<const Vec3> points_mm, SplineEnd end) {
  const std::string err = build(points_mm, end);
  if (!err.empty()) throw std::invalid_argument("SeamCurve: " + err);
}

SeamCurveResult SeamCurve::create(std::span<const Vec3> points_mm, SplineEnd end) {
  SeamCurveResult r;
  SeamCurve c;
  r.error = c.build(points_mm, end);
  if (r.error.empty()) r.curve = std::move(c);
  return r;
}

std::string SeamCurve::build(std::span<const Vec3> pts, SplineEnd end) {
  if (std::string err = validate(pts); !err.empty()) return err;
  end_ = end;
  knots_.assign(pts.begin(), pts.end());
  const std::size_t n = knots_.size();
  knot_u_.assign(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) {
    knot_u_[i] = knot_u_[i - 1] + (knots_[i] - knots_[i - 1]).norm();
  }
  std::vector<double> h(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) h[i] = knot_u_[i + 1] - knot_u_[i];

  // Second derivatives M_i at the knots.
  std::vector<Vec3> m(n, Vec3::Zero());
  if (n == 3) {
    const Vec3 r1 = 6.0 * ((knots_[2] - knots_[1]) / h[1] - (knots_[1] - knots_[0]) / h[0]);
    if (end == SplineEnd::not_a_knot) {
      // Not-a-knot with 3 points: the parabola (M constant).
      const Vec3 mm = r1 / (3.0 * (h[0] + h[1]));
      m[0] = m[1] = m[2] = mm;
    } else {
      m[1] = r1 / (2.0 * (h[0] + h[1]));
    }
  } else if (n >= 4) {
    const std::size_t k = n - 2;  // unknowns M_1 .. M_{n-2}
    std::vector<double> sub(k, 0.0), diag(k, 0.0), sup(k, 0.0);
    std::vector<Vec3> rhs(k);
    for (std::size_t j = 0; j < k; ++j) {
      const std::size_t i = j + 1;
      sub[j] = h[i - 1];
      diag[j] = 2.0 * (h[i - 1] + h[i]);
      sup[j] = h[i];
      rhs[j] = 6.0 * ((knots_[i + 1] - knots_[i]) / h[i] - (knots_[i] - knots_[i - 1]) / h[i - 1]);
    }
    if (end == SplineEnd::not_a_knot) {
      const double h0 = h[0], h1 = h[1];
      diag[0] = 3.0 * h0 + 2.0 * h1 + h0 * h0 / h1;
      sup[0] = h1 - h0 * h0 / h1;
      const double p = h[n - 3], q = h[n - 2];
      sub[k - 1] = p - q * q / p;
      diag[k - 1] = 2.0 * p + 3.0 * q + q * q / p;
    }
    sub[0] = 0.0;
    sup[k - 1] = 0.0;
    solve_tridiagonal(sub, diag, sup, rhs);
    for (std::size_t j = 0; j < k; ++j) m[j + 1] = rhs[j];
    if (end == SplineEnd::not_a_knot) {
      const double h0 = h[0], h1 = h[1];
      m[0] = m[1] * (1.0 + h0 / h1) - (h0 / h1) * m[2];
      const double p = h[n - 3], q = h[n - 2];
      m[n - 1] = m[n - 2] * (1.0 + q / p) - (q / p) * m[n - 3];
    }
  }

  polys_.resize(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double hi = h[i];
    Poly& p = polys_[i];
    p.a = knots_[i];
    p.b = (knots_[i + 1] - knots_[i]) / hi - hi * (2.0 * m[i] + m[i + 1]) / 6.0;
    p.c = m[i] / 2.0;
    p.d = (m[i + 1] - m[i]) / (6.0 * hi);
  }

  // Dense arc-length table.
  table_u_.clear();
  table_s_.clear();
  knot_s_.assign(n, 0.0);
  table_u_.push_back(0.0);
  table_s_.push_back(0.0);
  double s = 0;
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const auto steps = static_cast<std::size_t>(std::max(1.0, std::ceil(h[i] / kTableStepMm)));
    for (std::size_t j = 1; j <= steps; ++j) {
      const double u0 = knot_u_[i] + h[i] * static_cast<double>(j - 1) / static_cast<double>(steps);
      const double u1 = (j == steps) ? knot_u_[i + 1]
                                     : knot_u_[i] + h[i] * static_cast<double>(j) /
                                                        static_cast<double>(steps);
      s += speed_integral(u0, u1);
      table_u_.push_back(u1);
      table_s_.push_back(s);
    }
    knot_s_[i + 1] = s;
  }
  length_ = s;
  return {};
}

std::size_t SeamCurve::segment_of(double u) const {
  const auto it = std::upper_bound(knot_u_.begin(), knot_u_.end(), u);
  std::size_t i = (it == knot_u_.begin()) ? 0 : static_cast<std::size_t>(it - knot_u_.begin()) - 1;
  return std::min(i, polys_.size() - 1);
}

Vec3 SeamCurve::eval(double u) const {
  const std::size_t i = segment_of(u);
  const Poly& p = polys_[i];
  const double x = u - knot_u_[i];
  return p.a + x * (p.b + x * (p.c + x * p.d));
}

Vec3 SeamCurve::deriv(double u) const {
  const std::size_t i = segment_of(u);
  const Poly& p = polys_[i];
  const double x = u - knot_u_[i];
  return p.b + x * (2.0 * p.c + 3.0 * x * p.d);
}

Vec3 SeamCurve::deriv2(double u) const {
  const std::size_t i = segment_of(u);
  const Poly& p = polys_[i];
  const double x = u - knot_u_[i];
  return 2.0 * p.c + 6.0 * x * p.d;
}

double SeamCurve::speed_integral(double u0, double u1) const {
  const double half = 0.5 * (u1 - u0), mid = 0.5 * (u1 + u0);
  double acc = 0;
  for (std::size_t k = 0; k < kGaussX.size(); ++k) {
    acc += kGaussW[k] * deriv(mid + half * kGaussX[k]).norm();
  }
  return acc * half;
}

double SeamCurve::param_at(double s_mm) const {
  const double s = std::clamp(s_mm, 0.0, length_);
  if (s <= 0.0) return 0.0;
  if (s >= length_) return knot_u_.back();
  const auto it = std::upper_bound(table_s_.begin(), table_s_.end(), s);
  std::size_t j = static_cast<std::size_t>(it - table_s_.begin());
  j = std::clamp<std::size_t>(j, 1, table_s_.size() - 1) - 1;
  const double s0 = table_s_[j], s1 = table_s_[j + 1];
  const double u0 = table_u_[j], u1 = table_u_[j + 1];
  double u = (s1 > s0) ? u0 + (u1 - u0) * (s - s0) / (s1 - s0) : u0;
  for (int it_n = 0; it_n < 3; ++it_n) {
    const double f = s0 + speed_integral(u0, u) - s;
    const double sp = deriv(u).norm();
    if (sp <= 1e-12) break;
    const double du = f / sp;
    u = std::clamp(u - du, u0, u1);
    if (std::abs(du) < 1e-13) break;
  }
  return u;
}

Vec3 SeamCurve::point(double s_mm) const { return eval(param_at(s_mm)); }

Vec3 SeamCurve::tangent(double s_mm) const {
  const Vec3 d = deriv(param_at(s_mm));
  const double nrm = d.norm();
  if (nrm > 1e-15) return d / nrm;
  return (knots_.back() - knots_.front()).normalized();
}

Vec3 SeamCurve::curvature_vector(double s_mm) const {
  const double u = param_at(s_mm);
  const Vec3 d1 = deriv(u);
  const Vec3 d2 = deriv2(u);
  const double sp2 = d1.squaredNorm();
  if (sp2 <= 1e-30) return Vec3::Zero();
  const Vec3 t = d1 / std::sqrt(sp2);
  return (d2 - d2.dot(t) * t) / sp2;
}

Vec3 SeamCurve::point_extended(double s_mm) const {
  if (s_mm < 0.0) return point(0.0) + s_mm * tangent(0.0);
  if (s_mm > length_) return point(length_) + (s_mm - length_) * tangent(length_);
  return point(s_mm);
}

double SeamCurve::closest_arc_length(const Vec3& p) const {
  double best = std::numeric_limits<double>::infinity();
  std::size_t best_j = 0;
  for (std::size_t j = 0; j < table_u_.size(); ++j) {
    const double d2 = (eval(table_u_[j]) - p).squaredNorm();
    if (d2 < best) {
      best = d2;
      best_j = j;
    }
  }
  double s = table_s_[best_j];
  for (int it = 0; it < 20; ++it) {
    const Vec3 c = point(s);
    const Vec3 t = tangent(s);
    const Vec3 k = curvature_vector(s);
    const double g = (c - p).dot(t);
    const double gp = 1.0 + (c - p).dot(k);
    const double step = (std::abs(gp) > 1e-9) ? g / gp : g;
    const double s_new = std::clamp(s - step, 0.0, length_);
    if (std::abs(s_new - s) < 1e-12) {
      s = s_new;
      break;
    }
    s = s_new;
  }
  return s;
}

}  // namespace seamtrack::sim
