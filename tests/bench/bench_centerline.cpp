// Stripe centre line speed (include/seamtrack/extract/centerline.hpp): tracked (steady
// state: the previous frame's line as the prior) and cold (whole-frame search), barycentre
// and Steger, at 1536x1024 and 2592x2048, against the memory floor (one pass summing every
// pixel of the same frame) in the same run.
//
//   build/bin/seamtrack-bench --benchmark_filter='CenterLine|MemoryFloor' --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include "seamtrack/extract/centerline.hpp"
#include "seamtrack/hal/image.hpp"
#include "seamtrack/sim/renderer.hpp"
#include "seamtrack/sim/workpiece.hpp"

#include <benchmark/benchmark.h>

#include <cstdint>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

using namespace seamtrack;
using namespace seamtrack::extract;
using namespace seamtrack::sim;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// The reference sensor of config/sim-cell.yaml (fx = fy = 1500 px, 1536x1024), or a 2592x2048
// one with the same field of view (fx scaled, principal point at its centre: the stripe covers
// the same part of the image, ~1360 columns), looking at a V-groove with moderate welding
// disturbances (noise, speckle, glare, spatter, reflections).
struct Frame {
  int width, height;
  hal::Image8 img;
  GrayView view() const { return GrayView{img.data(), img.width, img.height, img.stride}; }

  explicit Frame(bool large) : width(large ? 2592 : 1536), height(large ? 2048 : 1024), img(width, height) {
    Distortion d;
    d.model = DistortionModel::brown;
    d.k1 = -0.05;
    d.k2 = 0.02;
    const double f = 1500.0 * width / 1536.0;  // the stripe spans the same part of either sensor
    const CameraModel camera(Intrinsics{f, f, width / 2.0, height / 2.0}, d);
    const Transform tool_T_camera = transform_from_xyzrpy({-13.3927, 0, -135.946, 25 * kDeg, 0, 90 * kDeg});
    LaserPlane plane_cam;
    plane_cam.normal = tool_T_camera.inverse().linear() * Vec3::UnitX();
    plane_cam.d_mm = -50.0 + tool_T_camera.translation().x();
    JointSpec j;
    j.type = config::JointType::v_groove;
    j.groove_angle_rad = 60 * kDeg;
    j.root_gap_mm = 0.5;
    j.thickness_mm = 5;
    const Workpiece wp(SeamCurve(std::vector<Vec3>{Vec3(400, -120, 200), Vec3(400, 130, 200)}), j);
    const Transform base_T_tool = wp.tool_pose_on_seam(60);
    const Transform base_T_camera = base_T_tool * tool_T_camera;
    Stripe stripe;
    wp.intersect(plane_in_base(plane_cam, base_T_camera), 110, stripe);
    ImagingParams p;
    p.seed = 5;
    p.stripe_fwhm_px = 5;
    p.peak_gray = 320;
    p.background_gray = 6;
    p.pixel_noise = 3;
    p.speckle = 0.2;
    p.arc_glare = 0.25;
    p.spatter = 0.5;
    p.reflections = 0.5;
    StripeRenderer r(camera, width, height, p);
    FrameTruth truth;
    r.render(stripe, base_T_camera, 1, img, truth, Vec3(base_T_tool.translation()));
  }
};

const Frame& frame(bool large) {
  static const Frame small(false), big(true);
  return large ? big : small;
}

CenterLineParams params(CenterMethod m) {
  CenterLineParams p;
  p.method = m;
  p.expected_fwhm_px = 5;
  return p;
}

void run(benchmark::State& state, bool large, bool tracked, CenterMethod m) {
  const Frame& f = frame(large);
  CenterLineExtractor x(f.width, f.height, params(m));
  CenterLine prior, out;
  prior.allocate(f.width);
  out.allocate(f.width);
  x.extract(f.view(), nullptr, prior);
  for (auto _ : state) {
    const int n = x.extract(f.view(), tracked ? &prior : nullptr, out);
    benchmark::DoNotOptimize(n);
    benchmark::ClobberMemory();
  }
  state.counters["valid"] = out.valid_count;
  state.counters["roi_rows"] = out.roi_v1 - out.roi_v0 + 1;
}

// The memory floor: one pass summing every pixel of the frame.
void memory_floor(benchmark::State& state, bool large) {
  const Frame& f = frame(large);
  for (auto _ : state) {
    std::uint32_t s = 0;
    for (int y = 0; y < f.height; ++y) {
      const std::uint8_t* r = f.img.row(y);
      for (int x = 0; x < f.width; ++x) s += r[x];
    }
    benchmark::DoNotOptimize(s);
    benchmark::ClobberMemory();
  }
}

const bool registered = [] {
  for (bool large : {false, true}) {
    const std::string size = large ? "/2592x2048" : "/1536x1024";
    benchmark::RegisterBenchmark(("BM_MemoryFloor" + size).c_str(), [large](benchmark::State& s) { memory_floor(s, large); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_CenterLineTracked" + size).c_str(),
                                 [large](benchmark::State& s) { run(s, large, true, CenterMethod::barycentre); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_CenterLineCold" + size).c_str(),
                                 [large](benchmark::State& s) { run(s, large, false, CenterMethod::barycentre); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_CenterLineTrackedSteger" + size).c_str(),
                                 [large](benchmark::State& s) { run(s, large, true, CenterMethod::steger); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_CenterLineColdSteger" + size).c_str(),
                                 [large](benchmark::State& s) { run(s, large, false, CenterMethod::steger); })
        ->Unit(benchmark::kMillisecond);
  }
  return true;
}();

}  // namespace
