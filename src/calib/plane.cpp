#include "seamtrack/calib/plane.hpp"

#include "seamtrack/extract/centerline.hpp"

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>

namespace seamtrack::calib {

LaserPlane fit_plane(const std::vector<Vec3>& pts, Vec3* singular_values) {
  Vec3 c = Vec3::Zero();
  for (const Vec3& p : pts) c += p;
  c /= static_cast<double>(std::max<std::size_t>(1, pts.size()));
  Mat3 cov = Mat3::Zero();
  for (const Vec3& p : pts) cov += (p - c) * (p - c).transpose();
  const Eigen::JacobiSVD<Mat3> svd(cov, Eigen::ComputeFullU);
  Vec3 n = svd.matrixU().col(2);
  if (n.z() < 0) n = -n;
  if (singular_values) {
    const Vec3 s = svd.singularValues();
    *singular_values = Vec3(std::sqrt(s(2)), std::sqrt(s(1)), std::sqrt(s(0)));
  }
  return LaserPlane{n, -n.dot(c)};
}

PlaneCalibResult calibrate_plane(const std::vector<PlanePair>& pairs, const CameraModel& cam, const BoardSpec& b,
                                 const PlaneCalibOptions& o) {
  PlaneCalibResult res;
  if (pairs.empty()) throw CalibError(ErrorKind::bad_input, "no image pairs given");
  std::vector<int> owner;  // pair index of each point
  std::unique_ptr<extract::CenterLineExtractor> ex;
  extract::CenterLine line;
  int ex_w = 0, ex_h = 0;
  extract::CenterLineParams cp;
  cp.method = extract::CenterMethod::steger;
  cp.expected_fwhm_px = static_cast<float>(o.stripe_fwhm_px);
  cp.min_piece_px = 32;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const PlanePair& pr = pairs[k];
    PlanePairReport rep;
    rep.name = pr.name;
    if (pr.board.size() != pr.laser.size() || pr.board.type() != CV_8UC1 || pr.laser.type() != CV_8UC1) {
      throw CalibError(ErrorKind::bad_input, pr.name + ": the board and laser images differ in size or are not 8-bit mono");
    }
    const auto corners = find_corners(pr.board, b);
    if (!corners) {
      rep.problem = "board of " + std::to_string(b.cols) + "x" + std::to_string(b.rows) +
                    " inner corners not found in the board image";
      res.pairs.push_back(rep);
      continue;
    }
    const BoardPose bp = board_pose(*corners, b, cam);
    rep.board_rms_px = bp.rms_px;
    rep.distance_mm = bp.distance_mm;
    rep.tilt_deg = bp.tilt_deg;
    if (bp.rms_px > 1.5) {
      rep.problem = "board pose reprojects at " + std::to_string(bp.rms_px) + " px: intrinsics of another camera?";
      res.pairs.push_back(rep);
      continue;
    }
    if (!ex || pr.laser.cols > ex_w || pr.laser.rows > ex_h) {
      ex_w = pr.laser.cols;
      ex_h = pr.laser.rows;
      ex = std::make_unique<extract::CenterLineExtractor>(ex_w, ex_h, cp);
    }
    line.allocate(pr.laser.cols);
    const GrayView view{pr.laser.ptr<std::uint8_t>(0), pr.laser.cols, pr.laser.rows, static_cast<int>(pr.laser.step[0])};
    ex->extract(view, nullptr, line);
    // Board plane in the camera frame: normal m, through t (eq. 9).
    const Transform& T = bp.camera_T_board;
    const Vec3 m = T.linear().col(2), t = T.translation();
    const Transform board_T_camera = T.inverse();
    const double s = b.square_mm;
    int n = 0;
    for (int u = 0; u < line.width; u += std::max(1, o.stride_px)) {
      if (!line.ok(u)) continue;
      const auto xy = cam.pixel_to_normalized(Vec2(u, line.v[static_cast<std::size_t>(u)]));
      if (!xy) continue;
      const Vec3 ray(xy->x(), xy->y(), 1.0);
      const double den = m.dot(ray);
      if (std::abs(den) < 1e-9) continue;
      const Vec3 p = ray * (m.dot(t) / den);  // eq. 10
      if (p.z() <= 0) continue;
      // Keep points on the squares (not the margin or beyond the board).
      const Vec3 pb = board_T_camera * p;
      if (pb.x() < -s || pb.x() > b.cols * s || pb.y() < -s || pb.y() > b.rows * s) continue;
      res.points_camera.push_back(p);
      owner.push_back(static_cast<int>(k));
      ++n;
    }
    rep.stripe_points = n;
    if (n < o.min_points_per_pair) {
      rep.problem = "only " + std::to_string(n) + " stripe points on the board (need " +
                    std::to_string(o.min_points_per_pair) + "): is the laser on, and its line across the board?";
      // Drop this pair's points.
      while (!owner.empty() && owner.back() == static_cast<int>(k)) {
        owner.pop_back();
        res.points_camera.pop_back();
      }
      rep.stripe_points = 0;
    } else {
      rep.used = true;
    }
    res.pairs.push_back(rep);
  }
  std::vector<std::string> rejected;
  for (const auto& p : res.pairs)
    if (!p.used) rejected.push_back(p.name + ": " + p.problem);
  res.used_pairs = static_cast<int>(std::count_if(res.pairs.begin(), res.pairs.end(), [](const auto& p) { return p.used; }));
  if (res.used_pairs < o.min_pairs)
    throw CalibError(ErrorKind::bad_input, std::to_string(res.used_pairs) + " usable pair(s): need at least " +
                                               std::to_string(o.min_pairs) + " board poses" +
                                               (rejected.empty() ? "" : "; rejected: " + join(rejected, "; ")));
  const auto& pts = res.points_camera;
  res.points = static_cast<int>(pts.size());

  // RANSAC: three points from different pairs (a single pair's points are collinear).
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<std::size_t> pick(0, pts.size() - 1);
  std::vector<char> best_in(pts.size(), 0), in(pts.size(), 0);
  int best_count = -1;
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const std::size_t a = pick(rng), b2 = pick(rng), c = pick(rng);
    if (owner[a] == owner[b2] || owner[a] == owner[c] || owner[b2] == owner[c]) continue;
    const Vec3 nrm = (pts[b2] - pts[a]).cross(pts[c] - pts[a]);
    if (nrm.norm() < 1e-6) continue;
    const Vec3 un = nrm.normalized();
    const double d = -un.dot(pts[a]);
    int count = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      in[i] = std::abs(un.dot(pts[i]) + d) < o.ransac_threshold_mm * 3 ? 1 : 0;
      count += in[i];
    }
    if (count > best_count) {
      best_count = count;
      best_in = in;
    }
  }
  if (best_count < 3) throw CalibError(ErrorKind::bad_input, "the stripe points do not lie on one plane");
  // Refit on the inliers, then re-select inliers at the final threshold and refit once more.
  std::vector<Vec3> inl;
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (best_in[i]) inl.push_back(pts[i]);
  LaserPlane pl = fit_plane(inl);
  for (int round = 0; round < 2; ++round) {
    std::vector<double> dist;
    for (const Vec3& p : pts) dist.push_back(std::abs(pl.signed_distance_mm(p)));
    std::vector<double> sorted = dist;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
    const double thr = std::max(o.ransac_threshold_mm, 4.0 * 1.4826 * sorted[sorted.size() / 2]);
    inl.clear();
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (dist[i] < thr) inl.push_back(pts[i]);
    pl = fit_plane(inl);
  }
  Vec3 sv;
  pl = fit_plane(inl, &sv);
  if (sv(1) < 1.0)
    throw CalibError(ErrorKind::bad_input,
                     "the stripe points are nearly collinear (spread " + std::to_string(sv(1)) +
                         " mm across the line): move the board to different depths and tilts between the pairs");
  res.plane = pl;
  res.inliers = static_cast<int>(inl.size());
  double ss = 0;
  res.max_mm = 0;
  for (const Vec3& p : inl) {
    const double d = pl.signed_distance_mm(p);
    ss += d * d;
    res.max_mm = std::max(res.max_mm, std::abs(d));
  }
  res.rms_mm = std::sqrt(ss / static_cast<double>(std::max<std::size_t>(1, inl.size())));
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (std::abs(pl.signed_distance_mm(pts[i])) < o.ransac_threshold_mm * 3)
      ++res.pairs[static_cast<std::size_t>(owner[i])].inliers;
  res.distance_min_mm = std::numeric_limits<double>::max();
  res.tilt_min_deg = std::numeric_limits<double>::max();
  for (const auto& p : res.pairs) {
    if (!p.used) continue;
    res.distance_min_mm = std::min(res.distance_min_mm, p.distance_mm);
    res.distance_max_mm = std::max(res.distance_max_mm, p.distance_mm);
    res.tilt_min_deg = std::min(res.tilt_min_deg, p.tilt_deg);
    res.tilt_max_deg = std::max(res.tilt_max_deg, p.tilt_deg);
  }
  {
    double zmin = std::numeric_limits<double>::max(), zmax = -zmin;
    for (const Vec3& p : inl) {
      zmin = std::min(zmin, p.z());
      zmax = std::max(zmax, p.z());
    }
    res.depth_span_mm = zmax - zmin;
  }
  if (res.distance_max_mm - res.distance_min_mm < 15)
    res.warnings.push_back("the board poses span only " + std::to_string(res.distance_max_mm - res.distance_min_mm) +
                           " mm in distance: move the board through the whole measuring range");
  if (res.used_pairs < 5) res.warnings.push_back("only " + std::to_string(res.used_pairs) + " pairs: use 6 .. 12");
  if (res.points - res.inliers > res.points / 10)
    res.warnings.push_back(std::to_string(res.points - res.inliers) + " of " + std::to_string(res.points) +
                           " stripe points are off the plane: reflections or stray light?");
  if (res.rms_mm > 0.05)
    res.warnings.push_back("the points lie " + std::to_string(res.rms_mm) +
                           " mm RMS from the plane (expect < 0.03 mm): check the intrinsics and the stripe images");
  for (const auto& p : res.pairs)
    if (!p.used) res.warnings.push_back("pair rejected: " + p.name + ": " + p.problem);
  return res;
}

}  // namespace seamtrack::calib
