// Simulated segmented scans of a sim::Workpiece (docs/reconstruction.md).
#include "seamtrack/recon/scan_sim.hpp"

#include "seamtrack/sim/random.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace seamtrack::recon {
namespace {
constexpr double kDeg = std::numbers::pi / 180.0;
constexpr std::uint64_t kNoiseStream = 0x5ca9;
constexpr std::uint64_t kPoseStream = 0x9053;
}  // namespace

double sim_lap_gap(const ScanSimParams& p, double s_mm, double length_mm) {
  return p.lap_gap_mm + p.lap_gap_wave_mm * std::sin(2 * std::numbers::pi * s_mm / std::max(length_mm, 1e-9));
}

sim::WorkpieceResult workpiece_from_spec(const sim::WorkpieceSpec& w) {
  sim::SeamCurveResult curve = sim::SeamCurve::create(w.seam_points_mm);
  if (!curve.ok()) return {std::nullopt, "workpiece.seam.points_mm: " + curve.error};
  sim::JointSpec js;
  js.type = w.joint;
  if (w.groove_angle_rad > 0) js.groove_angle_rad = w.groove_angle_rad;
  js.root_gap_mm = w.root_gap_mm;
  js.thickness_mm = w.thickness_mm;
  js.plate_half_width_mm = w.plate_width_mm;
  js.stripe_step_mm = 1.0;
  sim::WorkpieceResult r = sim::Workpiece::create(std::move(*curve.curve), js, w.up);
  if (!r.ok()) r.error = "workpiece: " + r.error;
  return r;
}

ScanSimResult simulate_scan(const sim::Workpiece& wp, const SensorModel& sensor, const ScanSimParams& prm) {
  ScanSimResult res;
  const config::JointType jt = wp.joint().type;
  if (jt != config::JointType::lap && jt != config::JointType::v_groove) {
    res.error = "scan simulation: lap and v_groove joints only";
    return res;
  }
  if (!(prm.spacing_mm > 0.01) || !(prm.segment_mm > 2 * prm.spacing_mm) || prm.overrun_mm < 0 || prm.noise_px < 0) {
    res.error = "scan simulation: spacing_mm > 0.01, segment_mm > 2 spacing_mm, overrun_mm >= 0, noise_px >= 0";
    return res;
  }
  const double L = wp.curve().length();
  const double t = wp.joint().thickness_mm;
  const bool lap = jt == config::JointType::lap;
  // Where the laser plane crosses the tool's x axis.
  const LaserPlane plane_tool = plane_in_base(sensor.plane(), sensor.tool_T_camera());
  if (std::abs(plane_tool.normal.x()) < 0.3) {
    res.error = "scan simulation: the laser plane does not stand across the tool's x axis";
    return res;
  }
  const double x_la = -plane_tool.d_mm / plane_tool.normal.x();

  auto knot_pose = [&](double s, int k) {
    const sim::SectionFrame f = wp.frame(s);
    Mat3 r;
    r.col(0) = f.t;
    r.col(1) = -f.b;
    r.col(2) = -f.n;
    const double yaw = (k % 2 == 0 ? 1.0 : -1.0) * prm.yaw_deg * kDeg;
    const Mat3 rr = r * rot_z(yaw);
    return make_transform(rr, f.origin - rr * Vec3(x_la, 0, 0));
  };
  const double s_begin = -prm.overrun_mm, s_end = L + prm.overrun_mm;
  const int nseg = std::max(1, static_cast<int>(std::ceil((s_end - s_begin) / prm.segment_mm - 1e-9)));
  const double seg_len = (s_end - s_begin) / nseg;
  const Transform tool_T_cam = sensor.tool_T_camera();
  const CameraModel& cam = sensor.camera();

  std::vector<double> best_v(static_cast<std::size_t>(prm.width_px));
  std::vector<double> best_z(static_cast<std::size_t>(prm.width_px));
  sim::Stripe stripe;
  std::uint64_t profile_index = 0;
  for (int k = 0; k < nseg; ++k) {
    const double sa = s_begin + k * seg_len, sb = sa + seg_len;
    const Transform A = knot_pose(sa, k), B = knot_pose(sb, k + 1);
    const bool last = k == nseg - 1;
    const int n = static_cast<int>(std::lround(seg_len / prm.spacing_mm)) + (last ? 1 : 0);
    const double denom = last ? n - 1 : n;
    Segment seg;
    // The poses the robot reports: the true ones with the repeatability error.
    auto recorded = [&](const Transform& truth, std::uint64_t which) {
      if (prm.pose_noise_mm <= 0 && prm.pose_noise_deg <= 0) return truth;
      const std::uint64_t base = 8 * (2 * static_cast<std::uint64_t>(k) + which);
      auto g = [&](std::uint64_t i) { return sim::gaussian(prm.seed, kPoseStream, base + i); };
      const Vec3 dt(g(0), g(1), g(2));
      const Vec3 dr(g(3), g(4), g(5));
      Transform rec = truth;
      rec.translation() += prm.pose_noise_mm * dt;
      rec.linear() = matrix_from_rotation_vector(prm.pose_noise_deg * kDeg * dr) * truth.linear();
      return rec;
    };
    seg.start_pose = recorded(A, 0);
    seg.end_pose = recorded(interpolate(A, B, (n - 1) / denom), 1);
    seg.file = "segment-" + std::to_string(1000 + k).substr(1) + ".csv";
    for (int j = 0; j < n; ++j, ++profile_index) {
      const double frac = j / denom;
      const Transform base_T_tool = interpolate(A, B, frac);
      const Transform base_T_cam = base_T_tool * tool_T_cam;
      const Transform cam_T_base = base_T_cam.inverse();
      const LaserPlane plane = plane_in_base(sensor.plane(), base_T_cam);
      const double s_hint = sa + frac * seg_len;
      wp.intersect(plane, s_hint, stripe);
      // Stripe points (lap: the sheet raised by the gap).
      std::vector<Vec3> pts;
      std::vector<char> starts;
      bool break_next = false;
      for (const sim::StripePoint& sp : stripe.span()) {
        Vec3 p = sp.p_base;
        if (lap && sp.segment <= 1) {
          double s = sp.s_mm;
          bool ok = true;
          for (int it = 0; it < 3 && ok; ++it) {
            const double g = sim_lap_gap(prm, s, L);
            const Vec2 yz2 = sp.segment == 0 ? Vec2(sp.yz.x(), t + g) : Vec2(0.0, sp.yz.y() * (t + g) / t);
            const auto s2 = wp.solve_on_plane(plane, yz2, s);
            if (!s2) {
              ok = false;
              break;
            }
            s = *s2;
            p = wp.surface_point(s, yz2);
          }
          if (!ok || s < 0 || s > L) {
            break_next = true;
            continue;
          }
        }
        pts.push_back(p);
        starts.push_back(sp.run_start || break_next || pts.size() == 1 ? 1 : 0);
        break_next = false;
      }
      std::fill(best_z.begin(), best_z.end(), std::numeric_limits<double>::infinity());
      // Dense samples along each run, projected; per column the crossing nearest the camera.
      bool have_prev = false;
      Vec2 prev_uv(0, 0);
      double prev_z = 0;
      auto sample = [&](const Vec3& p_base) {
        const Vec3 pc = cam_T_base * p_base;
        const auto uv = cam.project(pc);
        if (!uv) {
          have_prev = false;
          return;
        }
        if (have_prev) {
          const double u0 = std::min(prev_uv.x(), uv->x()), u1 = std::max(prev_uv.x(), uv->x());
          for (int u = static_cast<int>(std::ceil(u0)); u <= static_cast<int>(std::floor(u1)); ++u) {
            if (u < 0 || u >= prm.width_px) continue;
            const double w = u1 > u0 ? (u - prev_uv.x()) / (uv->x() - prev_uv.x()) : 0.0;
            const double v = prev_uv.y() + w * (uv->y() - prev_uv.y());
            const double z = prev_z + w * (pc.z() - prev_z);
            if (z < best_z[static_cast<std::size_t>(u)]) {
              best_z[static_cast<std::size_t>(u)] = z;
              best_v[static_cast<std::size_t>(u)] = v;
            }
          }
        }
        prev_uv = *uv;
        prev_z = pc.z();
        have_prev = true;
      };
      for (std::size_t i = 0; i < pts.size(); ++i) {
        if (starts[i]) {
          have_prev = false;
          sample(pts[i]);
          continue;
        }
        const Vec3 a = pts[i - 1], b = pts[i];
        const int sub = std::max(1, static_cast<int>(std::ceil((b - a).norm() / 0.02)));
        for (int q = 1; q <= sub; ++q) sample(a + (b - a) * (static_cast<double>(q) / sub));
      }
      Profile prof;
      for (int u = 0; u < prm.width_px; ++u) {
        if (!std::isfinite(best_z[static_cast<std::size_t>(u)])) continue;
        const double v = best_v[static_cast<std::size_t>(u)] +
                         prm.noise_px * sim::gaussian(prm.seed, kNoiseStream + profile_index, static_cast<std::uint64_t>(u));
        if (v < 0 || v > prm.height_px - 1) continue;
        const Triangulated tr = sensor.pixel_to_camera(Vec2(u, v));
        if (!tr.ok()) continue;
        prof.points.push_back({u, tr.p});
      }
      seg.profiles.push_back(std::move(prof));
    }
    res.scan.segments.push_back(std::move(seg));
  }
  res.scan.frame = ProfileFrame::camera;
  res.scan.up = wp.up();
  ScanJoint sj;
  sj.type = jt;
  sj.thickness_mm = t;
  sj.groove_angle_rad = wp.joint().groove_angle_rad;
  res.scan.joint = sj;

  // Truth.
  Truth& tr = res.truth;
  for (double s = 0; s <= L + 1e-9; s += 0.1) {
    const double sc = std::min(s, L);
    tr.seam.push_back(wp.curve().point(sc));
    if (lap) {
      const double g = sim_lap_gap(prm, sc, L);
      tr.edge_a.push_back(wp.surface_point(sc, Vec2(0, t + g)));
      tr.gap_mm.push_back(g);
    } else {
      tr.gap_mm.push_back(wp.joint().root_gap_mm);
    }
  }
  if (tr.seam.size() < 2 || (tr.seam.back() - wp.curve().point(L)).norm() > 1e-9) {
    tr.seam.push_back(wp.curve().point(L));
    if (lap) tr.edge_a.push_back(wp.surface_point(L, Vec2(0, t + sim_lap_gap(prm, L, L))));
    tr.gap_mm.push_back(lap ? sim_lap_gap(prm, L, L) : wp.joint().root_gap_mm);
  }
  tr.start = wp.curve().point(0);
  tr.end = wp.curve().point(L);
  if (lap) {
    tr.top_start = wp.surface_point(0, Vec2(0, t + sim_lap_gap(prm, 0, L)));
    tr.top_end = wp.surface_point(L, Vec2(0, t + sim_lap_gap(prm, L, L)));
  }
  return res;
}

}  // namespace seamtrack::recon
