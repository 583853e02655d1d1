#include "seamtrack/sim/calib_render.hpp"

#include "seamtrack/sim/random.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace seamtrack::sim {
namespace {

constexpr int kGrid = 8;               // px between undistortion grid nodes
constexpr std::size_t kNoiseTable = 1u << 16;
constexpr double kDeg = std::numbers::pi / 180.0;

double rnd(std::uint64_t seed, std::uint64_t stream, std::uint64_t k) { return uniform01(hash3(seed, stream, k)); }
double rnd_in(std::uint64_t seed, std::uint64_t stream, std::uint64_t k, double lo, double hi) {
  return lo + (hi - lo) * rnd(seed, stream, k);
}

// Distance from v to the nearest multiple of s.
double dist_to_grid(double v, double s) {
  const double r = v - s * std::floor(v / s);
  return std::min(r, s - r);
}

struct Sample {
  bool on = false;
  bool white = false;
};

Sample board_sample(const Checkerboard& b, double X, double Y) {
  const double s = b.square_mm, m = b.margin_mm;
  const double x0 = -s - m, x1 = b.cols * s + m, y0 = -s - m, y1 = b.rows * s + m;
  Sample out;
  if (X < x0 || X > x1 || Y < y0 || Y > y1) return out;
  out.on = true;
  if (X < -s || X >= b.cols * s || Y < -s || Y >= b.rows * s) {
    out.white = true;  // margin
    return out;
  }
  const long k = static_cast<long>(std::floor(X / s)) + static_cast<long>(std::floor(Y / s));
  out.white = (k % 2) != 0;
  return out;
}

Transform pose_at(const Vec3& centre_cam, const Mat3& r, const Checkerboard& b) {
  return make_transform(r, centre_cam - r * b.centre());
}

Mat3 tilt_spin(double tilt_rad, double axis_dir_rad, double spin_rad) {
  const Vec3 axis(std::cos(axis_dir_rad), std::sin(axis_dir_rad), 0);
  return Eigen::AngleAxisd(tilt_rad, axis).toRotationMatrix() * rot_z(spin_rad);
}

}  // namespace

std::vector<Vec3> Checkerboard::corners() const {
  std::vector<Vec3> c;
  c.reserve(static_cast<std::size_t>(cols * rows));
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < cols; ++i) c.emplace_back(i * square_mm, j * square_mm, 0.0);
  return c;
}

Vec3 Checkerboard::centre() const { return Vec3((cols - 1) * square_mm / 2, (rows - 1) * square_mm / 2, 0.0); }

std::vector<Vec3> Checkerboard::outline() const {
  const double s = square_mm, m = margin_mm;
  const double x0 = -s - m, x1 = cols * s + m, y0 = -s - m, y1 = rows * s + m;
  return {Vec3(x0, y0, 0), Vec3(x1, y0, 0), Vec3(x1, y1, 0), Vec3(x0, y1, 0)};
}

CalibRenderer::CalibRenderer(const CameraModel& camera, int width_px, int height_px, const CalibImaging& p)
    : cam_(camera), w_(width_px), h_(height_px), p_(p) {
  if (w_ <= 0 || h_ <= 0) throw std::invalid_argument("CalibRenderer: empty image size");
  gw_ = (w_ - 1) / kGrid + 2;
  gh_ = (h_ - 1) / kGrid + 2;
  const auto n = static_cast<std::size_t>(gw_) * static_cast<std::size_t>(gh_);
  gx_.assign(n, 0);
  gy_.assign(n, 0);
  gvalid_.assign(n, 0);
  for (int j = 0; j < gh_; ++j) {
    for (int i = 0; i < gw_; ++i) {
      const auto k = static_cast<std::size_t>(j) * static_cast<std::size_t>(gw_) + static_cast<std::size_t>(i);
      const auto xy = cam_.pixel_to_normalized(Vec2(i * kGrid, j * kGrid));
      if (!xy) continue;
      gx_[k] = xy->x();
      gy_[k] = xy->y();
      gvalid_[k] = 1;
    }
  }
  noise_table_.resize(kNoiseTable);
  for (std::size_t i = 0; i < kNoiseTable; ++i)
    noise_table_[i] = static_cast<float>(gaussian(p_.seed, 0x6e6f697365ULL, i));
}

bool CalibRenderer::board_in_view(const Checkerboard& b, const Transform& camera_T_board, double border_px) const {
  if (camera_T_board.linear().col(2).dot(camera_T_board.translation()) <= 0) return false;  // seen from behind
  const auto outline = b.outline();
  for (std::size_t k = 0; k < outline.size(); ++k) {
    // Sample the outline's edges too: distortion bends them.
    const Vec3 a = outline[k], c = outline[(k + 1) % outline.size()];
    for (int t = 0; t <= 8; ++t) {
      const Vec3 pb = a + (c - a) * (t / 8.0);
      const auto uv = cam_.project(camera_T_board * pb);
      if (!uv) return false;
      if (uv->x() < border_px || uv->y() < border_px || uv->x() > w_ - 1 - border_px || uv->y() > h_ - 1 - border_px)
        return false;
    }
  }
  return true;
}

void CalibRenderer::render_board(const Checkerboard& b, const Transform& camera_T_board, std::uint64_t index,
                                 hal::Image8& out) const {
  render(b, camera_T_board, nullptr, index, out);
}

void CalibRenderer::render_laser(const Checkerboard& b, const Transform& camera_T_board, const LaserPlane& plane,
                                 std::uint64_t index, hal::Image8& out) const {
  render(b, camera_T_board, &plane, index, out);
}

void CalibRenderer::render(const Checkerboard& b, const Transform& camera_T_board, const LaserPlane* plane,
                           std::uint64_t index, hal::Image8& out) const {
  if (out.width != w_ || out.height != h_) out.allocate(w_, h_);
  // Board plane: camera point = [r1 r2 t] (X, Y, 1); its inverse maps a ray to the board.
  Mat3 hmat;
  hmat.col(0) = camera_T_board.linear().col(0);
  hmat.col(1) = camera_T_board.linear().col(1);
  hmat.col(2) = camera_T_board.translation();
  const Mat3 hinv = hmat.inverse();
  // Laser line on the board: g(X, Y) = ga X + gb Y + gc = signed distance (mm) of the board
  // point to the laser plane.
  double ga = 0, gb = 0, gc = 0;
  if (plane) {
    ga = plane->normal.dot(hmat.col(0));
    gb = plane->normal.dot(hmat.col(1));
    gc = plane->normal.dot(hmat.col(2)) + plane->d_mm;
  }
  const double sigma = std::max(0.3, p_.laser_fwhm_px / 2.354820045);
  const double inv2s2 = 1.0 / (2 * sigma * sigma);
  const double laser_reach = 4.5 * sigma;
  const int ns = std::max(1, p_.supersample);
  const double s = b.square_mm, m = b.margin_mm;
  const double ex0 = -s - m, ex1 = b.cols * s + m, ey0 = -s - m, ey1 = b.rows * s + m;
  const double ambient = plane ? p_.laser_ambient : 1.0;
  const std::uint64_t nseed = mix64(p_.seed ^ mix64(index + 0x9e37ULL));
  const double noise = std::max(0.0, p_.pixel_noise);

  for (int v = 0; v < h_; ++v) {
    const int j0 = v / kGrid;
    const double fv = (v - j0 * kGrid) / static_cast<double>(kGrid);
    std::uint8_t* row = out.row(v);
    std::uint64_t bits = 0;
    for (int u = 0; u < w_; ++u) {
      const int i0 = u / kGrid;
      const double fu = (u - i0 * kGrid) / static_cast<double>(kGrid);
      const auto k00 = static_cast<std::size_t>(j0) * static_cast<std::size_t>(gw_) + static_cast<std::size_t>(i0);
      const std::size_t k10 = k00 + 1, k01 = k00 + static_cast<std::size_t>(gw_), k11 = k01 + 1;
      double gray = p_.background_gray * ambient;
      if (gvalid_[k00] && gvalid_[k10] && gvalid_[k01] && gvalid_[k11]) {
        const double x = (1 - fv) * ((1 - fu) * gx_[k00] + fu * gx_[k10]) + fv * ((1 - fu) * gx_[k01] + fu * gx_[k11]);
        const double y = (1 - fv) * ((1 - fu) * gy_[k00] + fu * gy_[k10]) + fv * ((1 - fu) * gy_[k01] + fu * gy_[k11]);
        const double dxdu = ((1 - fv) * (gx_[k10] - gx_[k00]) + fv * (gx_[k11] - gx_[k01])) / kGrid;
        const double dydu = ((1 - fv) * (gy_[k10] - gy_[k00]) + fv * (gy_[k11] - gy_[k01])) / kGrid;
        const double dxdv = ((1 - fu) * (gx_[k01] - gx_[k00]) + fu * (gx_[k11] - gx_[k10])) / kGrid;
        const double dydv = ((1 - fu) * (gy_[k01] - gy_[k00]) + fu * (gy_[k11] - gy_[k10])) / kGrid;
        const Vec3 hv = hinv * Vec3(x, y, 1.0);
        if (hv.z() > 1e-12) {
          const double X = hv.x() / hv.z(), Y = hv.y() / hv.z();
          // d(X, Y) / d(x, y) of the homography, then chain with d(x, y) / d(u, v).
          const double iz = 1.0 / hv.z();
          const double dXdx = (hinv(0, 0) - X * hinv(2, 0)) * iz, dXdy = (hinv(0, 1) - X * hinv(2, 1)) * iz;
          const double dYdx = (hinv(1, 0) - Y * hinv(2, 0)) * iz, dYdy = (hinv(1, 1) - Y * hinv(2, 1)) * iz;
          const double j_xu = dXdx * dxdu + dXdy * dydu, j_xv = dXdx * dxdv + dXdy * dydv;
          const double j_yu = dYdx * dxdu + dYdy * dydu, j_yv = dYdx * dxdv + dYdy * dydv;
          const double rx = 0.5 * (std::abs(j_xu) + std::abs(j_xv)) + 1e-9;
          const double ry = 0.5 * (std::abs(j_yu) + std::abs(j_yv)) + 1e-9;
          const double dx_edge = std::min({dist_to_grid(X, s), std::abs(X - ex0), std::abs(X - ex1)});
          const double dy_edge = std::min({dist_to_grid(Y, s), std::abs(Y - ey0), std::abs(Y - ey1)});
          int n_on = 0, n_white = 0, n_total = 0;
          if (dx_edge > rx && dy_edge > ry) {
            const Sample smp = board_sample(b, X, Y);
            n_total = 1;
            n_on = smp.on ? 1 : 0;
            n_white = smp.white ? 1 : 0;
          } else {
            for (int sj = 0; sj < ns; ++sj) {
              const double dv = (sj + 0.5) / ns - 0.5;
              for (int si = 0; si < ns; ++si) {
                const double du = (si + 0.5) / ns - 0.5;
                const Sample smp = board_sample(b, X + j_xu * du + j_xv * dv, Y + j_yu * du + j_yv * dv);
                n_on += smp.on ? 1 : 0;
                n_white += smp.white ? 1 : 0;
              }
            }
            n_total = ns * ns;
          }
          const double on = static_cast<double>(n_on) / n_total;
          const double white = static_cast<double>(n_white) / n_total;
          const double black = on - white;
          gray = ambient * (p_.background_gray * (1 - on) + p_.black_gray * black + p_.white_gray * white);
          if (plane) {
            const double g = ga * X + gb * Y + gc;
            const double gu = ga * j_xu + gb * j_yu, gvv = ga * j_xv + gb * j_yv;
            const double gn = std::sqrt(gu * gu + gvv * gvv);
            if (gn > 1e-12) {
              const double dpx = g / gn;
              if (std::abs(dpx) < laser_reach) {
                const double albedo = white + p_.laser_black_albedo * black;
                gray += p_.laser_peak_gray * albedo * std::exp(-dpx * dpx * inv2s2);
              }
            }
          }
        }
      }
      if (noise > 0) {
        if ((u & 3) == 0) bits = mix64(nseed ^ ((static_cast<std::uint64_t>(v) << 20) | static_cast<std::uint64_t>(u)));
        const auto idx = static_cast<std::size_t>(bits & 0xffffU);
        bits >>= 16;
        gray += noise * static_cast<double>(noise_table_[idx]);
      }
      row[u] = static_cast<std::uint8_t>(std::clamp(std::lround(gray), 0L, 255L));
    }
  }
}

std::vector<Transform> camera_calibration_views(const CalibRenderer& r, const Checkerboard& b, int n,
                                                std::uint64_t seed) {
  std::vector<Transform> views;
  const Intrinsics& k = r.camera().intrinsics();
  for (int v = 0; v < n; ++v) {
    const auto kv = static_cast<std::uint64_t>(v);
    const double tilt = v == 0 ? 0.0 : rnd_in(seed, 1, kv, 18, 40) * kDeg;
    const double dir = 2 * std::numbers::pi * v / std::max(1, n - 1) + rnd_in(seed, 2, kv, -0.3, 0.3);
    const double spin = rnd_in(seed, 3, kv, -20, 20) * kDeg;
    const double z = rnd_in(seed, 4, kv, 135, 170);
    // Board centre aimed at a spread of image positions (the corners must cover the image).
    const double au = rnd_in(seed, 5, kv, -1, 1), av = rnd_in(seed, 6, kv, -1, 1);
    Transform pose = Transform::Identity();
    bool found = false;
    for (double scale = 1.0; scale > 0.02 && !found; scale *= 0.85) {
      const double u = k.cx_px + au * scale * 0.45 * r.width();
      const double vv = k.cy_px + av * scale * 0.45 * r.height();
      const Vec3 centre((u - k.cx_px) / k.fx_px * z, (vv - k.cy_px) / k.fy_px * z, z);
      for (double t = tilt; t >= 0 && !found; t -= 4 * kDeg) {
        pose = pose_at(centre, tilt_spin(t, dir, spin), b);
        found = r.board_in_view(b, pose, 12);
      }
    }
    if (found) views.push_back(pose);
  }
  return views;
}

std::vector<Transform> plane_calibration_views(const CalibRenderer& r, const Checkerboard& b,
                                               const LaserPlane& plane, int n, std::uint64_t seed) {
  std::vector<Transform> views;
  const Vec3 nrm = plane.normal;
  for (int v = 0; v < n; ++v) {
    const auto kv = static_cast<std::uint64_t>(v);
    const double z = 130 + 45.0 * (v + rnd(seed, 11, kv)) / std::max(1, n);
    const double x = rnd_in(seed, 12, kv, -20, 20);
    const double tilt = rnd_in(seed, 13, kv, 10, 35) * kDeg;
    const double dir = rnd_in(seed, 14, kv, 0, 2 * std::numbers::pi);
    const double spin = rnd_in(seed, 15, kv, -25, 25) * kDeg;
    Transform pose = Transform::Identity();
    bool found = false;
    for (double scale = 1.0; scale > 0.02 && !found; scale *= 0.8) {
      // A point on the plane: (x, y, z) solved for y, or moved along the normal.
      Vec3 p(x * scale, 0, z);
      if (std::abs(nrm.y()) > 0.2)
        p.y() = -(plane.d_mm + nrm.x() * p.x() + nrm.z() * p.z()) / nrm.y();
      else
        p -= nrm * plane.signed_distance_mm(p);
      pose = pose_at(p, tilt_spin(tilt * scale, dir, spin * scale), b);
      found = r.board_in_view(b, pose, 12);
    }
    if (found) views.push_back(pose);
  }
  return views;
}

std::vector<Transform> check_views(const CalibRenderer& r, const Checkerboard& b, const LaserPlane& plane, int n,
                                   std::uint64_t seed) {
  std::vector<Transform> views;
  const Vec3 nrm = plane.normal;
  const int j_row = b.rows / 2;
  for (int v = 0; v < n; ++v) {
    const auto kv = static_cast<std::uint64_t>(v);
    const double z = rnd_in(seed, 21, kv, 138, 162);
    const double spin = rnd_in(seed, 22, kv, -8, 8) * kDeg;
    const double tilt = rnd_in(seed, 23, kv, -15, 15) * kDeg;
    // Row direction: the camera's x axis in the plane, turned about the normal.
    Vec3 ex = Vec3::UnitX() - nrm * nrm.x();
    if (ex.norm() < 0.2) ex = Vec3::UnitY() - nrm * nrm.y();
    ex = Eigen::AngleAxisd(spin, nrm) * ex.normalized();
    Vec3 ez = Vec3::UnitZ() - ex * ex.z();
    ez = Eigen::AngleAxisd(tilt, ex) * ez.normalized();
    const Vec3 ey = ez.cross(ex);
    Mat3 rot;
    rot.col(0) = ex;
    rot.col(1) = ey;
    rot.col(2) = ez;
    Vec3 p0(0, 0, z);
    if (std::abs(nrm.y()) > 0.2)
      p0.y() = -(plane.d_mm + nrm.z() * z) / nrm.y();
    else
      p0 -= nrm * plane.signed_distance_mm(p0);
    const Vec3 origin = p0 - ex * ((b.cols - 1) * b.square_mm / 2) - ey * (j_row * b.square_mm);
    const Transform pose = make_transform(rot, origin);
    if (r.board_in_view(b, pose, 12)) views.push_back(pose);
  }
  return views;
}

HandEyeViews hand_eye_views(const CalibRenderer& r, const Checkerboard& b, const Transform& base_T_board,
                            const Transform& tool_T_camera, int n, double noise_mm, double noise_rad,
                            std::uint64_t seed) {
  HandEyeViews h;
  const Intrinsics& k = r.camera().intrinsics();
  for (int v = 0; v < n; ++v) {
    const auto kv = static_cast<std::uint64_t>(v);
    const double tilt = rnd_in(seed, 31, kv, 15, 35) * kDeg;
    const double dir = 2 * std::numbers::pi * v / std::max(1, n) + rnd_in(seed, 32, kv, -0.3, 0.3);
    const double spin = rnd_in(seed, 33, kv, -40, 40) * kDeg;
    const double z = rnd_in(seed, 34, kv, 135, 165);
    const double au = rnd_in(seed, 35, kv, -0.5, 0.5), av = rnd_in(seed, 36, kv, -0.5, 0.5);
    Transform pose = Transform::Identity();
    bool found = false;
    for (double scale = 1.0; scale > 0.02 && !found; scale *= 0.8) {
      const Vec3 centre(au * scale * 0.3 * r.width() / k.fx_px * z, av * scale * 0.3 * r.height() / k.fy_px * z, z);
      pose = pose_at(centre, tilt_spin(tilt, dir, spin * scale), b);
      found = r.board_in_view(b, pose, 12);
    }
    if (!found) continue;
    const Transform base_T_tool = base_T_board * pose.inverse() * tool_T_camera.inverse();
    Transform rep = base_T_tool;
    const Vec3 dt(gaussian(seed, 37, 3 * kv), gaussian(seed, 37, 3 * kv + 1), gaussian(seed, 37, 3 * kv + 2));
    const Vec3 dr(gaussian(seed, 38, 3 * kv), gaussian(seed, 38, 3 * kv + 1), gaussian(seed, 38, 3 * kv + 2));
    rep.translation() += dt * noise_mm;
    rep.linear() = matrix_from_rotation_vector(dr * noise_rad) * rep.linear();
    h.base_T_tool.push_back(base_T_tool);
    h.reported.push_back(rep);
    h.camera_T_board.push_back(pose);
  }
  return h;
}

}  // namespace seamtrack::sim
