#pragma once
// Laser-plane triangulation and the camera -> tool -> base chain (MULTI eq. 2-6).
#include "seamtrack/core/camera_model.hpp"

#include <cmath>
#include <optional>

namespace seamtrack {

/// Laser plane in the camera frame: a*x + b*y + c*z + d = 0 with (a, b, c) a unit normal
/// and d in mm (MULTI eq. 3). Build it with LaserPlane::from_coefficients to normalise.
struct LaserPlane {
  Vec3 normal{0, 0, 1};
  double d_mm = 0;

  static std::optional<LaserPlane> from_coefficients(double a, double b, double c, double d);
  double signed_distance_mm(const Vec3& p) const { return normal.dot(p) + d_mm; }
  /// Where the line origin + t * direction cuts the plane: t (in units of |direction|), none
  /// when the line runs parallel to it (|n . direction| < 1e-9) or the result is not finite.
  std::optional<double> line_parameter(const Vec3& origin, const Vec3& direction) const {
    const double nu = normal.dot(direction);
    if (!(std::abs(nu) >= 1e-9)) return std::nullopt;
    const double t = -signed_distance_mm(origin) / nu;
    if (!std::isfinite(t)) return std::nullopt;
    return t;
  }
};

/// The laser plane given in the camera frame, expressed in another frame (base, tool):
/// a_T_camera takes camera coordinates into it.
LaserPlane plane_in_base(const LaserPlane& plane_camera, const Transform& base_T_camera);

enum class TriangulationStatus {
  ok,
  undistort_failed,    // the pixel is outside the region where the distortion inverts
  ray_parallel,        // the viewing ray is (nearly) parallel to the laser plane
  behind_camera,       // the ray meets the plane behind the camera (z <= 0)
};
const char* to_string(TriangulationStatus s);

struct Triangulated {
  TriangulationStatus status = TriangulationStatus::ok;
  Vec3 p{0, 0, 0};  // camera frame, or base frame from pixel_to_base; valid when ok()
  bool ok() const { return status == TriangulationStatus::ok; }
};

/// The laser-vision sensor: camera, laser plane and hand-eye transform tool_T_camera.
class SensorModel {
 public:
  SensorModel() = default;
  SensorModel(const CameraModel& cam, const LaserPlane& plane, const Transform& tool_T_camera)
      : cam_(cam), plane_(plane), tool_T_cam_(tool_T_camera) {}

  const CameraModel& camera() const { return cam_; }
  const LaserPlane& plane() const { return plane_; }
  const Transform& tool_T_camera() const { return tool_T_cam_; }

  /// Pixel -> point on the laser plane in the camera frame (MULTI eq. 4-5).
  Triangulated pixel_to_camera(const Vec2& uv) const;
  /// Ray (x, y, 1) in undistorted normalized coordinates -> point on the plane.
  Triangulated ray_to_camera(const Vec2& xy) const;
  /// Camera point -> base frame: base_T_tool * tool_T_camera * p (MULTI eq. 6).
  Vec3 camera_to_base(const Vec3& p_cam, const Transform& base_T_tool) const;
  /// Pixel -> base frame in one step.
  Triangulated pixel_to_base(const Vec2& uv, const Transform& base_T_tool) const;

 private:
  CameraModel cam_{};
  LaserPlane plane_{};
  Transform tool_T_cam_ = Transform::Identity();
};

}  // namespace seamtrack
