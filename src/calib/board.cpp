#include "seamtrack/calib/board.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <cctype>

namespace seamtrack::calib {

std::vector<cv::Point3f> BoardSpec::object_points() const {
  std::vector<cv::Point3f> p;
  p.reserve(static_cast<std::size_t>(corner_count()));
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < cols; ++i)
      p.emplace_back(static_cast<float>(i * square_mm), static_cast<float>(j * square_mm), 0.0f);
  return p;
}

BoardSpec parse_board(const std::string& s, double square_mm) {
  // COLSxROWS (or X), blanks allowed around the parts.
  auto bad = [&]() {
    return CalibError(ErrorKind::bad_input, "--board '" + s + "': expected COLSxROWS, the inner corners, e.g. 9x6");
  };
  std::size_t i = 0;
  auto blanks = [&]() {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  };
  auto number = [&]() {
    blanks();
    const std::size_t b0 = i;
    while (i < s.size() && std::isdigit(static_cast<unsigned char>(s[i])) && i - b0 < 6) ++i;
    if (i == b0 || (i < s.size() && std::isdigit(static_cast<unsigned char>(s[i])))) throw bad();
    return std::stoi(s.substr(b0, i - b0));
  };
  BoardSpec b;
  b.cols = number();
  blanks();
  if (i >= s.size() || (s[i] != 'x' && s[i] != 'X')) throw bad();
  ++i;
  b.rows = number();
  blanks();
  if (i != s.size()) throw bad();
  b.square_mm = square_mm;
  if (b.cols < 3 || b.rows < 3 || b.cols > 100 || b.rows > 100)
    throw CalibError(ErrorKind::bad_input,
                     "--board '" + s + "': each count of inner corners must be 3 .. 100 (a board of N squares has N - 1)");
  if (!(square_mm > 0.1 && square_mm < 1000))
    throw CalibError(ErrorKind::bad_input, "--square-mm " + std::to_string(square_mm) + ": expected 0.1 .. 1000 mm");
  return b;
}

namespace {

double patch_mean(const cv::Mat& g, cv::Point2f c) {
  const int u = static_cast<int>(std::lround(c.x)), v = static_cast<int>(std::lround(c.y));
  double sum = 0;
  int n = 0;
  for (int dv = -1; dv <= 1; ++dv)
    for (int du = -1; du <= 1; ++du) {
      const int x = u + du, y = v + dv;
      if (x < 0 || y < 0 || x >= g.cols || y >= g.rows) continue;
      sum += g.at<std::uint8_t>(y, x);
      ++n;
    }
  return n ? sum / n : 0;
}

}  // namespace

std::optional<std::vector<cv::Point2f>> find_corners(const cv::Mat& gray, const BoardSpec& b) {
  if (gray.empty() || gray.type() != CV_8UC1) return std::nullopt;
  const cv::Size size(b.cols, b.rows);
  std::vector<cv::Point2f> c;
  // The sector-based detector (findChessboardCornersSB), not the classic one: given a board
  // size smaller than the board in the image (a wrong --board), the classic detector's quad
  // search runs for minutes on a 1.5 Mpx image; SB answers in well under a second either
  // way. It runs on a copy shrunk to <= 1024 px (0.2 s per image), then at full resolution
  // when that fails (small boards); the corners are refined at full resolution below.
  const int longest = std::max(gray.cols, gray.rows);
  const int f = std::max(1, (longest + 1023) / 1024);
  bool found = false;
  if (f > 1) {
    cv::Mat small;
    cv::resize(gray, small, cv::Size(gray.cols / f, gray.rows / f), 0, 0, cv::INTER_AREA);
    found = cv::findChessboardCornersSB(small, size, c, cv::CALIB_CB_NORMALIZE_IMAGE);
    // Pixel centres: small pixel i covers full pixels f i .. f i + f - 1.
    if (found)
      for (cv::Point2f& p : c) p = p * static_cast<float>(f) + cv::Point2f(0.5f, 0.5f) * static_cast<float>(f - 1);
  }
  if (!found) found = cv::findChessboardCornersSB(gray, size, c, cv::CALIB_CB_NORMALIZE_IMAGE);
  if (!found || c.size() != static_cast<std::size_t>(b.corner_count())) return std::nullopt;
  // Sub-pixel: a window of about a third of the square (at least 3 px, at most 11 px).
  const double sq_px = cv::norm(c[1] - c[0]);
  const int win = std::clamp(static_cast<int>(sq_px / 3), 3, 11);
  cv::cornerSubPix(gray, c, cv::Size(win, win), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-4));
  const auto at = [&](int i, int j) -> cv::Point2f& { return c[static_cast<std::size_t>(j * b.cols + i)]; };
  // Handedness: board X then Y turn the same way as image u then v for a board seen from
  // its front; a mirrored order reverses each row.
  const cv::Point2f ex = at(1, 0) - at(0, 0), ey = at(0, 1) - at(0, 0);
  if (ex.x * ey.y - ex.y * ey.x < 0) {
    for (int j = 0; j < b.rows; ++j)
      std::reverse(c.begin() + j * b.cols, c.begin() + (j + 1) * b.cols);
  }
  // Origin: the first square (corners (0,0)-(1,1)) is black; a half turn makes it white.
  if (b.oriented()) {
    const cv::Point2f first = (at(0, 0) + at(1, 0) + at(0, 1) + at(1, 1)) * 0.25f;
    const cv::Point2f next = (at(1, 0) + at(2, 0) + at(1, 1) + at(2, 1)) * 0.25f;
    if (patch_mean(gray, first) > patch_mean(gray, next)) std::reverse(c.begin(), c.end());
  }
  return c;
}

cv::Mat camera_matrix(const Intrinsics& k) {
  cv::Mat m = cv::Mat::eye(3, 3, CV_64F);
  m.at<double>(0, 0) = k.fx_px;
  m.at<double>(1, 1) = k.fy_px;
  m.at<double>(0, 2) = k.cx_px;
  m.at<double>(1, 2) = k.cy_px;
  return m;
}

cv::Mat dist_coeffs(const Distortion& d) {
  cv::Mat m = cv::Mat::zeros(1, 5, CV_64F);
  if (d.model == DistortionModel::brown) {
    m.at<double>(0, 0) = d.k1;
    m.at<double>(0, 1) = d.k2;
    m.at<double>(0, 2) = d.p1;
    m.at<double>(0, 3) = d.p2;
    m.at<double>(0, 4) = d.k3;
  }
  return m;
}

BoardPose board_pose(const std::vector<cv::Point2f>& corners, const BoardSpec& b, const CameraModel& cam) {
  const std::vector<cv::Point3f> obj = b.object_points();
  std::vector<cv::Point2d> norm;
  std::vector<cv::Point3d> objd;
  norm.reserve(corners.size());
  for (std::size_t k = 0; k < corners.size() && k < obj.size(); ++k) {
    const auto xy = cam.pixel_to_normalized(Vec2(corners[k].x, corners[k].y));
    if (!xy) continue;
    // Undistorted pixel coordinates (pixel units keep solvePnP's tolerances meaningful).
    norm.emplace_back(cam.intrinsics().fx_px * xy->x() + cam.intrinsics().cx_px,
                      cam.intrinsics().fy_px * xy->y() + cam.intrinsics().cy_px);
    objd.emplace_back(obj[k].x, obj[k].y, obj[k].z);
  }
  BoardPose out;
  if (norm.size() < 4) return out;
  cv::Mat rvec, tvec;
  cv::solvePnP(objd, norm, camera_matrix(cam.intrinsics()), cv::Mat(), rvec, tvec, false, cv::SOLVEPNP_ITERATIVE);
  cv::Mat rm;
  cv::Rodrigues(rvec, rm);
  Mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = rm.at<double>(i, j);
  const Vec3 t(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  out.camera_T_board = make_transform(r, t);
  double sum = 0;
  int n = 0;
  for (std::size_t k = 0; k < corners.size() && k < obj.size(); ++k) {
    const auto uv = cam.project(out.camera_T_board * Vec3(obj[k].x, obj[k].y, obj[k].z));
    if (!uv) continue;
    sum += (*uv - Vec2(corners[k].x, corners[k].y)).squaredNorm();
    ++n;
  }
  out.rms_px = n ? std::sqrt(sum / n) : 0;
  out.tilt_deg = std::acos(std::clamp(std::abs(r(2, 2)), 0.0, 1.0)) * 180.0 / std::numbers::pi;
  const Vec3 centre((b.cols - 1) * b.square_mm / 2, (b.rows - 1) * b.square_mm / 2, 0);
  out.distance_mm = (out.camera_T_board * centre).norm();
  return out;
}

std::string join(const std::vector<std::string>& v, const std::string& sep) {
  std::string s;
  for (const auto& e : v) s += (s.empty() ? "" : sep) + e;
  return s;
}

}  // namespace seamtrack::calib
