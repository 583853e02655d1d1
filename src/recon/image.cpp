// Reconstruction stages on the grid: poses (eq. 1), the base-frame cloud, the height-difference
// gray image (eq. 2), the image processing chain (Table 1) and the seam edge points.
#include "seamtrack/recon/recon.hpp"

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace seamtrack::recon {

std::vector<Transform> profile_poses(const Transform& start_pose, const Transform& end_pose, int n) {
  std::vector<Transform> out;
  if (n <= 0) return out;
  out.reserve(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double s = n == 1 ? 0.0 : static_cast<double>(k) / static_cast<double>(n - 1);
    out.push_back(interpolate(start_pose, end_pose, s));
  }
  return out;
}

std::size_t Cloud::valid_count() const {
  return static_cast<std::size_t>(std::count(valid.begin(), valid.end(), static_cast<unsigned char>(1)));
}

Cloud base_cloud(const Scan& scan, const Transform& tool_T_camera) {
  Cloud c;
  int lo = std::numeric_limits<int>::max(), hi = std::numeric_limits<int>::min();
  for (const Segment& s : scan.segments) {
    c.rows += static_cast<int>(s.profiles.size());
    for (const Profile& p : s.profiles) {
      if (p.points.empty()) continue;
      lo = std::min(lo, p.points.front().column);
      hi = std::max(hi, p.points.back().column);
    }
  }
  if (lo > hi) {
    lo = 0;
    hi = -1;
  }
  c.col0 = lo;
  c.cols = hi - lo + 1;
  const std::size_t n = static_cast<std::size_t>(c.rows) * static_cast<std::size_t>(std::max(c.cols, 0));
  c.p.assign(n, Vec3::Zero());
  c.valid.assign(n, 0);
  const Transform tool_T_profile = scan.frame == ProfileFrame::camera ? tool_T_camera : Transform::Identity();
  int row = 0;
  for (std::size_t si = 0; si < scan.segments.size(); ++si) {
    const Segment& s = scan.segments[si];
    const std::vector<Transform> poses = profile_poses(s.start_pose, s.end_pose, static_cast<int>(s.profiles.size()));
    for (std::size_t k = 0; k < s.profiles.size(); ++k, ++row) {
      const Transform base_T_profile = poses[k] * tool_T_profile;
      c.segment.push_back(static_cast<int>(si));
      c.pose.push_back(poses[k]);
      for (const ProfilePoint& pt : s.profiles[k].points) {
        const std::size_t idx = static_cast<std::size_t>(row) * static_cast<std::size_t>(c.cols) +
                                static_cast<std::size_t>(pt.column - c.col0);
        c.p[idx] = base_T_profile * pt.p;
        c.valid[idx] = 1;
      }
    }
  }
  return c;
}

cv::Mat height_difference_image(const Cloud& cloud, const Vec3& up, int k_px, double* dz_max_mm) {
  const int kk = std::max(1, k_px);
  cv::Mat img(cloud.rows, std::max(cloud.cols, 1), CV_8UC1, cv::Scalar(0));
  std::vector<float> dz(static_cast<std::size_t>(cloud.rows) * static_cast<std::size_t>(std::max(cloud.cols, 1)), -1.0f);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int i = 0; i < cloud.rows; ++i) {
    for (int j = kk; j < cloud.cols; ++j) {
      if (!cloud.ok(i, j) || !cloud.ok(i, j - kk)) continue;
      const double d = std::abs((cloud.at(i, j) - cloud.at(i, j - kk)).dot(up));
      dz[static_cast<std::size_t>(i) * static_cast<std::size_t>(cloud.cols) + static_cast<std::size_t>(j)] = static_cast<float>(d);
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
  }
  if (dz_max_mm) *dz_max_mm = std::isfinite(hi) ? hi : 0.0;
  if (!(hi > lo)) return img;
  const double k = 255.0 / (hi - lo);
  for (int i = 0; i < cloud.rows; ++i) {
    auto* row = img.ptr<unsigned char>(i);
    for (int j = 1; j < cloud.cols; ++j) {
      const float d = dz[static_cast<std::size_t>(i) * static_cast<std::size_t>(cloud.cols) + static_cast<std::size_t>(j)];
      if (d < 0) continue;
      row[j] = static_cast<unsigned char>(std::lround((static_cast<double>(d) - lo) * k));
    }
  }
  return img;
}

ImageStages process_image(const cv::Mat& gray, const ImageParams& prm) {
  ImageStages st;
  st.gray = gray;
  cv::medianBlur(gray, st.median, std::max(3, prm.median_ksize | 1));
  st.otsu_threshold = cv::threshold(st.median, st.binary, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  const int k = std::max(1, prm.morph_ksize);
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k));
  cv::Mat dilated;
  cv::dilate(st.binary, dilated, kernel, cv::Point(-1, -1), std::max(1, prm.morph_iterations));
  cv::erode(dilated, st.smoothed, kernel, cv::Point(-1, -1), std::max(1, prm.morph_iterations));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(st.smoothed, labels, stats, centroids, 8, CV_32S);
  st.components_found = std::max(0, n - 1);
  int largest = 0;
  for (int c = 1; c < n; ++c) largest = std::max(largest, stats.at<int>(c, cv::CC_STAT_AREA));
  const double keep_area = std::max(static_cast<double>(prm.min_component_area_px), prm.min_component_fraction * largest);
  std::vector<unsigned char> keep(static_cast<std::size_t>(std::max(n, 1)), 0);
  for (int c = 1; c < n; ++c) {
    if (stats.at<int>(c, cv::CC_STAT_AREA) >= keep_area) {
      keep[static_cast<std::size_t>(c)] = 255;
      ++st.components_kept;
    }
  }
  st.filtered = cv::Mat::zeros(gray.size(), CV_8UC1);
  for (int i = 0; i < labels.rows; ++i) {
    const int* l = labels.ptr<int>(i);
    auto* o = st.filtered.ptr<unsigned char>(i);
    for (int j = 0; j < labels.cols; ++j) o[j] = keep[static_cast<std::size_t>(l[j])];
  }
  cv::Canny(st.filtered, st.edges, prm.canny_low, prm.canny_high);
  cv::ximgproc::thinning(st.edges, st.thin, cv::ximgproc::THINNING_ZHANGSUEN);
  return st;
}

namespace {

struct LocalLine {
  Vec3 c = Vec3::Zero();
  Vec3 d = Vec3::UnitX();
  int n = 0;
};

/// PCA line through the valid points of row i, columns [j0, j1].
bool row_line(const Cloud& cl, int i, int j0, int j1, LocalLine& out) {
  if (j0 > j1) std::swap(j0, j1);
  Vec3 sum = Vec3::Zero();
  int n = 0;
  for (int j = j0; j <= j1; ++j) {
    if (!cl.ok(i, j)) continue;
    sum += cl.at(i, j);
    ++n;
  }
  if (n < 5) return false;
  const Vec3 c = sum / n;
  Mat3 cov = Mat3::Zero();
  for (int j = j0; j <= j1; ++j) {
    if (!cl.ok(i, j)) continue;
    const Vec3 d = cl.at(i, j) - c;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Mat3> es(cov);
  out.c = c;
  out.d = es.eigenvectors().col(2).normalized();
  out.n = n;
  return true;
}

Vec3 project_on(const LocalLine& l, const Vec3& q) { return l.c + l.d * (q - l.c).dot(l.d); }

/// Midpoint of the closest points of two lines; false when (nearly) parallel.
bool closest_midpoint(const LocalLine& a, const LocalLine& b, Vec3& out) {
  const Vec3 w = a.c - b.c;
  const double bb = a.d.dot(b.d);
  const double den = 1 - bb * bb;
  if (den < 1e-4) return false;
  const double d = a.d.dot(w), e = b.d.dot(w);
  const double sa = (bb * e - d) / den;
  const double sb = (e - bb * d) / den;
  out = 0.5 * ((a.c + sa * a.d) + (b.c + sb * b.d));
  return true;
}

int nearest_column(const Cloud& cl, int i, int j0, int j1, const Vec3& q) {
  int best = -1;
  double bd = std::numeric_limits<double>::infinity();
  for (int j = std::max(0, j0); j <= std::min(cl.cols - 1, j1); ++j) {
    if (!cl.ok(i, j)) continue;
    const double d = (cl.at(i, j) - q).squaredNorm();
    if (d < bd) {
      bd = d;
      best = j;
    }
  }
  return best;
}

/// A V-groove top edge: the plate line (outward, dir) meeting the bevel line (inward).
bool groove_corner(const Cloud& cl, int i, int jc, int dir, int inward_px, const EdgeParams& prm, Vec3& out) {
  for (int it = 0; it < 2; ++it) {
    LocalLine plate, bevel;
    if (!row_line(cl, i, jc + dir * prm.skip_px, jc + dir * (prm.skip_px + prm.fit_px - 1), plate)) return false;
    if (!row_line(cl, i, jc - dir * prm.skip_px, jc - dir * (prm.skip_px + inward_px - 1), bevel)) return false;
    if (!closest_midpoint(plate, bevel, out)) return false;
    const int j = nearest_column(cl, i, jc - 10, jc + 10, out);
    if (j < 0) return false;
    if (j == jc) break;
    jc = j;
  }
  return true;
}

}  // namespace

EdgePoints edge_points(const Cloud& cl, const cv::Mat& thin, config::JointType joint, const Vec3& up,
                       const EdgeParams& prm) {
  EdgePoints ep;
  if (thin.rows != cl.rows || thin.cols != std::max(cl.cols, 1)) return ep;
  for (int i = 0; i < cl.rows; ++i) {
    const auto* t = thin.ptr<unsigned char>(i);
    int jmin = -1, jmax = -1;
    for (int j = 0; j < thin.cols; ++j) {
      if (t[j] == 0) continue;
      if (jmin < 0) jmin = j;
      jmax = j;
    }
    if (jmin < 0) continue;
    if (joint == config::JointType::lap) {
      int best = -1;
      double bd = 0;
      for (int j = std::max(1, jmin - prm.search_px); j <= std::min(cl.cols - 1, jmax + prm.search_px); ++j) {
        if (!cl.ok(i, j) || !cl.ok(i, j - 1)) continue;
        const double d = std::abs((cl.at(i, j) - cl.at(i, j - 1)).dot(up));
        if (d > bd) {
          bd = d;
          best = j;
        }
      }
      if (best < 0 || bd < prm.min_step_mm) continue;
      LocalLine left, right;
      if (!row_line(cl, i, best - 1 - prm.skip_px, best - prm.skip_px - prm.fit_px, left)) continue;
      if (!row_line(cl, i, best + prm.skip_px, best + prm.skip_px + prm.fit_px - 1, right)) continue;
      const Vec3 q = 0.5 * (cl.at(i, best) + cl.at(i, best - 1));
      const Vec3 pl = project_on(left, q), pr = project_on(right, q);
      const bool right_high = (pr - pl).dot(up) > 0;
      ep.rows.push_back(i);
      ep.a.push_back(right_high ? pr : pl);
      ep.b.push_back(right_high ? pl : pr);
      ep.seam.push_back(ep.b.back());
      ep.seam_column.push_back(right_high ? best - 1 : best);
      ep.a_column.push_back(right_high ? best : best - 1);
      ep.b_column.push_back(right_high ? best - 1 : best);
    } else {
      const int width = jmax - jmin;
      if (width < 2 * (prm.skip_px + 5)) continue;
      const int inward = std::max(5, std::min(prm.fit_px, static_cast<int>(0.35 * width)));
      Vec3 l, r;
      if (!groove_corner(cl, i, jmin, -1, inward, prm, l)) continue;
      if (!groove_corner(cl, i, jmax, +1, inward, prm, r)) continue;
      ep.rows.push_back(i);
      ep.a.push_back(l);
      ep.b.push_back(r);
      ep.seam.push_back(0.5 * (l + r));
      ep.seam_column.push_back((jmin + jmax) / 2);
      ep.a_column.push_back(jmin);
      ep.b_column.push_back(jmax);
    }
  }
  return ep;
}

std::vector<Vec3> workpiece_edge_points(const Cloud& cl, bool at_start, int col_from, int col_to, int row_from,
                                        int row_to) {
  std::vector<Vec3> out;
  for (int j = std::max(0, col_from); j <= std::min(cl.cols - 1, col_to); ++j) {
    if (at_start) {
      int i0 = 0;
      while (i0 < cl.rows && !cl.ok(i0, j)) ++i0;
      if (i0 == 0 || i0 + 2 >= cl.rows || i0 > cl.rows / 2 || i0 < row_from || i0 > row_to || !cl.ok(i0 + 1, j) ||
          !cl.ok(i0 + 2, j)) {
        continue;
      }
      out.push_back(cl.at(i0, j) - 0.5 * (cl.at(i0 + 1, j) - cl.at(i0, j)));
    } else {
      int i1 = cl.rows - 1;
      while (i1 >= 0 && !cl.ok(i1, j)) --i1;
      if (i1 == cl.rows - 1 || i1 < 2 || i1 < cl.rows / 2 || i1 < row_from || i1 > row_to || !cl.ok(i1 - 1, j) ||
          !cl.ok(i1 - 2, j)) {
        continue;
      }
      out.push_back(cl.at(i1, j) + 0.5 * (cl.at(i1, j) - cl.at(i1 - 1, j)));
    }
  }
  return out;
}

}  // namespace seamtrack::recon
