#pragma once
#include <string>
// Rigid transforms, robot poses and their conversions. Units: millimetres and radians.
//
// Robot pose convention (RTTW eq. 7-11, MULTI eq. 6): a pose X Y Z Rx Ry Rz is the
// translation T = [X Y Z] and the rotation R = Rz(Rz) * Ry(Ry) * Rx(Rx), i.e. fixed-axis
// roll about X first, then pitch about Y, then yaw about Z. A Transform maps points from
// its child frame to its parent frame: p_parent = T * p_child (base_T_tool * p_tool).
#include <Eigen/Geometry>

#include <cstdint>
#include <optional>
#include <span>

namespace seamtrack {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;
using Quat = Eigen::Quaterniond;
using Transform = Eigen::Isometry3d;

/// Robot pose as the controller shows it: position in mm, fixed-axis angles in radians.
struct XyzRxRyRz {
  double x_mm = 0, y_mm = 0, z_mm = 0;
  double rx_rad = 0, ry_rad = 0, rz_rad = 0;
};

/// Elementary rotations (RTTW eq. 9-11).
Mat3 rot_x(double rad);
Mat3 rot_y(double rad);
Mat3 rot_z(double rad);

/// R = Rz * Ry * Rx (RTTW eq. 7).
Mat3 rotation_from_rpy(double rx_rad, double ry_rad, double rz_rad);
/// Inverse of rotation_from_rpy; returns (rx, ry, rz) with ry in [-pi/2, pi/2]. At the
/// gimbal lock (|ry| = pi/2) rx is set to 0 and the whole remaining rotation goes to rz.
Vec3 rpy_from_rotation(const Mat3& r);

Transform transform_from_xyzrpy(const XyzRxRyRz& p);
XyzRxRyRz xyzrpy_from_transform(const Transform& t);
Transform make_transform(const Mat3& r, const Vec3& t_mm);
/// "X,Y,Z,RX,RY,RZ" (mm, degrees; fixed-axis angles as transform_from_xyzrpy) as the
/// programs take a pose on their command line. False with `error` naming what is wrong.
bool parse_pose_text(const std::string& text, Transform& out, std::string& error);

/// Axis-angle vector (unit axis times angle in [0, pi]) and back.
Vec3 rotation_vector_from_matrix(const Mat3& r);
Mat3 matrix_from_rotation_vector(const Vec3& rv);

/// Angle in radians of the rotation a^-1 * b (0 .. pi).
double rotation_angle_between(const Mat3& a, const Mat3& b);

/// Interpolates between two transforms: linear in translation, SLERP in rotation.
/// s = 0 gives a, s = 1 gives b; s outside [0, 1] extrapolates the translation and clamps
/// nothing, so callers decide whether extrapolation is acceptable.
Transform interpolate(const Transform& a, const Transform& b, double s);

/// A pose with its monotonic timestamp in seconds.
struct StampedPose {
  double t_s = 0;
  Transform pose = Transform::Identity();
};

/// Pose at time t from a history sorted by increasing time (no allocation, no I/O).
/// Interpolates between the two samples that bracket t. Returns nullopt when the history is
/// empty or t lies outside [first.t - max_extrapolation_s, last.t + max_extrapolation_s];
/// inside that margin the nearest two samples are extrapolated.
std::optional<Transform> pose_at(std::span<const StampedPose> history, double t_s,
                                 double max_extrapolation_s = 0.0);

}  // namespace seamtrack
