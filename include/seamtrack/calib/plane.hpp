#pragma once
// Laser plane from board / laser-on pairs (MULTI §2.3.2, eq. 7-10): the board pose of each
// pair from its checkerboard, the stripe's sub-pixel centre line in the laser image (the
// extract library's CenterLineExtractor), each stripe pixel's ray intersected with the
// board plane (Z_w = 0), the points of all pairs fitted with a plane: RANSAC against stray
// points, then a least-squares (SVD) fit of the inliers.
#include "seamtrack/calib/board.hpp"
#include "seamtrack/core/sensor_model.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace seamtrack::calib {

struct PlanePair {
  std::string name;  // for the messages, e.g. "pair-03"
  cv::Mat board;     // laser off
  cv::Mat laser;     // same pose, laser on
};

struct PlaneCalibOptions {
  int min_pairs = 3;
  int min_points_per_pair = 100;   // stripe points on the board
  double ransac_threshold_mm = 0.08;
  int ransac_iterations = 400;
  std::uint64_t seed = 1;
  double stripe_fwhm_px = 5;       // expected stripe width
  int stride_px = 2;               // use every n-th column of the stripe
};

struct PlanePairReport {
  std::string name;
  bool used = false;
  int stripe_points = 0;  // 3D points from this pair
  int inliers = 0;
  double board_rms_px = 0;
  double distance_mm = 0;  // camera to the board centre
  double tilt_deg = 0;
  std::string problem;
};

struct PlaneCalibResult {
  LaserPlane plane{};
  double rms_mm = 0;  // inliers' distance to the plane
  double max_mm = 0;  // inliers'
  int points = 0, inliers = 0;
  int used_pairs = 0;
  double distance_min_mm = 0, distance_max_mm = 0;  // spread of the poses
  double tilt_min_deg = 0, tilt_max_deg = 0;
  double depth_span_mm = 0;  // extent of the points along the plane's depth direction
  std::vector<PlanePairReport> pairs;
  std::vector<std::string> warnings;
  std::vector<Vec3> points_camera;  // all 3D points (camera frame)
};

/// Throws CalibError(bad_input) with too few usable pairs or collinear points.
PlaneCalibResult calibrate_plane(const std::vector<PlanePair>& pairs, const CameraModel& cam, const BoardSpec& b,
                                 const PlaneCalibOptions& o = {});

/// Least-squares plane through points (SVD); the normal points away from the camera (c >= 0).
/// Also returns the singular values (ascending) for degeneracy checks.
LaserPlane fit_plane(const std::vector<Vec3>& pts, Vec3* singular_values = nullptr);

}  // namespace seamtrack::calib
