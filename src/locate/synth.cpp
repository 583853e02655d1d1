// Synthetic stiffened panel and RGB-D scans. See synth.hpp.
//
// The depth image is rendered with our own z-buffer rasteriser rather than Open3D's
// RaycastingScene: it is a few dozen lines, needs no tensor/Embree setup, and keeps the
// simulator free of Open3D (it is also what a structured-light RGB-D camera sees: one depth
// per pixel, only the nearest surface).
#include "seamtrack/locate/synth.hpp"

#include "seamtrack/locate/locate.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <sstream>

namespace seamtrack::locate {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Stiffener {
  double x0, x1, y, height;
};
constexpr double kPlateX = 600, kPlateY = 400, kPlateT = 10, kStiffT = 10;
// Uneven spacing, heights and lengths: no symmetry of the assembly.
constexpr Stiffener kStiffeners[] = {{40, 560, 70, 80}, {40, 480, 180, 60}, {100, 560, 310, 90}};

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

std::string vec(const Vec3& v) {
  std::ostringstream s;
  s.precision(10);
  s << '[' << v.x() << ", " << v.y() << ", " << v.z() << ']';
  return s.str();
}

}  // namespace

Result true_result(const job::Job& job, const Transform& base_T_cad, const std::map<std::string, Transform>& variations) {
  Result truth;
  truth.status = Status::ok;
  truth.base_T_cad = base_T_cad;
  for (const job::Part& p : job.parts) {
    PartResult pr;
    pr.name = p.name;
    pr.reference = p.name == job.reference_part;
    const auto v = variations.find(p.name);
    pr.variation = v == variations.end() ? Transform::Identity() : v->second;
    pr.base_T_part = base_T_cad * pr.variation;
    pr.ok = true;
    truth.parts.push_back(pr);
  }
  return truth;
}

Mesh box_mesh(const Vec3& lo, const Vec3& hi) {
  Mesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
  // Faces, counter-clockwise seen from outside.
  const int f[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : f) {
    m.triangles.emplace_back(q[0], q[1], q[2]);
    m.triangles.emplace_back(q[0], q[2], q[3]);
  }
  return m;
}

Mesh transformed(const Mesh& m, const Transform& t) {
  Mesh out = m;
  for (Vec3& v : out.vertices) v = t * v;
  return out;
}

void append(Mesh& to, const Mesh& m) {
  const int base = static_cast<int>(to.vertices.size());
  to.vertices.insert(to.vertices.end(), m.vertices.begin(), m.vertices.end());
  for (const Eigen::Vector3i& t : m.triangles) to.triangles.emplace_back(t + Eigen::Vector3i::Constant(base));
}

Panel stiffened_panel() {
  Panel p;
  p.parts.push_back({"plate", box_mesh({0, 0, 0}, {kPlateX, kPlateY, kPlateT})});
  int i = 1;
  for (const Stiffener& s : kStiffeners) {
    const std::string name = "stiffener_" + std::to_string(i);
    p.parts.push_back({name, box_mesh({s.x0, s.y, kPlateT}, {s.x1, s.y + kStiffT, kPlateT + s.height})});
    // A fillet weld each side of the foot: torch 45° into the corner, travelling +x.
    for (int side = 0; side < 2; ++side) {
      job::Weld w;
      w.name = name + (side == 0 ? "_a" : "_b");
      w.part = name;
      w.joint = config::JointType::fillet;
      const double y = side == 0 ? s.y : s.y + kStiffT;
      w.start_mm = Vec3(s.x0 + 10, y, kPlateT);
      w.end_mm = Vec3(s.x1 - 10, y, kPlateT);
      w.start_posture = rotation_from_rpy(side == 0 ? -135 * kDeg : 135 * kDeg, 0, 0);
      w.scan_direction = Vec3::UnitX();
      // alpha, beta as the cell's tracking angles (about the path frame; beta 0: the torch
      // on the corner's bisector, 45° to both plates, as the start posture holds it).
      w.travel_angle_rad = 0;
      w.work_angle_rad = 0;
      w.pitch_mm = 15;
      if (i == 1 && side == 0) {
        // MULTI Fig. 9's change: 10° more travel angle, 5° of work angle, 1 mm less pitch.
        job::PostureChange c;
        c.at_mm = 0.5 * (w.start_mm + w.end_mm);
        c.travel_angle_rad = 10 * kDeg;
        c.work_angle_rad = -5 * kDeg;
        c.pitch_mm = 14;
        w.posture_change = c;
      }
      p.welds.push_back(w);
    }
    ++i;
  }
  return p;
}

std::string write_panel_job(const std::string& dir, const std::string& job_name, const Panel& panel) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return dir + ": cannot create the folder (" + ec.message() + ")";
  std::ostringstream y;
  y << "# A stiffened panel: base plate and three flat-bar stiffeners, each a part; a fillet\n"
       "# weld each side of each stiffener's foot. Written by `seamtrack cloud --write-panel`.\n";
  y << "name: " << job_name << "\nmodel:\n  reference_part: " << panel.parts.front().name << "\n  parts:\n";
  for (const PartModel& p : panel.parts) {
    const std::string file = p.name + ".stl";
    if (std::string err = write_mesh((std::filesystem::path(dir) / file).string(), p.mesh); !err.empty())
      return err;
    y << "    - {name: " << p.name << ", file: " << file << "}\n";
  }
  y << "welds:\n";
  for (const job::Weld& w : panel.welds) {
    const Vec3 rpy = rpy_from_rotation(w.start_posture) / kDeg;
    y << "  - name: " << w.name << "\n    part: " << w.part << "\n    joint: " << config::to_string(w.joint)
      << "\n    start_mm: " << vec(w.start_mm) << "\n    end_mm: " << vec(w.end_mm)
      << "\n    start_posture_rpy_deg: " << vec(rpy) << "\n    scan_direction: " << vec(w.scan_direction)
      << "\n    travel_angle_deg: " << fmt(w.travel_angle_rad / kDeg)
      << "\n    work_angle_deg: " << fmt(w.work_angle_rad / kDeg) << "\n    pitch_mm: " << fmt(w.pitch_mm) << "\n";
    if (w.posture_change)
      y << "    posture_change:\n      at_mm: " << vec(w.posture_change->at_mm)
        << "\n      travel_angle_deg: " << fmt(w.posture_change->travel_angle_rad / kDeg)
        << "\n      work_angle_deg: " << fmt(w.posture_change->work_angle_rad / kDeg)
        << "\n      pitch_mm: " << fmt(w.posture_change->pitch_mm) << "\n";
  }
  y << "localisation:\n  max_depth_mm: 2500\n  min_fitness: 0.6\n  max_rmse_mm: 2\n";
  const auto path = std::filesystem::path(dir) / (job_name + ".yaml");
  std::ofstream out(path);
  out << y.str();
  if (!out) return path.string() + ": cannot write the file";
  return "";
}

Transform look_at(const Vec3& eye, const Vec3& target, const Vec3& up) {
  const Vec3 z = (target - eye).normalized();
  Vec3 x = up.cross(z);
  if (x.norm() < 1e-9) x = Vec3::UnitX().cross(z);
  x.normalize();
  const Vec3 y = z.cross(x);
  Mat3 r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  return make_transform(r, eye);
}

JobScene random_job_scene(std::uint64_t seed, const Vec3& centre_cad, const std::vector<std::string>& moving_parts,
                          double max_variation_mm) {
  constexpr double kDeg = std::numbers::pi / 180;
  std::mt19937_64 rng(seed);
  PlacementRange range;
  range.centre_base = Vec3(700, 0, 0);
  range.xy_mm = 250;
  range.z_lo_mm = 100;
  range.z_hi_mm = 250;
  range.tilt_rad = 3 * kDeg;
  range.target_off_mm = 30;
  JobScene s;
  s.placement = random_placement(rng, centre_cad, range);
  std::uniform_real_distribution<double> var(-max_variation_mm, max_variation_mm), var_yaw(-0.5 * kDeg, 0.5 * kDeg);
  for (const std::string& name : moving_parts) {
    const Vec3 shift(var(rng), var(rng), 0);
    s.variations[name] = make_transform(rot_z(var_yaw(rng)), shift);
  }
  return s;
}

Placement random_placement(std::mt19937_64& rng, const Vec3& centre_cad, const PlacementRange& g) {
  std::uniform_real_distribution<double> yaw(0, 2 * std::numbers::pi), tilt(-g.tilt_rad, g.tilt_rad),
      xy(-g.xy_mm, g.xy_mm), z(g.z_lo_mm, g.z_hi_mm), off(-g.target_off_mm, g.target_off_mm),
      cam_tilt(g.cam_tilt_lo_rad, g.cam_tilt_hi_rad), dist(g.dist_lo_mm, g.dist_hi_mm);
  Placement p;
  const Mat3 r = rot_z(yaw(rng)) * rot_y(tilt(rng)) * rot_x(tilt(rng));
  const double x = xy(rng), y = xy(rng);
  const Vec3 t(g.centre_base.x() + x, g.centre_base.y() + y, g.centre_base.z() + z(rng));
  p.base_T_cad = make_transform(r, t - r * centre_cad);
  const double ox = off(rng), oy = off(rng);
  const Vec3 target = t + Vec3(ox, oy, 0);
  const double a = yaw(rng), c = cam_tilt(rng), d = dist(rng);
  const Vec3 eye = target + d * Vec3(std::sin(c) * std::cos(a), std::sin(c) * std::sin(a), std::cos(c));
  p.base_T_camera = look_at(eye, target, Vec3::UnitZ());
  return p;
}

Cloud synthetic_scan(const std::vector<PartModel>& parts, const ScanSpec& spec) {
  std::mt19937_64 rng(spec.seed);
  // The scene in the base frame.
  Mesh scene;
  Mesh workpiece;
  for (const PartModel& p : parts) {
    Transform t = spec.base_T_cad;
    if (auto it = spec.variations.find(p.name); it != spec.variations.end()) t = spec.base_T_cad * it->second;
    append(workpiece, transformed(p.mesh, t));
  }
  append(scene, workpiece);
  if (spec.floor && !workpiece.vertices.empty()) {
    double zmin = std::numeric_limits<double>::infinity();
    Vec3 centre = Vec3::Zero();
    for (const Vec3& v : workpiece.vertices) {
      zmin = std::min(zmin, v.z());
      centre += v;
    }
    centre /= static_cast<double>(workpiece.vertices.size());
    const double zf = zmin - 30;
    // Tiles, so that the rasteriser's near-plane rejection drops only the tiles behind the camera.
    constexpr double kTile = 100, kHalf = 2000;
    for (double x = -kHalf; x < kHalf; x += kTile)
      for (double y = -kHalf; y < kHalf; y += kTile) {
        Mesh q;
        q.vertices = {{centre.x() + x, centre.y() + y, zf}, {centre.x() + x + kTile, centre.y() + y, zf},
                      {centre.x() + x + kTile, centre.y() + y + kTile, zf}, {centre.x() + x, centre.y() + y + kTile, zf}};
        q.triangles = {{0, 1, 2}, {0, 2, 3}};
        append(scene, q);
      }
    std::uniform_real_distribution<double> angle(0, 2 * std::numbers::pi), dist(450, 750), size(60, 200);
    for (int b = 0; b < spec.boxes; ++b) {
      const double a = angle(rng), r = dist(rng);
      const Vec3 half(size(rng) / 2, size(rng) / 2, size(rng) / 2);
      const Vec3 c(centre.x() + r * std::cos(a), centre.y() + r * std::sin(a), zf + half.z());
      append(scene, transformed(box_mesh(-half, half), make_transform(rot_z(angle(rng)), c)));
    }
  }

  // z-buffer.
  const int w = spec.width_px, h = spec.height_px;
  const double f = spec.focal_px, cx = 0.5 * w, cy = 0.5 * h;
  std::vector<double> depth(static_cast<std::size_t>(w) * static_cast<std::size_t>(h),
                            std::numeric_limits<double>::infinity());
  const Transform cam_T_base = spec.base_T_camera.inverse();
  constexpr double kNear = 50;
  for (const Eigen::Vector3i& t : scene.triangles) {
    Vec3 pc[3];
    Eigen::Vector2d uv[3];
    bool behind = false;
    for (int k = 0; k < 3; ++k) {
      pc[k] = cam_T_base * scene.vertices[static_cast<std::size_t>(t[k])];
      if (pc[k].z() < kNear) behind = true;
      uv[k] = {f * pc[k].x() / pc[k].z() + cx, f * pc[k].y() / pc[k].z() + cy};
    }
    if (behind) continue;
    const double area = (uv[1] - uv[0]).x() * (uv[2] - uv[0]).y() - (uv[1] - uv[0]).y() * (uv[2] - uv[0]).x();
    if (std::abs(area) < 1e-12) continue;
    const int u0 = std::max(0, static_cast<int>(std::floor(std::min({uv[0].x(), uv[1].x(), uv[2].x()}))));
    const int u1 = std::min(w - 1, static_cast<int>(std::ceil(std::max({uv[0].x(), uv[1].x(), uv[2].x()}))));
    const int v0 = std::max(0, static_cast<int>(std::floor(std::min({uv[0].y(), uv[1].y(), uv[2].y()}))));
    const int v1 = std::min(h - 1, static_cast<int>(std::ceil(std::max({uv[0].y(), uv[1].y(), uv[2].y()}))));
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) {
        const Eigen::Vector2d p(u + 0.5, v + 0.5);
        auto edge = [&](int a, int b) {
          return ((uv[b] - uv[a]).x() * (p - uv[a]).y() - (uv[b] - uv[a]).y() * (p - uv[a]).x()) / area;
        };
        const double b0 = edge(1, 2), b1 = edge(2, 0), b2 = edge(0, 1);
        if (b0 < 0 || b1 < 0 || b2 < 0) continue;
        // Perspective-correct depth: 1/z is linear in the image.
        const double z = 1.0 / (b0 / pc[0].z() + b1 / pc[1].z() + b2 / pc[2].z());
        double& d = depth[static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u)];
        if (z < d) d = z;
      }
  }

  // Noise, flying pixels, back-projection.
  std::normal_distribution<double> noise(0, 1);
  std::uniform_real_distribution<double> unit(0, 1), fly(300, 4000);
  Cloud out;
  out.reserve(depth.size());
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      double z = depth[static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u)];
      if (unit(rng) < spec.outlier_ratio)
        z = fly(rng);
      else if (!std::isfinite(z))
        continue;
      else
        z += spec.depth_noise_mm * (z / 1000) * (z / 1000) * noise(rng);
      out.emplace_back((u + 0.5 - cx) * z / f, (v + 0.5 - cy) * z / f, z);
    }
  return out;
}

}  // namespace seamtrack::locate
