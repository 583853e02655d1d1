#include "seamtrack/core/pose.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace seamtrack {

Mat3 rot_x(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Mat3 r;
  r << 1, 0, 0, 0, c, -s, 0, s, c;
  return r;
}

Mat3 rot_y(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Mat3 r;
  r << c, 0, s, 0, 1, 0, -s, 0, c;
  return r;
}

Mat3 rot_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Mat3 r;
  r << c, -s, 0, s, c, 0, 0, 0, 1;
  return r;
}

Mat3 rotation_from_rpy(double rx, double ry, double rz) { return rot_z(rz) * rot_y(ry) * rot_x(rx); }

Vec3 rpy_from_rotation(const Mat3& r) {
  // R(2,0) = -sin(ry); cos(ry) >= 0 on the principal branch.
  const double sy = std::clamp(-r(2, 0), -1.0, 1.0);
  const double ry = std::asin(sy);
  const double cy = std::hypot(r(2, 1), r(2, 2));
  if (cy > 1e-9) {
    return {std::atan2(r(2, 1), r(2, 2)), ry, std::atan2(r(1, 0), r(0, 0))};
  }
  // Gimbal lock: only rz - rx (or rz + rx) is defined; put it all in rz.
  return {0.0, sy > 0 ? std::numbers::pi / 2 : -std::numbers::pi / 2, std::atan2(-r(0, 1), r(1, 1))};
}

Transform make_transform(const Mat3& r, const Vec3& t) {
  Transform x = Transform::Identity();
  x.linear() = r;
  x.translation() = t;
  return x;
}

Transform transform_from_xyzrpy(const XyzRxRyRz& p) {
  return make_transform(rotation_from_rpy(p.rx_rad, p.ry_rad, p.rz_rad), Vec3(p.x_mm, p.y_mm, p.z_mm));
}

XyzRxRyRz xyzrpy_from_transform(const Transform& t) {
  const Vec3 rpy = rpy_from_rotation(t.linear());
  const Vec3 p = t.translation();
  return {p.x(), p.y(), p.z(), rpy.x(), rpy.y(), rpy.z()};
}

Vec3 rotation_vector_from_matrix(const Mat3& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.axis() * aa.angle();
}

Mat3 matrix_from_rotation_vector(const Vec3& rv) {
  const double angle = rv.norm();
  if (angle < 1e-300) return Mat3::Identity();
  return Eigen::AngleAxisd(angle, rv / angle).toRotationMatrix();
}

double rotation_angle_between(const Mat3& a, const Mat3& b) {
  const Quat qa(a), qb(b);
  return qa.angularDistance(qb);
}

Transform interpolate(const Transform& a, const Transform& b, double s) {
  const Quat qa(a.linear()), qb(b.linear());
  const double sr = std::clamp(s, 0.0, 1.0);  // SLERP does not extrapolate meaningfully
  const Quat q = qa.slerp(sr, qb);
  const Vec3 t = a.translation() + s * (b.translation() - a.translation());
  return make_transform(q.toRotationMatrix(), t);
}

std::optional<Transform> pose_at(std::span<const StampedPose> h, double t, double max_extra) {
  if (h.empty()) return std::nullopt;
  if (t < h.front().t_s - max_extra || t > h.back().t_s + max_extra) return std::nullopt;
  if (h.size() == 1) return h.front().pose;
  // First sample with time >= t.
  auto it = std::lower_bound(h.begin(), h.end(), t,
                             [](const StampedPose& p, double tt) { return p.t_s < tt; });
  std::size_t hi = static_cast<std::size_t>(it - h.begin());
  if (hi == 0) hi = 1;
  if (hi >= h.size()) hi = h.size() - 1;
  const StampedPose& a = h[hi - 1];
  const StampedPose& b = h[hi];
  const double dt = b.t_s - a.t_s;
  if (!(dt > 0)) return b.pose;
  return interpolate(a.pose, b.pose, (t - a.t_s) / dt);
}

bool parse_pose_text(const std::string& text, Transform& out, std::string& error) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size() || !std::isfinite(v.back())) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      error = "'" + item + "' is not a number";
      return false;
    }
  }
  if (v.size() != 6) {
    error = "expected 6 numbers X,Y,Z,RX,RY,RZ (mm, deg), got " + std::to_string(v.size());
    return false;
  }
  constexpr double kDeg = std::numbers::pi / 180.0;
  out = transform_from_xyzrpy({v[0], v[1], v[2], v[3] * kDeg, v[4] * kDeg, v[5] * kDeg});
  return true;
}

}  // namespace seamtrack
