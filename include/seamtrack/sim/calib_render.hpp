#pragma once
// Calibration images with known truth: a planar checkerboard at a given pose seen through
// the CameraModel (lens distortion included), and the same board with the laser on (the
// laser plane's line on the board plane), as MULTI §2.3.2 Fig. 4 (a)-(b).
//
// Board frame (OpenCV's object points): inner corner (i, j) is at (i * s, j * s, 0),
// i = 0 .. cols - 1 along +X, j = 0 .. rows - 1 along +Y; +Z points into the board (away
// from a camera that sees its front). The square whose corner nearest the origin is corner
// (0, 0), i.e. the square [0, s] x [0, s], is black; squares alternate from there. The
// board has (cols + 1) x (rows + 1) squares and a white margin around them.
//
// Rendering: every pixel is traced back to the board plane (exact per-pixel undistortion
// on a coarse grid, bilinearly interpolated: < 0.001 px error for the reference lens);
// pixels near an edge are supersampled n x n, so edges are antialiased; Gaussian pixel
// noise, deterministic for (seed, image index). The laser stripe has a Gaussian
// cross-section of the given FWHM around the projected line (distance measured in pixels
// through the local Jacobian), scaled by the board's laser reflectance (white 1, black
// laser_black_albedo), on top of the board seen dimly (laser_ambient).
#include "seamtrack/core/camera_model.hpp"
#include "seamtrack/core/pose.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/hal/image.hpp"

#include <cstdint>
#include <vector>

namespace seamtrack::sim {

struct Checkerboard {
  int cols = 9;            // inner corners along X
  int rows = 6;            // inner corners along Y
  double square_mm = 7.0;  // MULTI §4.1 uses 7 mm squares
  double margin_mm = 7.0;  // white border beyond the outer squares

  /// Inner corner positions in the board frame, row by row (OpenCV's order).
  std::vector<Vec3> corners() const;
  /// Board centre (middle of the inner corners) in the board frame.
  Vec3 centre() const;
  /// The four outer corners of the board (margin included) in the board frame.
  std::vector<Vec3> outline() const;
};

struct CalibImaging {
  std::uint64_t seed = 1;
  double white_gray = 200;
  double black_gray = 35;
  double background_gray = 60;
  double pixel_noise = 2.0;  // std of additive Gaussian gray-level noise
  int supersample = 4;       // n x n samples per pixel near edges
  // Laser-on image.
  double laser_fwhm_px = 5.0;
  double laser_peak_gray = 230;
  double laser_ambient = 0.12;      // board brightness with the laser on, relative
  double laser_black_albedo = 0.6;  // laser reflectance of a black square (white = 1)
};

class CalibRenderer {
 public:
  CalibRenderer(const CameraModel& camera, int width_px, int height_px, const CalibImaging& p = {});

  const CameraModel& camera() const { return cam_; }
  int width() const { return w_; }
  int height() const { return h_; }
  const CalibImaging& params() const { return p_; }

  /// The board at camera_T_board (laser off). index selects the noise.
  void render_board(const Checkerboard& b, const Transform& camera_T_board, std::uint64_t index,
                    hal::Image8& out) const;
  /// The board at camera_T_board with the laser on (plane in the camera frame).
  void render_laser(const Checkerboard& b, const Transform& camera_T_board, const LaserPlane& plane,
                    std::uint64_t index, hal::Image8& out) const;

  /// Whether the whole board (margin included) projects inside the image with `border_px`
  /// to spare and faces the camera.
  bool board_in_view(const Checkerboard& b, const Transform& camera_T_board, double border_px) const;

 private:
  void render(const Checkerboard& b, const Transform& camera_T_board, const LaserPlane* plane,
              std::uint64_t index, hal::Image8& out) const;

  CameraModel cam_;
  int w_ = 0, h_ = 0;
  CalibImaging p_{};
  // Undistorted normalized coordinates on a coarse grid (kGrid px), (gw_ x gh_) nodes.
  int gw_ = 0, gh_ = 0;
  std::vector<double> gx_, gy_;
  std::vector<std::uint8_t> gvalid_;
  std::vector<float> noise_table_;
};

// ---- Views with known truth for each calibration step ----------------------------------

/// Board poses (camera_T_board) for intrinsic calibration: the board fully in view, spread
/// over the image, tilted 0 .. ~40 deg about varying axes, 130 .. 175 mm away.
std::vector<Transform> camera_calibration_views(const CalibRenderer& r, const Checkerboard& b, int n,
                                                std::uint64_t seed);
/// Board poses for the laser-plane step: the laser line crosses the board's middle, the
/// board at depths along the plane and with varied tilts.
std::vector<Transform> plane_calibration_views(const CalibRenderer& r, const Checkerboard& b,
                                               const LaserPlane& plane, int n, std::uint64_t seed);
/// Board poses for the square check (MULTI §4.1): a row of inner corners lies in the laser
/// plane, so the laser line runs along the edge of a row of squares.
std::vector<Transform> check_views(const CalibRenderer& r, const Checkerboard& b, const LaserPlane& plane,
                                   int n, std::uint64_t seed);

/// Hand-eye data: a board fixed in the cell at base_T_board, the sensor on the tool at
/// tool_T_camera; robot poses base_T_tool so that the camera sees the board from
/// camera_calibration_views-like poses with rotations about every axis. `reported` adds the
/// robot's pose noise (translation std mm, rotation std rad) to what the controller reports.
struct HandEyeViews {
  std::vector<Transform> base_T_tool;      // true
  std::vector<Transform> reported;         // as the controller reports them (noisy)
  std::vector<Transform> camera_T_board;   // true
};
HandEyeViews hand_eye_views(const CalibRenderer& r, const Checkerboard& b, const Transform& base_T_board,
                            const Transform& tool_T_camera, int n, double noise_mm, double noise_rad,
                            std::uint64_t seed);

}  // namespace seamtrack::sim
