#include "seamtrack/core/sensor_model.hpp"

#include <cmath>

namespace seamtrack {

std::optional<LaserPlane> LaserPlane::from_coefficients(double a, double b, double c, double d) {
  const Vec3 n(a, b, c);
  const double len = n.norm();
  if (!(len > 1e-12) || !std::isfinite(len) || !std::isfinite(d)) return std::nullopt;
  return LaserPlane{n / len, d / len};
}

const char* to_string(TriangulationStatus s) {
  switch (s) {
    case TriangulationStatus::ok: return "ok";
    case TriangulationStatus::undistort_failed: return "pixel outside the invertible region of the lens model";
    case TriangulationStatus::ray_parallel: return "viewing ray parallel to the laser plane";
    case TriangulationStatus::behind_camera: return "ray meets the laser plane behind the camera";
  }
  return "unknown";
}

Triangulated SensorModel::ray_to_camera(const Vec2& xy) const {
  // p = t * (x, y, 1) with n.p + d = 0 (MULTI eq. 4-5, written for normalized coordinates).
  const Vec3 ray(xy.x(), xy.y(), 1.0);
  const double denom = plane_.normal.dot(ray);
  // Parallel when the ray is within ~1e-6 rad of the plane.
  if (std::abs(denom) < 1e-6 * ray.norm()) return {TriangulationStatus::ray_parallel, Vec3::Zero()};
  const double t = -plane_.d_mm / denom;
  if (!(t > 0)) return {TriangulationStatus::behind_camera, Vec3::Zero()};
  return {TriangulationStatus::ok, ray * t};
}

Triangulated SensorModel::pixel_to_camera(const Vec2& uv) const {
  const auto xy = cam_.pixel_to_normalized(uv);
  if (!xy) return {TriangulationStatus::undistort_failed, Vec3::Zero()};
  return ray_to_camera(*xy);
}

Vec3 SensorModel::camera_to_base(const Vec3& p_cam, const Transform& base_T_tool) const {
  return base_T_tool * (tool_T_cam_ * p_cam);
}

Triangulated SensorModel::pixel_to_base(const Vec2& uv, const Transform& base_T_tool) const {
  Triangulated r = pixel_to_camera(uv);
  if (r.ok()) r.p = camera_to_base(r.p, base_T_tool);
  return r;
}

LaserPlane plane_in_base(const LaserPlane& plane_camera, const Transform& base_T_camera) {
  LaserPlane p;
  p.normal = base_T_camera.linear() * plane_camera.normal;
  const double nrm = p.normal.norm();
  p.normal /= nrm;
  p.d_mm = plane_camera.d_mm / nrm - p.normal.dot(base_T_camera.translation());
  return p;
}

}  // namespace seamtrack
