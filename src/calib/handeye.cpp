#include "seamtrack/calib/handeye.hpp"

#include <opencv2/calib3d.hpp>

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace seamtrack::calib {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

cv::Mat cv_r(const Mat3& r) {
  cv::Mat m(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m.at<double>(i, j) = r(i, j);
  return m;
}
cv::Mat cv_t(const Vec3& t) {
  cv::Mat m(3, 1, CV_64F);
  for (int i = 0; i < 3; ++i) m.at<double>(i) = t(i);
  return m;
}
Transform from_cv(const cv::Mat& r, const cv::Mat& t) {
  Mat3 rr;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) rr(i, j) = r.at<double>(i, j);
  // Re-orthonormalise (the closed-form solvers return nearly orthonormal matrices).
  const Eigen::JacobiSVD<Mat3> svd(rr, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 q = svd.matrixU() * svd.matrixV().transpose();
  if (q.determinant() < 0) {
    Mat3 u = svd.matrixU();
    u.col(2) = -u.col(2);
    q = u * svd.matrixV().transpose();
  }
  return make_transform(q, Vec3(t.at<double>(0), t.at<double>(1), t.at<double>(2)));
}

Transform implied(const Transform& B, const Transform& X, const Transform& A, Mount m) {
  return (m == Mount::tool ? B : B.inverse()) * X * A;
}

Mat3 mean_rotation(const std::vector<Mat3>& rs) {
  Mat3 s = Mat3::Zero();
  for (const Mat3& r : rs) s += r;
  const Eigen::JacobiSVD<Mat3> svd(s, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 d = Mat3::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) d(2, 2) = -1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

Transform perturbed(const Transform& t, const double* p) {
  Transform out = t;
  out.linear() = t.linear() * matrix_from_rotation_vector(Vec3(p[0], p[1], p[2]));
  out.translation() = t.translation() + Vec3(p[3], p[4], p[5]);
  return out;
}

Eigen::VectorXd residuals(const std::vector<Transform>& B, const std::vector<Transform>& A, Mount m,
                          const Transform& X, const Transform& Z, double w) {
  Eigen::VectorXd r(static_cast<Eigen::Index>(6 * B.size()));
  for (std::size_t i = 0; i < B.size(); ++i) {
    const Transform zi = implied(B[i], X, A[i], m);
    const Vec3 dt = zi.translation() - Z.translation();
    const Vec3 dr = rotation_vector_from_matrix(Z.linear().transpose() * zi.linear()) * w;
    const auto k = static_cast<Eigen::Index>(6 * i);
    r.segment<3>(k) = dt;
    r.segment<3>(k + 3) = dr;
  }
  return r;
}

// Levenberg-Marquardt over X and Z (12 parameters, numeric Jacobian).
void refine(const std::vector<Transform>& B, const std::vector<Transform>& A, Mount m, Transform& X, Transform& Z,
            double w) {
  double lambda = 1e-3;
  Eigen::VectorXd r = residuals(B, A, m, X, Z, w);
  double cost = r.squaredNorm();
  for (int it = 0; it < 100; ++it) {
    Eigen::MatrixXd J(r.size(), 12);
    constexpr double h = 1e-7;
    for (int j = 0; j < 12; ++j) {
      double p[12] = {};
      p[j] = h;
      const Transform xp = perturbed(X, p), zp = perturbed(Z, p + 6);
      J.col(j) = (residuals(B, A, m, xp, zp, w) - r) / h;
    }
    const Eigen::MatrixXd JtJ = J.transpose() * J;
    const Eigen::VectorXd g = J.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 10 && !improved; ++tries) {
      Eigen::MatrixXd Aug = JtJ;
      Aug.diagonal() += lambda * (JtJ.diagonal().array() + 1e-9).matrix();
      const Eigen::VectorXd step = -Aug.ldlt().solve(g);
      const Transform xn = perturbed(X, step.data()), zn = perturbed(Z, step.data() + 6);
      const Eigen::VectorXd rn = residuals(B, A, m, xn, zn, w);
      const double cn = rn.squaredNorm();
      if (cn < cost) {
        const double gain = cost - cn;
        X = xn;
        Z = zn;
        r = rn;
        cost = cn;
        lambda = std::max(lambda / 3, 1e-12);
        improved = true;
        if (gain < 1e-14 * (1 + cost)) return;
      } else {
        lambda *= 4;
      }
    }
    if (!improved) return;
  }
}

}  // namespace

HandEyeErrors hand_eye_errors(const std::vector<Transform>& B, const std::vector<Transform>& A, Mount m,
                              const Transform& X, const Transform* Z, Transform* Z_mean) {
  HandEyeErrors e;
  std::vector<Transform> zs;
  std::vector<Mat3> rs;
  Vec3 tm = Vec3::Zero();
  for (std::size_t i = 0; i < B.size(); ++i) {
    zs.push_back(implied(B[i], X, A[i], m));
    rs.push_back(zs.back().linear());
    tm += zs.back().translation();
  }
  if (zs.empty()) return e;
  tm /= static_cast<double>(zs.size());
  Transform zbar = make_transform(mean_rotation(rs), tm);
  if (Z) zbar = *Z;
  if (Z_mean) *Z_mean = zbar;
  for (const Transform& zi : zs) {
    const double t = (zi.translation() - zbar.translation()).norm();
    const Vec3 d = rpy_from_rotation(zbar.linear().transpose() * zi.linear()).cwiseAbs() * kDeg;
    e.t_mm.push_back(t);
    e.r_deg.push_back(d);
    e.mean_t_mm += t;
    e.mean_rx_deg += d.x();
    e.mean_ry_deg += d.y();
    e.mean_rz_deg += d.z();
    e.max_t_mm = std::max(e.max_t_mm, t);
    e.max_r_deg = std::max(e.max_r_deg, d.maxCoeff());
  }
  const auto n = static_cast<double>(zs.size());
  e.mean_t_mm /= n;
  e.mean_rx_deg /= n;
  e.mean_ry_deg /= n;
  e.mean_rz_deg /= n;
  return e;
}

HandEyeResult solve_hand_eye(const std::vector<Transform>& B, const std::vector<Transform>& A, const HandEyeOptions& o) {
  HandEyeResult res;
  res.mount = o.mount;
  if (B.size() != A.size()) throw CalibError(ErrorKind::bad_input, "robot poses and board poses differ in number");
  if (static_cast<int>(B.size()) < o.min_views)
    throw CalibError(ErrorKind::bad_input, std::to_string(B.size()) + " usable view(s): need at least " +
                                               std::to_string(o.min_views) + " robot poses with the board found");
  // Degenerate motions: AX = XB needs rotations about at least two different axes.
  double spread = 0, axis_spread = 0;
  std::vector<Vec3> axes;
  for (std::size_t i = 1; i < B.size(); ++i) {
    const Mat3 rel = B[0].linear().transpose() * B[i].linear();
    const Vec3 rv = rotation_vector_from_matrix(rel);
    spread = std::max(spread, rv.norm() * kDeg);
    if (rv.norm() * kDeg > 2) axes.push_back(rv.normalized());
  }
  for (std::size_t i = 0; i < axes.size(); ++i)
    for (std::size_t j = i + 1; j < axes.size(); ++j)
      axis_spread = std::max(axis_spread, std::acos(std::clamp(std::abs(axes[i].dot(axes[j])), 0.0, 1.0)) * kDeg);
  res.rotation_spread_deg = spread;
  if (spread < o.min_rotation_deg)
    throw CalibError(ErrorKind::bad_input, "degenerate robot poses: the orientations differ by at most " +
                                               std::to_string(spread) + " deg (need " +
                                               std::to_string(o.min_rotation_deg) +
                                               "): turn the tool 15 .. 40 deg about different axes between poses");
  if (axis_spread < 15)
    throw CalibError(ErrorKind::bad_input,
                     "degenerate robot poses: the tool only rotates about one axis (AX = XB then leaves the "
                     "translation along it free): rotate about two or three different axes");
  std::vector<cv::Mat> rb, tb, ra, ta, rbi, tbi;
  for (std::size_t i = 0; i < B.size(); ++i) {
    const Transform bi = B[i].inverse();
    rb.push_back(cv_r(B[i].linear()));
    tb.push_back(cv_t(B[i].translation()));
    rbi.push_back(cv_r(bi.linear()));
    tbi.push_back(cv_t(bi.translation()));
    ra.push_back(cv_r(A[i].linear()));
    ta.push_back(cv_t(A[i].translation()));
  }
  const bool tool = o.mount == Mount::tool;
  const std::pair<const char*, cv::HandEyeCalibrationMethod> he[] = {
      {"tsai", cv::CALIB_HAND_EYE_TSAI},         {"park", cv::CALIB_HAND_EYE_PARK},
      {"horaud", cv::CALIB_HAND_EYE_HORAUD},     {"andreff", cv::CALIB_HAND_EYE_ANDREFF},
      {"daniilidis", cv::CALIB_HAND_EYE_DANIILIDIS}};
  for (const auto& [name, method] : he) {
    HandEyeMethod hm;
    hm.name = name;
    try {
      cv::Mat r, t;
      cv::calibrateHandEye(tool ? rb : rbi, tool ? tb : tbi, ra, ta, r, t, method);
      hm.X = from_cv(r, t);
      hm.ok = hm.X.matrix().allFinite();
    } catch (const cv::Exception&) {
      hm.ok = false;
    }
    res.methods.push_back(hm);
  }
  const std::pair<const char*, cv::RobotWorldHandEyeCalibrationMethod> rw[] = {
      {"shah (AX=ZB)", cv::CALIB_ROBOT_WORLD_HAND_EYE_SHAH}, {"li (AX=ZB)", cv::CALIB_ROBOT_WORLD_HAND_EYE_LI}};
  for (const auto& [name, method] : rw) {
    HandEyeMethod hm;
    hm.name = name;
    try {
      cv::Mat rw2, tw2, rg, tg;
      // ^cT_w = ^cT_g ^gT_b ^bT_w: "world" is the board, "gripper" the tool (tool mount) or
      // the robot base (fixed sensor), "base" the robot base or the tool.
      cv::calibrateRobotWorldHandEye(ra, ta, tool ? rbi : rb, tool ? tbi : tb, rw2, tw2, rg, tg, method);
      hm.X = from_cv(rg, tg).inverse();
      hm.ok = hm.X.matrix().allFinite();
    } catch (const cv::Exception&) {
      hm.ok = false;
    }
    res.methods.push_back(hm);
  }
  const double w = o.rotation_weight_mm / kDeg;  // per degree
  double best = 1e300;
  const HandEyeMethod* chosen = nullptr;
  for (HandEyeMethod& hm : res.methods) {
    if (!hm.ok) continue;
    hm.errors = hand_eye_errors(B, A, o.mount, hm.X);
    const double score = hm.errors.mean_t_mm + w * (hm.errors.mean_rx_deg + hm.errors.mean_ry_deg + hm.errors.mean_rz_deg);
    if (std::isfinite(score) && score < best) {
      best = score;
      chosen = &hm;
    }
  }
  if (!chosen) throw CalibError(ErrorKind::bad_input, "no hand-eye method found a solution: degenerate robot poses?");
  res.method = chosen->name;
  res.X = chosen->X;
  res.before = hand_eye_errors(B, A, o.mount, res.X, nullptr, &res.Z);
  if (o.refine) refine(B, A, o.mount, res.X, res.Z, o.rotation_weight_mm);
  res.after = hand_eye_errors(B, A, o.mount, res.X, nullptr, &res.Z);
  res.used_views = static_cast<int>(B.size());
  if (res.after.mean_t_mm > 0.5)
    res.warnings.push_back("mean translation error " + std::to_string(res.after.mean_t_mm) +
                           " mm is high (expect < 0.3 mm): check the poses file's order and units (mm, deg, Rz*Ry*Rx)");
  if (spread < 20) res.warnings.push_back("the tool orientations span only " + std::to_string(spread) + " deg: use 20 .. 40");
  return res;
}

HandEyeResult calibrate_hand_eye(const std::vector<HandEyeView>& views, const CameraModel& cam, const BoardSpec& b,
                                 const HandEyeOptions& o) {
  if (!b.oriented())
    throw CalibError(ErrorKind::bad_input,
                     "board " + std::to_string(b.cols) + "x" + std::to_string(b.rows) +
                         " inner corners has an ambiguous origin (both square counts even or both odd): the hand-eye "
                         "step needs a board with one even and one odd number of squares, e.g. 9x6 inner corners");
  std::vector<Transform> B, A;
  std::vector<std::string> rejected;
  for (const HandEyeView& v : views) {
    const auto c = find_corners(v.board, b);
    if (!c) {
      rejected.push_back(v.name + ": board not found");
      continue;
    }
    const BoardPose bp = board_pose(*c, b, cam);
    if (bp.rms_px > o.max_board_rms_px) {
      rejected.push_back(v.name + ": board pose reprojects at " + std::to_string(bp.rms_px) + " px");
      continue;
    }
    B.push_back(v.base_T_tool);
    A.push_back(bp.camera_T_board);
  }
  if (static_cast<int>(B.size()) < o.min_views)
    throw CalibError(ErrorKind::bad_input, std::to_string(B.size()) + " usable view(s): need at least " +
                                               std::to_string(o.min_views) +
                                               (rejected.empty() ? "" : "; rejected: " + join(rejected, "; ")));
  HandEyeResult res = solve_hand_eye(B, A, o);
  res.rejected = rejected;
  for (const auto& r : rejected) res.warnings.push_back("view rejected: " + r);
  return res;
}

}  // namespace seamtrack::calib
