#include "seamtrack/core/camera_model.hpp"

#include <cmath>

namespace seamtrack {
namespace {

struct BrownEval {
  Vec2 xd;
  Eigen::Matrix2d jac;
};

// OpenCV's distortion (k1 k2 p1 p2 k3) and its Jacobian with respect to (x, y).
BrownEval brown(const Distortion& d, const Vec2& p) {
  const double x = p.x(), y = p.y();
  const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double radial = 1 + d.k1 * r2 + d.k2 * r4 + d.k3 * r6;
  const double dradial_dr2 = d.k1 + 2 * d.k2 * r2 + 3 * d.k3 * r4;
  BrownEval e;
  e.xd.x() = x * radial + 2 * d.p1 * x * y + d.p2 * (r2 + 2 * x * x);
  e.xd.y() = y * radial + d.p1 * (r2 + 2 * y * y) + 2 * d.p2 * x * y;
  const double drx = dradial_dr2 * 2 * x, dry = dradial_dr2 * 2 * y;
  e.jac(0, 0) = radial + x * drx + 2 * d.p1 * y + 6 * d.p2 * x;
  e.jac(0, 1) = x * dry + 2 * d.p1 * x + 2 * d.p2 * y;
  e.jac(1, 0) = y * drx + 2 * d.p1 * x + 2 * d.p2 * y;
  e.jac(1, 1) = radial + y * dry + 6 * d.p1 * y + 2 * d.p2 * x;
  return e;
}

}  // namespace

std::optional<Vec2> CameraModel::distort(const Vec2& xy) const {
  switch (d_.model) {
    case DistortionModel::none:
      return xy;
    case DistortionModel::brown:
      return brown(d_, xy).xd;
    case DistortionModel::division: {
      const double disc = 1 - 4 * d_.k * xy.squaredNorm();
      if (disc < 0) return std::nullopt;
      return xy * (2 / (1 + std::sqrt(disc)));
    }
  }
  return std::nullopt;
}

std::optional<Vec2> CameraModel::undistort(const Vec2& xd) const {
  switch (d_.model) {
    case DistortionModel::none:
      return xd;
    case DistortionModel::division: {
      const double den = 1 + d_.k * xd.squaredNorm();
      if (!(std::abs(den) > 1e-12)) return std::nullopt;
      return Vec2(xd / den);
    }
    case DistortionModel::brown: {
      // Newton iteration on distort(x) = xd, started at xd. Converges in a handful of steps
      // for any pixel inside the calibrated field of view.
      Vec2 x = xd;
      for (int i = 0; i < 50; ++i) {
        const BrownEval e = brown(d_, x);
        const Vec2 f = e.xd - xd;
        if (f.norm() < 1e-15) return x;
        const double det = e.jac.determinant();
        if (!(std::abs(det) > 1e-12)) return std::nullopt;
        const Vec2 step = e.jac.inverse() * f;
        x -= step;
        if (!x.allFinite()) return std::nullopt;
        if (step.norm() < 1e-16) break;
      }
      if ((brown(d_, x).xd - xd).norm() < 1e-12) return x;
      return std::nullopt;
    }
  }
  return std::nullopt;
}

std::optional<Vec2> CameraModel::normalized_to_pixel(const Vec2& xy) const {
  const auto xd = distort(xy);
  if (!xd) return std::nullopt;
  return Vec2(k_.fx_px * xd->x() + k_.cx_px, k_.fy_px * xd->y() + k_.cy_px);
}

std::optional<Vec2> CameraModel::project(const Vec3& p) const {
  if (!(p.z() > 0)) return std::nullopt;
  return normalized_to_pixel(Vec2(p.x() / p.z(), p.y() / p.z()));
}

std::optional<Vec2> CameraModel::pixel_to_normalized(const Vec2& uv) const {
  const Vec2 xd((uv.x() - k_.cx_px) / k_.fx_px, (uv.y() - k_.cy_px) / k_.fy_px);
  return undistort(xd);
}

}  // namespace seamtrack
