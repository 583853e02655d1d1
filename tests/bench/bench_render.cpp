// Simulator rendering speed: StripeRenderer against a naive renderer of the same stripe.
//
//   build/bin/seamtrack-bench --benchmark_filter=Render
#include "seamtrack/sim/renderer.hpp"
#include "seamtrack/sim/workpiece.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

using namespace seamtrack;
using namespace seamtrack::sim;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// The sensor of config/sim-cell.yaml (1536x1024), or a 2592x2048 one with the same view.
struct Setup {
  CameraModel camera;
  int width = 1536, height = 1024;
  Transform base_T_tool, base_T_camera;
  Workpiece workpiece;
  Stripe stripe;
  LaserPlane plane_base;

  explicit Setup(bool large)
      : workpiece(SeamCurve(std::vector<Vec3>{Vec3(100, -50, 20), Vec3(250, -40, 22),
                                              Vec3(400, -10, 21)}),
                  [] {
                    JointSpec j;
                    j.type = config::JointType::v_groove;
                    j.groove_angle_rad = 60 * kDeg;
                    j.root_gap_mm = 2;
                    j.thickness_mm = 10;
                    return j;
                  }()) {
    Distortion d;
    d.model = DistortionModel::brown;
    d.k1 = -0.05;
    d.k2 = 0.02;
    if (large) {
      width = 2592;
      height = 2048;
      camera = CameraModel(Intrinsics{4050, 4050, 1296, 1024}, d);
    } else {
      camera = CameraModel(Intrinsics{2400, 2400, 768, 512}, d);
    }
    const Transform tool_T_camera =
        transform_from_xyzrpy({-13.3927, 0, -135.946, 25 * kDeg, 0, 90 * kDeg});
    LaserPlane plane_cam;
    plane_cam.normal = tool_T_camera.inverse().linear() * Vec3::UnitX();
    plane_cam.d_mm = -50.0 + tool_T_camera.translation().x();
    base_T_tool = workpiece.tool_pose_on_seam(120);
    base_T_camera = base_T_tool * tool_T_camera;
    plane_base = plane_in_base(plane_cam, base_T_camera);
    workpiece.intersect(plane_base, 170, stripe);
  }
};

ImagingParams clean() {
  ImagingParams p;
  p.pixel_noise = 1.5;
  return p;
}

ImagingParams heavy() {
  ImagingParams p;
  p.pixel_noise = 3;
  p.speckle = 0.3;
  p.arc_glare = 0.5;
  p.spatter = 1.0;
  p.reflections = 0.5;
  p.hole_probability = 0.3;
  p.jump_probability = 0.2;
  return p;
}

void run(benchmark::State& state, bool large, const ImagingParams& p) {
  Setup s(large);
  StripeRenderer r(s.camera, s.width, s.height, p);
  hal::Image8 img(s.width, s.height);
  FrameTruth truth;
  std::uint64_t frame = 0;
  for (auto _ : state) {
    r.render(s.stripe, s.base_T_camera, frame++, img, truth, s.base_T_tool.translation());
    benchmark::DoNotOptimize(img.data());
    benchmark::ClobberMemory();
  }
  state.counters["px/s"] = benchmark::Counter(static_cast<double>(s.width) * s.height,
                                              benchmark::Counter::kIsIterationInvariantRate);
}

void BM_RenderClean_1536x1024(benchmark::State& state) { run(state, false, clean()); }
void BM_RenderHeavySpatter_1536x1024(benchmark::State& state) { run(state, false, heavy()); }
void BM_Render_2592x2048(benchmark::State& state) { run(state, true, clean()); }
void BM_RenderHeavySpatter_2592x2048(benchmark::State& state) { run(state, true, heavy()); }

// Per-frame geometry: the laser plane meeting the workpiece (called once per frame by the
// simulated camera before render()).
void BM_Render_IntersectOnly(benchmark::State& state) {
  Setup s(false);
  Stripe st;
  double ds = 0;
  for (auto _ : state) {
    s.workpiece.intersect(s.plane_base, 170 + ds, st);
    ds = (ds > 1) ? 0 : ds + 0.01;
    benchmark::DoNotOptimize(st.count);
  }
}

// The naive baseline: every pixel evaluates the Gaussian of its distance to the whole
// projected polyline (vertices projected with distortion, straight between them), and
// draws its noise from std::normal_distribution. Same stripe, same look, no occlusion.
void naive_render(const Setup& s, const ImagingParams& p, std::mt19937& rng, hal::Image8& img) {
  const Transform c_T_b = s.base_T_camera.inverse();
  std::vector<Vec2> poly;
  for (const StripePoint& pt : s.stripe.span()) {
    if (const auto uv = s.camera.project(c_T_b * pt.p_base)) poly.push_back(*uv);
  }
  const double sigma = p.stripe_fwhm_px / (2.0 * std::sqrt(2.0 * std::log(2.0)));
  std::normal_distribution<double> noise(0.0, p.pixel_noise);
  for (int y = 0; y < img.height; ++y) {
    std::uint8_t* row = img.row(y);
    for (int x = 0; x < img.width; ++x) {
      const Vec2 q(x, y);
      double best = 1e300;
      for (std::size_t i = 0; i + 1 < poly.size(); ++i) {
        const Vec2 e = poly[i + 1] - poly[i];
        const double t = std::clamp((q - poly[i]).dot(e) / e.squaredNorm(), 0.0, 1.0);
        best = std::min(best, (poly[i] + t * e - q).squaredNorm());
      }
      const double g = p.background_gray + p.peak_gray * std::exp(-best / (2 * sigma * sigma)) +
                       noise(rng);
      row[x] = static_cast<std::uint8_t>(std::clamp(g, 0.0, 255.0));
    }
  }
}

void BM_RenderNaive_1536x1024(benchmark::State& state) {
  Setup s(false);
  hal::Image8 img(s.width, s.height);
  std::mt19937 rng(1);
  const ImagingParams p = clean();
  for (auto _ : state) {
    naive_render(s, p, rng, img);
    benchmark::DoNotOptimize(img.data());
  }
}

// Only the noise, naively: one std::normal_distribution draw per pixel (what the
// precomputed table with per-row offsets replaces).
void BM_RenderNaiveNoiseOnly_1536x1024(benchmark::State& state) {
  hal::Image8 img(1536, 1024);
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0.0, 1.5);
  for (auto _ : state) {
    for (int y = 0; y < img.height; ++y) {
      std::uint8_t* row = img.row(y);
      for (int x = 0; x < img.width; ++x) {
        row[x] = static_cast<std::uint8_t>(std::clamp(1.0 + noise(rng), 0.0, 255.0));
      }
    }
    benchmark::DoNotOptimize(img.data());
  }
}

}  // namespace

BENCHMARK(BM_RenderClean_1536x1024)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderHeavySpatter_1536x1024)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Render_2592x2048)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderHeavySpatter_2592x2048)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Render_IntersectOnly)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RenderNaive_1536x1024)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderNaiveNoiseOnly_1536x1024)->Unit(benchmark::kMillisecond);
