#include "seamtrack/calib/camera.hpp"

#include <opencv2/calib3d.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace seamtrack::calib {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

struct Found {
  std::size_t view;
  std::vector<cv::Point2f> corners;
};

}  // namespace

CameraCalibResult calibrate_camera(const std::vector<NamedImage>& images, const BoardSpec& b,
                                   const CameraCalibOptions& o) {
  CameraCalibResult res;
  if (images.empty()) throw CalibError(ErrorKind::bad_input, "no images given");
  res.image_size = images.front().gray.size();
  std::vector<Found> found;
  for (std::size_t k = 0; k < images.size(); ++k) {
    const NamedImage& im = images[k];
    CameraViewReport rep;
    rep.name = im.name;
    if (im.gray.size() != res.image_size)
      throw CalibError(ErrorKind::bad_input, im.name + ": image is " + std::to_string(im.gray.cols) + "x" +
                                                 std::to_string(im.gray.rows) + ", the others " +
                                                 std::to_string(res.image_size.width) + "x" +
                                                 std::to_string(res.image_size.height) + " (one camera, one resolution)");
    auto c = find_corners(im.gray, b);
    if (!c) {
      rep.problem = "board of " + std::to_string(b.cols) + "x" + std::to_string(b.rows) + " inner corners not found";
      res.rejected.push_back(im.name + ": " + rep.problem);
    } else {
      rep.found = true;
      found.push_back({k, std::move(*c)});
    }
    res.views.push_back(rep);
  }
  const auto too_few = [&](const std::string& why) {
    std::string msg = why + ": need at least " + std::to_string(o.min_views) + " views with the board found";
    if (found.empty())
      msg += " (no image shows a board of " + std::to_string(b.cols) + "x" + std::to_string(b.rows) +
             " inner corners: check --board, which counts inner corners, i.e. squares - 1)";
    if (!res.rejected.empty()) msg += "; rejected: " + join(res.rejected, "; ");
    throw CalibError(ErrorKind::bad_input, msg);
  };
  if (static_cast<int>(found.size()) < o.min_views) too_few(std::to_string(found.size()) + " usable view(s)");

  const std::vector<cv::Point3f> obj = b.object_points();
  int flags = cv::CALIB_USE_LU;
  if (o.fix_k3) flags |= cv::CALIB_FIX_K3;
  cv::Mat kmat, dist;
  std::vector<cv::Mat> rvecs, tvecs;
  std::vector<double> per_view;
  for (int pass = 0; pass < 3; ++pass) {
    std::vector<std::vector<cv::Point3f>> objs(found.size(), obj);
    std::vector<std::vector<cv::Point2f>> imgs;
    for (const Found& f : found) imgs.push_back(f.corners);
    kmat = cv::Mat();
    dist = cv::Mat();
    cv::Mat sd_int, sd_ext;
    res.rms_px = cv::calibrateCamera(objs, imgs, res.image_size, kmat, dist, rvecs, tvecs, sd_int, sd_ext, per_view,
                                     flags, cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-12));
    // Reject views that reproject much worse than allowed, then solve again.
    std::vector<Found> keep;
    for (std::size_t i = 0; i < found.size(); ++i) {
      if (per_view[i] <= o.max_view_rms_px) {
        keep.push_back(found[i]);
      } else {
        CameraViewReport& rep = res.views[found[i].view];
        rep.problem = "reprojection error " + std::to_string(per_view[i]) + " px > " + std::to_string(o.max_view_rms_px);
        res.rejected.push_back(rep.name + ": " + rep.problem);
      }
    }
    if (keep.size() == found.size()) break;
    found = std::move(keep);
    if (static_cast<int>(found.size()) < o.min_views) too_few(std::to_string(found.size()) + " usable view(s) left");
  }
  res.intrinsics = {kmat.at<double>(0, 0), kmat.at<double>(1, 1), kmat.at<double>(0, 2), kmat.at<double>(1, 2)};
  res.distortion.model = DistortionModel::brown;
  res.distortion.k1 = dist.at<double>(0);
  res.distortion.k2 = dist.at<double>(1);
  res.distortion.p1 = dist.at<double>(2);
  res.distortion.p2 = dist.at<double>(3);
  res.distortion.k3 = dist.total() > 4 ? dist.at<double>(4) : 0.0;
  res.used_views = static_cast<int>(found.size());

  // Per view: error, tilt, distance; coverage of the image; variety of the tilts.
  bool cell[4][4] = {};
  std::vector<Vec2> axes;
  for (std::size_t i = 0; i < found.size(); ++i) {
    CameraViewReport& rep = res.views[found[i].view];
    rep.used = true;
    rep.rms_px = per_view[i];
    cv::Mat rm;
    cv::Rodrigues(rvecs[i], rm);
    const Vec3 nz(rm.at<double>(0, 2), rm.at<double>(1, 2), rm.at<double>(2, 2));
    rep.tilt_deg = std::acos(std::clamp(std::abs(nz.z()), 0.0, 1.0)) * kDeg;
    const Vec3 t(tvecs[i].at<double>(0), tvecs[i].at<double>(1), tvecs[i].at<double>(2));
    rep.distance_mm = t.norm();
    res.max_tilt_deg = std::max(res.max_tilt_deg, rep.tilt_deg);
    if (rep.tilt_deg > 8) {
      Vec2 ax(-nz.y(), nz.x());  // tilt axis = z x n, in the image plane; direction mod 180 deg
      ax.normalize();
      axes.push_back(ax);
    }
    for (const cv::Point2f& p : found[i].corners) {
      const int cu = std::clamp(static_cast<int>(p.x * 4 / static_cast<float>(res.image_size.width)), 0, 3);
      const int cv_ = std::clamp(static_cast<int>(p.y * 4 / static_cast<float>(res.image_size.height)), 0, 3);
      cell[cv_][cu] = true;
    }
  }
  int cells = 0;
  for (auto& r : cell)
    for (bool c : r) cells += c ? 1 : 0;
  res.coverage = cells / 16.0;
  // Spread of the tilt axes (directions mod 180 deg): largest angle between two of them.
  for (std::size_t i = 0; i < axes.size(); ++i)
    for (std::size_t j = i + 1; j < axes.size(); ++j)
      res.tilt_axis_spread_deg =
          std::max(res.tilt_axis_spread_deg, std::acos(std::clamp(std::abs(axes[i].dot(axes[j])), 0.0, 1.0)) * kDeg);
  if (res.coverage < o.min_coverage)
    res.warnings.push_back("the corners cover only " + std::to_string(static_cast<int>(res.coverage * 100)) +
                           " % of the image (4 x 4 grid): add views with the board near the edges and corners");
  if (res.max_tilt_deg < o.min_max_tilt_deg)
    res.warnings.push_back("the views hardly vary in tilt (max " + std::to_string(static_cast<int>(res.max_tilt_deg)) +
                           " deg): tilt the board 20 .. 40 deg about different axes");
  else if (res.tilt_axis_spread_deg < 45)
    res.warnings.push_back("the board is tilted about one axis only: tilt it about the other one too");
  if (res.rms_px > 0.5)
    res.warnings.push_back("overall reprojection error " + std::to_string(res.rms_px) +
                           " px is high (expect < 0.3 px): blur, a bent board or a wrong --square-mm?");
  return res;
}

}  // namespace seamtrack::calib
