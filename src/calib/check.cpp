#include "seamtrack/calib/check.hpp"

#include "seamtrack/extract/centerline.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

namespace seamtrack::calib {

CheckResult square_check(const std::vector<NamedImage>& boards, const std::vector<NamedImage>& lasers,
                         const SensorModel& sensor, const BoardSpec& b, const CheckOptions& o) {
  CheckResult res;
  if (boards.empty() || boards.size() != lasers.size())
    throw CalibError(ErrorKind::bad_input, "the check needs pairs of board and laser images (got " +
                                               std::to_string(boards.size()) + " board and " +
                                               std::to_string(lasers.size()) + " laser images)");
  extract::CenterLineParams cp;
  cp.method = extract::CenterMethod::steger;
  cp.expected_fwhm_px = static_cast<float>(o.stripe_fwhm_px);
  cp.min_piece_px = 32;
  std::unique_ptr<extract::CenterLineExtractor> ex;
  extract::CenterLine line;
  int ex_w = 0, ex_h = 0;
  for (std::size_t k = 0; k < boards.size(); ++k) {
    CheckPairReport rep;
    rep.name = boards[k].name;
    const cv::Mat& lim = lasers[k].gray;
    if (lim.size() != boards[k].gray.size() || lim.type() != CV_8UC1)
      throw CalibError(ErrorKind::bad_input, lasers[k].name + ": not the size of " + boards[k].name);
    const auto c = find_corners(boards[k].gray, b);
    if (!c) {
      rep.problem = "board not found";
      res.pairs.push_back(rep);
      continue;
    }
    if (!ex || lim.cols > ex_w || lim.rows > ex_h) {
      ex_w = lim.cols;
      ex_h = lim.rows;
      ex = std::make_unique<extract::CenterLineExtractor>(ex_w, ex_h, cp);
    }
    line.allocate(lim.cols);
    ex->extract(GrayView{lim.ptr<std::uint8_t>(0), lim.cols, lim.rows, static_cast<int>(lim.step[0])}, nullptr, line);
    const auto stripe_v = [&](float u, double& v) {
      const int u0 = static_cast<int>(std::floor(u));
      if (u0 < 0 || u0 + 1 >= line.width || !line.ok(u0) || !line.ok(u0 + 1)) return false;
      const double f = static_cast<double>(u) - u0;
      v = (1 - f) * static_cast<double>(line.v[static_cast<std::size_t>(u0)]) +
          f * static_cast<double>(line.v[static_cast<std::size_t>(u0 + 1)]);
      return true;
    };
    // The row of corners the stripe runs along.
    double best = std::numeric_limits<double>::max();
    for (int j = 0; j < b.rows; ++j) {
      double sum = 0;
      int n = 0;
      for (int i = 0; i < b.cols; ++i) {
        const cv::Point2f p = (*c)[static_cast<std::size_t>(j * b.cols + i)];
        double v = 0;
        if (!stripe_v(p.x, v)) continue;
        sum += std::abs(v - static_cast<double>(p.y));
        ++n;
      }
      if (n >= b.cols - 1 && sum / n < best) {
        best = sum / n;
        rep.row = j;
      }
    }
    if (rep.row < 0) {
      rep.problem = "the laser line does not run along a row of corners (stripe not found across the board)";
      res.pairs.push_back(rep);
      continue;
    }
    rep.line_offset_px = best;
    if (best > o.max_line_offset_px) {
      rep.problem = "the laser line is " + std::to_string(best) + " px from the nearest row of corners (row " +
                    std::to_string(rep.row) + "; allowed " + std::to_string(o.max_line_offset_px) +
                    "): align the line with the edge of a row of squares";
      res.pairs.push_back(rep);
      continue;
    }
    rep.used = true;
    std::vector<Vec3> pts;
    std::vector<bool> okp;
    for (int i = 0; i < b.cols; ++i) {
      const cv::Point2f p = (*c)[static_cast<std::size_t>(rep.row * b.cols + i)];
      const Triangulated t = sensor.pixel_to_camera(Vec2(p.x, p.y));
      pts.push_back(t.p);
      okp.push_back(t.ok());
    }
    for (int i = 0; i + 1 < b.cols; ++i) {
      if (!okp[static_cast<std::size_t>(i)] || !okp[static_cast<std::size_t>(i + 1)]) continue;
      SquareMeasurement s;
      s.pair = rep.name;
      s.row = rep.row;
      s.index = i;
      s.length_mm = (pts[static_cast<std::size_t>(i + 1)] - pts[static_cast<std::size_t>(i)]).norm();
      s.error_mm = s.length_mm - b.square_mm;  // eq. 26
      res.squares.push_back(s);
    }
    res.pairs.push_back(rep);
  }
  if (res.squares.empty()) {
    std::vector<std::string> why;
    for (const auto& p : res.pairs) why.push_back(p.name + ": " + p.problem);
    throw CalibError(ErrorKind::bad_input, "no square could be measured; " + join(why, "; "));
  }
  res.min_error_mm = std::numeric_limits<double>::max();
  res.max_error_mm = -res.min_error_mm;
  double ss = 0;
  for (const auto& s : res.squares) {
    res.mean_abs_error_mm += std::abs(s.error_mm);
    res.mean_error_mm += s.error_mm;
    ss += s.error_mm * s.error_mm;
    res.min_error_mm = std::min(res.min_error_mm, s.error_mm);
    res.max_error_mm = std::max(res.max_error_mm, s.error_mm);
  }
  const auto n = static_cast<double>(res.squares.size());
  res.mean_abs_error_mm /= n;
  res.mean_error_mm /= n;
  res.rms_error_mm = std::sqrt(ss / n);
  for (const auto& p : res.pairs)
    if (!p.used) res.warnings.push_back("pair not measured: " + p.name + ": " + p.problem);
  if (res.mean_abs_error_mm > 0.1)
    res.warnings.push_back("mean error " + std::to_string(res.mean_abs_error_mm) +
                           " mm is above 0.1 mm (MULTI §4.1 reports 0.099 mm): redo the camera and plane steps");
  return res;
}

}  // namespace seamtrack::calib
