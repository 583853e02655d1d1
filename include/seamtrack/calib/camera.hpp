#pragma once
// Camera intrinsics and lens distortion from checkerboard views (OpenCV calibrateCamera,
// Brown model k1 k2 p1 p2 [k3]).
#include "seamtrack/calib/board.hpp"

#include <string>
#include <vector>

namespace seamtrack::calib {

struct NamedImage {
  std::string name;  // file name, for the messages
  cv::Mat gray;      // 8-bit mono
};

struct CameraCalibOptions {
  int min_views = 6;              // boards found, after rejections
  double max_view_rms_px = 1.0;   // views reprojecting worse are rejected and the solve redone
  bool fix_k3 = true;             // k3 = 0 (enough for most machine-vision lenses)
  double min_coverage = 0.6;      // warn below: fraction of a 4 x 4 image grid holding corners
  double min_max_tilt_deg = 15;   // warn when no view is tilted this much
};

struct CameraViewReport {
  std::string name;
  bool found = false;
  bool used = false;
  double rms_px = 0;
  double tilt_deg = 0;
  double distance_mm = 0;
  std::string problem;  // why it was rejected
};

struct CameraCalibResult {
  Intrinsics intrinsics{};
  Distortion distortion{};
  double rms_px = 0;  // over all corners of the used views
  int used_views = 0;
  cv::Size image_size;
  std::vector<CameraViewReport> views;
  std::vector<std::string> rejected;  // "name: reason"
  std::vector<std::string> warnings;
  double coverage = 0;      // fraction of the 4 x 4 grid cells holding a corner
  double max_tilt_deg = 0;
  double tilt_axis_spread_deg = 0;  // spread of the tilt axes' directions (0 = all about one axis)
};

/// Throws CalibError(bad_input) on too few usable views or mixed image sizes.
CameraCalibResult calibrate_camera(const std::vector<NamedImage>& images, const BoardSpec& b,
                                   const CameraCalibOptions& o = {});

}  // namespace seamtrack::calib
