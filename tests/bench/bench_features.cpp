// Joint feature extraction from a full-width (1536-column) centre line, per joint.
//
//   build/bin/seamtrack-bench --benchmark_filter=BM_Features
//
// The centre line is the exact projection of the simulated stripe (config/sim-cell.yaml's
// sensor, plates 80 mm wide either side so that the stripe spans the image) with 0.2 px of
// Gaussian noise on v. BM_Features uses the sensor model (as the pipeline does);
// BM_Features_ImageOnly does not.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/extract/features.hpp"
#include "seamtrack/sim/workpiece.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <optional>
#include <random>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

using namespace seamtrack;
using extract::CenterLine;
using extract::ColumnState;
using extract::FeatureExtractor;
using extract::Joint;
using extract::JointFeatures;

namespace {

constexpr int kWidth = 1536;

std::size_t at(int i) { return static_cast<std::size_t>(i); }

// The source tree, from this file's path (the bench target defines no source directory).
std::string source_dir() {
  const std::string f = __FILE__;
  const auto pos = f.rfind("tests/bench/");
  return pos == std::string::npos ? std::string(".") : f.substr(0, pos);
}

const config::CellConfig& cell() {
  static const config::CellConfig c = [] {
    const auto r = config::load_cell_config(source_dir() + "/config/sim-cell.yaml");
    if (!r.ok()) throw std::runtime_error("config/sim-cell.yaml does not load");
    return *r.config;
  }();
  return c;
}

bool visible_from(const Vec2& c, const Vec2& q, int seg, std::span<const Vec2> prof) {
  const std::size_t n = prof.size();
  if (seg < 0 || static_cast<std::size_t>(seg) + 1 >= n) return false;
  const Vec2 d = prof[static_cast<std::size_t>(seg) + 1] - prof[static_cast<std::size_t>(seg)];
  if ((c - q).dot(Vec2(-d.y(), d.x())) <= 0.0) return false;
  const Vec2 r = q - c;
  for (std::size_t j = 0; j + 1 < n; ++j) {
    if (static_cast<int>(j) == seg) continue;
    const Vec2 a = prof[j], e = prof[j + 1] - prof[j];
    const double denom = r.x() * e.y() - r.y() * e.x();
    if (std::abs(denom) < 1e-12) continue;
    const Vec2 ac = a - c;
    const double alpha = (ac.x() * e.y() - ac.y() * e.x()) / denom;
    const double beta = (ac.x() * r.y() - ac.y() * r.x()) / denom;
    if (beta < -1e-9 || beta > 1.0 + 1e-9 || alpha <= 1e-9 || alpha >= 1.0 - 1e-9) continue;
    if ((c + alpha * r - q).norm() < 1e-6) continue;
    return false;
  }
  return true;
}

// The exact centre line of the simulated stripe (see tests/unit/test_features.cpp).
CenterLine make_line(Joint joint) {
  sim::JointSpec j;
  j.plate_half_width_mm = 80;
  switch (joint) {
    case Joint::v_groove:
      j.type = config::JointType::v_groove;
      j.root_gap_mm = 1;
      j.thickness_mm = 10;
      break;
    case Joint::fillet:
      j.type = config::JointType::fillet;
      j.groove_angle_rad = std::numbers::pi / 2;
      break;
    case Joint::lap:
      j.type = config::JointType::lap;
      j.thickness_mm = 3;
      break;
    case Joint::butt:
      j.type = config::JointType::butt;
      j.root_gap_mm = 1;
      j.thickness_mm = 5;
      break;
  }
  const std::vector<Vec3> seam{Vec3(400, -120, 200), Vec3(400, 130, 200)};
  const sim::Workpiece wp(sim::SeamCurve(seam), j);
  const auto& cal = cell().calibration;
  Transform base_T_tool = wp.tool_pose_on_seam(100);
  base_T_tool.translation() += 2.0 * wp.frame(100).b;
  base_T_tool.linear() = base_T_tool.linear() * rotation_from_rpy(0.02, 0.01, 0.01);
  const Transform base_T_camera = base_T_tool * cal.tool_T_camera;
  const Transform cam_T_base = base_T_camera.inverse();
  sim::Stripe st;
  wp.intersect(plane_in_base(cal.laser_plane, base_T_camera), 150, st);
  const CameraModel cam = cal.camera_model();
  CenterLine line;
  line.width = kWidth;
  line.v.assign(at(kWidth), 0.f);
  line.peak.assign(at(kWidth), 255.f);
  line.stripe_width.assign(at(kWidth), 5.f);
  line.state.assign(at(kWidth), ColumnState::none);
  std::vector<int> hits(at(kWidth), 0);
  const Vec2 cam_sec = st.frame.to_section(base_T_camera.translation());
  const auto pts = st.span();
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    if (pts[i + 1].run_start) continue;
    std::optional<Vec2> prev;
    for (int k = 0; k <= 400; ++k) {
      const double lam = k / 400.0;
      const Vec2 yz = pts[i].yz + lam * (pts[i + 1].yz - pts[i].yz);
      std::optional<Vec2> uv;
      if (visible_from(cam_sec, yz, pts[i].segment, st.profile_span())) {
        uv = cam.project(cam_T_base * (pts[i].p_base + lam * (pts[i + 1].p_base - pts[i].p_base)));
      }
      if (uv && prev && uv->x() != prev->x()) {
        const double u0 = prev->x(), u1 = uv->x();
        for (int x = std::max(0, static_cast<int>(std::ceil(std::min(u0, u1))));
             x <= std::min(kWidth - 1, static_cast<int>(std::floor(std::max(u0, u1)))); ++x) {
          const auto vv = static_cast<float>(prev->y() + (x - u0) / (u1 - u0) * (uv->y() - prev->y()));
          if (hits[at(x)] > 0 && std::abs(line.v[at(x)] - vv) < 1e-3f) continue;
          ++hits[at(x)];
          line.v[at(x)] = vv;
        }
      }
      prev = uv;
    }
  }
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.2);
  for (int x = 0; x < kWidth; ++x) {
    if (hits[at(x)] != 1) continue;
    line.state[at(x)] = ColumnState::ok;
    line.v[at(x)] += static_cast<float>(noise(rng));
    if (line.valid_count == 0) line.u_min = x;
    line.u_max = x;
    ++line.valid_count;
  }
  return line;
}

void run(benchmark::State& state, Joint joint, bool with_sensor) {
  const CenterLine line = make_line(joint);
  const SensorModel sensor = cell().calibration.sensor_model();
  FeatureExtractor fx(joint, kWidth);
  if (with_sensor) fx.set_sensor(&sensor);
  JointFeatures out;
  if (!fx.extract(line, out)) state.SkipWithError(out.reason);
  for (auto _ : state) {
    fx.extract(line, out);
    benchmark::DoNotOptimize(out.seam_px);
    benchmark::ClobberMemory();
  }
  state.counters["columns"] = line.valid_count;
}

void BM_Features(benchmark::State& state, Joint joint) { run(state, joint, true); }
void BM_Features_ImageOnly(benchmark::State& state, Joint joint) { run(state, joint, false); }

}  // namespace

BENCHMARK_CAPTURE(BM_Features, v_groove, Joint::v_groove)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Features, fillet, Joint::fillet)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Features, lap, Joint::lap)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Features, butt, Joint::butt)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Features_ImageOnly, v_groove, Joint::v_groove)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Features_ImageOnly, fillet, Joint::fillet)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Features_ImageOnly, lap, Joint::lap)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Features_ImageOnly, butt, Joint::butt)->Unit(benchmark::kMicrosecond);
