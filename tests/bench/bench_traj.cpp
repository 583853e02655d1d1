// Look-ahead buffer and trajectory: cost per seam point (Pauta, PathBuilder) and per
// control cycle (velocity law).
//
//   build/bin/seamtrack-bench --benchmark_filter='Pauta|PathBuilder|VelocityLaw'
#include "seamtrack/core/lookahead.hpp"
#include "seamtrack/core/pauta.hpp"
#include "seamtrack/core/posture.hpp"
#include "seamtrack/core/velocity_law.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

using namespace seamtrack;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// A noisy helix seen at 30 fps while travelling 8 mm/s, 5 % outliers, V-groove sides.
std::vector<SeamPoint> make_points(std::size_t n) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<SeamPoint> v;
  v.reserve(n);
  const double r = 60, c = std::hypot(60.0, 60.0 / (2 * std::numbers::pi));
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / 30.0, s = 8 * t, th = s / c;
    SeamPoint p;
    p.t_s = t;
    p.p_mm = Vec3(r * std::cos(th), r * std::sin(th), 60 * th / (2 * std::numbers::pi)) +
             0.05 * Vec3(g(rng), g(rng), g(rng));
    if (u01(rng) < 0.05) p.p_mm += 3.0 * Vec3(g(rng), g(rng), g(rng)).normalized();
    const Vec3 tan = Vec3(-std::sin(th), std::cos(th), 0.16).normalized();
    const Vec3 n = (Vec3::UnitZ() - tan.z() * tan).normalized(), b = n.cross(tan);
    p.side_l = 0.5 * b + 0.87 * n;
    p.side_r = -0.5 * b + 0.87 * n;
    p.camera_mm = p.p_mm + 130 * n - 45 * tan;
    p.has_camera = true;
    v.push_back(p);
  }
  return v;
}

void BM_PautaPush(benchmark::State& state) {
  PautaConfig cfg;
  cfg.window = static_cast<int>(state.range(0));
  PautaFilter f(cfg);
  const auto pts = make_points(1 << 14);
  std::size_t i = 0;
  double t0 = 0;
  SeamPoint out;
  for (auto _ : state) {
    SeamPoint p = pts[i];
    p.t_s += t0;  // keep the times increasing when the data wraps around
    benchmark::DoNotOptimize(f.push(p));
    while (f.pop(out)) benchmark::DoNotOptimize(out);
    if (++i == pts.size()) {
      i = 0;
      t0 += pts.back().t_s + 1.0;
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.counters["rejected_%"] =
      100.0 * static_cast<double>(f.stats().rejected) / static_cast<double>(f.stats().pushed);
}
BENCHMARK(BM_PautaPush)->Arg(20)->Arg(40)->Unit(benchmark::kMicrosecond);

void BM_PathBuilderPush(benchmark::State& state) {
  PathBuilderConfig cfg;
  cfg.torch = TorchAngles{10 * kDeg, 0, 15};
  PathBuilder b(cfg);
  const auto pts = make_points(1 << 14);
  std::size_t i = 0;
  PathPoint out;
  for (auto _ : state) {
    benchmark::DoNotOptimize(b.push(pts[i]));
    while (b.pop(out)) benchmark::DoNotOptimize(out);
    if (++i == pts.size()) {
      i = 0;
      b.reset();
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_PathBuilderPush)->Unit(benchmark::kMicrosecond);

void BM_VelocityLaw(benchmark::State& state) {
  // A circle of targets every 1 mm, refilled as they are consumed; the tool integrates
  // the command at 250 Hz (the integration is a few ns of the cycle).
  const double rad = 50;
  auto target = [&](int i) {
    const double th = i / rad;
    Mat3 r;
    r.col(0) = Vec3(-std::sin(th), std::cos(th), 0);
    r.col(2) = Vec3(0, 0, -1);
    r.col(1) = r.col(2).cross(r.col(0));
    PathPoint p;
    p.s_mm = i;
    p.t_s = i / 8.0;
    p.path = make_transform(r, rad * Vec3(std::cos(th), std::sin(th), 0));
    p.target = tracking_target(p.path, TorchAngles{10 * kDeg, 0, 15});
    return p;
  };
  LookaheadBuffer buf(256);
  int next = 0;
  while (!buf.full()) buf.push(target(next++));
  VelocityLaw law;
  Transform pose = target(0).target;
  double t = 0;
  const double dt = law.cycle_s();
  for (auto _ : state) {
    const MotionCommand c = law.step(pose, t, t, buf);
    benchmark::DoNotOptimize(c);
    pose.translation() += c.twist.linear_mm_s * dt;
    pose.linear() = (matrix_from_rotation_vector(c.twist.angular_rad_s * dt) * pose.linear()).eval();
    t += dt;
    while (buf.size() < 200) buf.push(target(next++));
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_VelocityLaw)->Unit(benchmark::kNanosecond);

}  // namespace
