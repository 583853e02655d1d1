#pragma once
// Hand-eye calibration from robot poses and board images.
//
// Sensor on the tool (the seam tracker): A_i = camera_T_board (board pose per image),
// B_i = base_T_tool (the controller's pose); solve AX = XB for X = tool_T_camera with
// OpenCV calibrateHandEye (Tsai, Park, Horaud, Andreff, Daniilidis) and calibrateRobotWorldHandEye
// (Shah, Li: AX = ZB, X and Z = base_T_board together), keep the one with the smallest
// residual. Sensor fixed in the cell (board on the tool): X = base_T_camera, Z = tool_T_board.
//
// Then Levenberg-Marquardt on the translation and rotation errors of ASSY §4 (eq. 3-7):
// every view gives Z_i = C_i X A_i (C_i = B_i, or B_i^-1 for a fixed sensor), the board pose
// it implies; minimise over X and Z the spread E_T,i = |t_Z,i - t_Z| and the rotation
// differences (small-angle, about x, y, z). Reported like ASSY Fig. 5: mean translation
// error and mean rotation errors about x, y and z.
#include "seamtrack/calib/board.hpp"

#include <string>
#include <vector>

namespace seamtrack::calib {

enum class Mount { tool, fixed };

struct HandEyeView {
  std::string name;
  cv::Mat board;  // the board image at this robot pose
  Transform base_T_tool = Transform::Identity();
};

struct HandEyeOptions {
  Mount mount = Mount::tool;
  int min_views = 6;
  double min_rotation_deg = 10;  // the robot's orientations must differ this much (pairwise max)
  double max_board_rms_px = 1.5;
  bool refine = true;
  double rotation_weight_mm = 150;  // 1 rad of rotation error counts as this many mm in the refinement
};

/// ASSY eq. 5-6: errors of the implied board poses Z_i about their mean.
struct HandEyeErrors {
  double mean_t_mm = 0, max_t_mm = 0;
  double mean_rx_deg = 0, mean_ry_deg = 0, mean_rz_deg = 0;
  double max_r_deg = 0;
  std::vector<double> t_mm;   // per view
  std::vector<Vec3> r_deg;    // per view, |about x|, |about y|, |about z|
};

struct HandEyeMethod {
  std::string name;
  bool ok = false;
  Transform X = Transform::Identity();
  HandEyeErrors errors;
};

struct HandEyeResult {
  Mount mount = Mount::tool;
  Transform X = Transform::Identity();  // tool_T_camera (tool mount) or base_T_camera (fixed)
  Transform Z = Transform::Identity();  // base_T_board (tool mount) or tool_T_board (fixed)
  std::string method;                   // the closed-form solution refined
  std::vector<HandEyeMethod> methods;
  HandEyeErrors before, after;          // of the chosen method, and after refinement
  int used_views = 0;
  double rotation_spread_deg = 0;
  std::vector<std::string> rejected;
  std::vector<std::string> warnings;
};

/// With the board poses already measured (A_i) and the robot poses (B_i).
HandEyeResult solve_hand_eye(const std::vector<Transform>& base_T_tool, const std::vector<Transform>& camera_T_board,
                             const HandEyeOptions& o = {});

/// From images: finds the boards, measures their poses with the camera model, then solves.
/// Throws CalibError(bad_input) with too few views, a board with an ambiguous origin or
/// robot poses that do not rotate enough.
HandEyeResult calibrate_hand_eye(const std::vector<HandEyeView>& views, const CameraModel& cam, const BoardSpec& b,
                                 const HandEyeOptions& o = {});

/// ASSY eq. 3-6 for a given X (Z is the mean of the Z_i when not given).
HandEyeErrors hand_eye_errors(const std::vector<Transform>& base_T_tool, const std::vector<Transform>& camera_T_board,
                              Mount mount, const Transform& X, const Transform* Z = nullptr, Transform* Z_mean = nullptr);

}  // namespace seamtrack::calib
