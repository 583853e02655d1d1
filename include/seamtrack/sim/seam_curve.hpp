#pragma once
// A smooth 3D seam curve for the simulator: a cubic spline through base-frame points (mm),
// parametrised by arc length. Pure code: built once at start-up, then const and
// allocation-free to evaluate.
//
// Construction: one cubic spline per coordinate in the chord-length parameter u
// (u_0 = 0, u_{i+1} = u_i + |P_{i+1} - P_i|), natural or not-a-knot end conditions
// (2 points give the straight line; 3 points with not-a-knot give the parabola), then a
// dense arc-length table (every <= 0.1 mm of u, each interval integrated by 5-point
// Gauss-Legendre) that maps s -> u; each look-up is refined by Newton steps, so point(s)
// is accurate to ~1e-9 mm in s.
#include "seamtrack/core/pose.hpp"

#include <optional>
#include <span>
#include <string>
#include <vector>

namespace seamtrack::sim {

enum class SplineEnd {
  natural,     // zero second derivative at both ends
  not_a_knot,  // third derivative continuous at the second and last-but-one knots
};

struct SeamCurveResult;

class SeamCurve {
 public:
  /// Builds the curve; throws std::invalid_argument with the same message create() gives.
  explicit SeamCurve(std::span<const Vec3> points_mm, SplineEnd end = SplineEnd::not_a_knot);

  /// Builds the curve or says why not: fewer than 2 points, a non-finite coordinate, two
  /// consecutive points closer than 1e-6 mm. Never throws for bad input.
  static SeamCurveResult create(std::span<const Vec3> points_mm,
                                SplineEnd end = SplineEnd::not_a_knot);
  /// The error create() would report, or "" when the points are acceptable.
  static std::string validate(std::span<const Vec3> points_mm);

  double length() const { return length_; }
  /// Point at arc length s (mm); s is clamped to [0, length()].
  Vec3 point(double s_mm) const;
  /// Unit tangent at arc length s; s is clamped to [0, length()].
  Vec3 tangent(double s_mm) const;
  /// d^2 C / ds^2 at s (the curvature vector, its norm is the curvature in 1/mm).
  Vec3 curvature_vector(double s_mm) const;
  /// Point with the curve continued along its end tangents outside [0, length()]
  /// (used to tell "before the start" from "after the end").
  Vec3 point_extended(double s_mm) const;
  /// Arc length of the curve point nearest to p (global search, then refined).
  double closest_arc_length(const Vec3& p_mm) const;

  /// The points the curve was built through and their arc lengths.
  std::span<const Vec3> knots() const { return knots_; }
  double knot_arc_length(std::size_t i) const { return knot_s_.at(i); }
  SplineEnd end_condition() const { return end_; }

 private:
  SeamCurve() = default;
  std::string build(std::span<const Vec3> points_mm, SplineEnd end);

  struct Poly {  // C(u) = a + b x + c x^2 + d x^3, x = u - u0
    Vec3 a, b, c, d;
  };
  std::size_t segment_of(double u) const;
  Vec3 eval(double u) const;
  Vec3 deriv(double u) const;
  Vec3 deriv2(double u) const;
  double speed_integral(double u0, double u1) const;  // integral of |C'(u)| du
  double param_at(double s_mm) const;                  // s (clamped) -> u

  std::vector<Vec3> knots_;
  std::vector<double> knot_u_;  // chord-length parameter of each knot
  std::vector<double> knot_s_;  // arc length of each knot
  std::vector<Poly> polys_;
  std::vector<double> table_u_, table_s_;  // dense arc-length table, increasing
  double length_ = 0;
  SplineEnd end_ = SplineEnd::not_a_knot;

};

struct SeamCurveResult {
  std::optional<SeamCurve> curve;
  std::string error;  // empty when curve is set
  bool ok() const { return curve.has_value(); }
};

}  // namespace seamtrack::sim
