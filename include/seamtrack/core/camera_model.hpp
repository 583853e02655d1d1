#pragma once
// Pinhole camera with lens distortion (MULTI eq. 1-2, RTTW eq. 2-3). Pure functions.
//
// Pixel (u, v) <-> normalized image coordinates (x, y) = (X/Z, Y/Z) of a camera point.
// Distortion maps undistorted normalized coordinates to distorted ones:
//   brown    : OpenCV's k1 k2 p1 p2 k3 model (the default; calibrations come from OpenCV)
//   division : one-coefficient division model, RTTW eq. 2: x_d = 2 x / (1 + sqrt(1 - 4 k r^2)),
//              equivalently x = x_d / (1 + k r_d^2); k in normalized units.
#include "seamtrack/core/pose.hpp"

#include <optional>

namespace seamtrack {

struct Intrinsics {
  double fx_px = 1, fy_px = 1, cx_px = 0, cy_px = 0;
};

enum class DistortionModel { none, brown, division };

struct Distortion {
  DistortionModel model = DistortionModel::none;
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;  // brown
  double k = 0;                                    // division
};

class CameraModel {
 public:
  CameraModel() = default;
  CameraModel(const Intrinsics& k, const Distortion& d) : k_(k), d_(d) {}

  const Intrinsics& intrinsics() const { return k_; }
  const Distortion& distortion() const { return d_; }

  /// Undistorted normalized -> distorted normalized. nullopt where the model has no image
  /// (division model with k > 0 beyond r^2 = 1 / (4k)).
  std::optional<Vec2> distort(const Vec2& xy) const;
  /// Distorted normalized -> undistorted normalized. Newton iteration to 1e-14; nullopt
  /// when it does not converge (far outside the calibrated field of view).
  std::optional<Vec2> undistort(const Vec2& xy_d) const;

  /// Camera point (mm) -> pixel, with distortion. nullopt behind or on the camera plane.
  std::optional<Vec2> project(const Vec3& p_cam) const;
  /// Pixel -> undistorted normalized coordinates (the ray (x, y, 1)).
  std::optional<Vec2> pixel_to_normalized(const Vec2& uv) const;
  /// Undistorted normalized -> pixel (applies distortion).
  std::optional<Vec2> normalized_to_pixel(const Vec2& xy) const;

 private:
  Intrinsics k_{};
  Distortion d_{};
};

}  // namespace seamtrack
