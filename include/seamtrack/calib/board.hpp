#pragma once
// Shared pieces of the calibration steps: errors, the checkerboard, corner detection and
// the board pose. Pure code on cv::Mat (8-bit mono) and the core model types; no file I/O.
//
// Board convention (the simulator's, include/seamtrack/sim/calib_render.hpp): inner corner
// (i, j) at (i * s, j * s, 0) mm, rows of `cols` corners; the square between corners
// (0, 0), (1, 0), (0, 1), (1, 1) is black. find_corners returns the corners in that order
// whatever way round the board is seen, provided one of its square counts (cols + 1,
// rows + 1) is even and the other odd (then a half turn changes the first square's
// colour). Boards with both counts even or both odd are accepted for the camera and plane
// steps, but the hand-eye step rejects them: their origin is ambiguous.
#include "seamtrack/core/camera_model.hpp"
#include "seamtrack/core/pose.hpp"

#include <opencv2/core.hpp>

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace seamtrack::calib {

/// bad_input: exit 2 in the CLI (wrong board, too few views, degenerate poses ...);
/// unreadable: exit 1 (a file that cannot be read).
enum class ErrorKind { bad_input, unreadable };

class CalibError : public std::runtime_error {
 public:
  CalibError(ErrorKind k, const std::string& what) : std::runtime_error(what), kind_(k) {}
  ErrorKind kind() const { return kind_; }

 private:
  ErrorKind kind_;
};

struct BoardSpec {
  int cols = 0;          // inner corners along the board's X
  int rows = 0;          // inner corners along Y
  double square_mm = 0;  // side of a square

  int corner_count() const { return cols * rows; }
  /// Origin unambiguous (one square count even, the other odd).
  bool oriented() const { return ((cols + 1) + (rows + 1)) % 2 == 1; }
  std::vector<cv::Point3f> object_points() const;
};

/// "COLSxROWS" (inner corners, e.g. "9x6") and the square side. Throws bad_input.
BoardSpec parse_board(const std::string& cols_x_rows, double square_mm);

/// Inner corners with sub-pixel refinement (cv::findChessboardCorners + cornerSubPix) in
/// the board's order (see above); nullopt when the board is not found.
std::optional<std::vector<cv::Point2f>> find_corners(const cv::Mat& gray, const BoardSpec& b);

/// Board pose from its corners (solvePnP on the undistorted corners, so every lens model of
/// CameraModel works) and the RMS reprojection error of the corners.
struct BoardPose {
  Transform camera_T_board = Transform::Identity();
  double rms_px = 0;
  double tilt_deg = 0;     // angle between the board normal and the optical axis
  double distance_mm = 0;  // camera to the board centre
};
BoardPose board_pose(const std::vector<cv::Point2f>& corners, const BoardSpec& b, const CameraModel& cam);

/// OpenCV's camera matrix and (k1 k2 p1 p2 k3) distortion vector of a brown/none model.
cv::Mat camera_matrix(const Intrinsics& k);
cv::Mat dist_coeffs(const Distortion& d);

/// "a, b, c" (for lists of names in messages).
std::string join(const std::vector<std::string>& v, const std::string& sep = ", ");

}  // namespace seamtrack::calib
