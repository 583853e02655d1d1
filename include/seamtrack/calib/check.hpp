#pragma once
// The square check of MULTI §4.1 (eq. 26): the board placed so that the laser line runs
// along the edge of a row of squares; the row's inner corners are triangulated through the
// calibrated laser plane (pixel -> camera point) and each square's side is compared with
// the board's: e_i = |P_i,L - P_i,R| - s.
#include "seamtrack/calib/camera.hpp"
#include "seamtrack/core/sensor_model.hpp"

#include <string>
#include <vector>

namespace seamtrack::calib {

struct CheckOptions {
  double max_line_offset_px = 1.5;  // the laser line must run this close to a row of corners
  double stripe_fwhm_px = 5;
};

struct SquareMeasurement {
  std::string pair;
  int row = 0, index = 0;  // square between corners (index, row) and (index + 1, row)
  double length_mm = 0;
  double error_mm = 0;     // eq. 26 (signed)
};

struct CheckPairReport {
  std::string name;
  bool used = false;
  int row = -1;
  double line_offset_px = 0;  // mean distance of the stripe to that row of corners
  std::string problem;
};

struct CheckResult {
  std::vector<SquareMeasurement> squares;
  std::vector<CheckPairReport> pairs;
  double mean_abs_error_mm = 0, mean_error_mm = 0, min_error_mm = 0, max_error_mm = 0, rms_error_mm = 0;
  std::vector<std::string> warnings;
};

/// Throws CalibError(bad_input) when no pair has the laser line on a row of corners.
CheckResult square_check(const std::vector<NamedImage>& boards, const std::vector<NamedImage>& lasers,
                         const SensorModel& sensor, const BoardSpec& b, const CheckOptions& o = {});

}  // namespace seamtrack::calib
