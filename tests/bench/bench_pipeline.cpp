// The pipeline's processing path per frame: extraction (centre line, features, pixel ->
// camera -> base with the pose interpolated at the frame time) + planner (Pauta, path
// builder, targets) + the motion cycle that takes the new targets (velocity law, limits).
// The frames are rendered along the default scenario's seam (config/scenarios/
// v-groove-spatial.yaml) with the torch on its tracking target, outside the timed region.
//
//   build/bin/seamtrack-bench --benchmark_filter=FrameToCommand
#include "seamtrack/runtime/pipeline.hpp"
#include "seamtrack/sim/scenario.hpp"
#include "seamtrack/sim/sim_cell.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

using namespace seamtrack;

namespace {

/// The source tree, from this file's path (the benchmark target has no SEAMTRACK_SOURCE_DIR).
std::string source_dir() {
  std::string f = __FILE__;
  const auto pos = f.rfind("tests/bench/");
  return pos == std::string::npos ? std::string(".") : f.substr(0, pos);
}

void BM_FrameToCommand(benchmark::State& state) {
  const auto loaded = config::load_cell_config(source_dir() + "config/sim-cell.yaml");
  const auto sc = sim::load_scenario(source_dir() + "config/scenarios/v-groove-spatial.yaml");
  if (!loaded.ok() || !sc.ok()) {
    state.SkipWithError("config/sim-cell.yaml or the scenario does not load");
    return;
  }
  const config::CellConfig& cell = *loaded.config;
  hal::ManualClock clock(0);
  std::string err;
  auto simcell = sim::SimCell::create(cell, *sc.scenario, clock, err);
  if (!simcell) {
    state.SkipWithError(err.c_str());
    return;
  }
  const runtime::PipelineConfig cfg = runtime::PipelineConfig::from_cell(cell);
  const double fps = cell.camera.frame_rate_hz, speed = cell.tracking.travel_speed_mm_s;
  const double dt = 1.0 / cfg.law.control_rate_hz;
  const double length = simcell->workpiece().curve().length();
  sim::FrameTruth truth;
  runtime::Frame frame;
  frame.image.allocate(cell.camera.width_px, cell.camera.height_px);

  std::unique_ptr<runtime::ExtractionStage> ex;
  std::unique_ptr<runtime::PlannerStage> pl;
  std::unique_ptr<runtime::MotionStage> mo;
  std::unique_ptr<runtime::PoseHistory> poses;
  runtime::SpscQueue<runtime::PathMsg> q(cfg.path_queue);
  auto reset = [&] {
    ex = std::make_unique<runtime::ExtractionStage>(cfg, cell.camera.width_px, cell.camera.height_px);
    pl = std::make_unique<runtime::PlannerStage>(cfg);
    mo = std::make_unique<runtime::MotionStage>(cfg);
    poses = std::make_unique<runtime::PoseHistory>(cfg.pose_history);
    runtime::PathMsg m;
    while (q.try_pop(m)) {
    }
  };
  reset();
  std::vector<double> ms;
  ms.reserve(1 << 16);
  std::uint64_t k = 0, valid = 0, frames = 0, updates = 0;
  double t_base = 0;
  for (auto _ : state) {
    // Untimed: the frame of the torch on its target at s, and the robot's pose history.
    const double t = t_base + static_cast<double>(k) / fps;
    const double s = speed * static_cast<double>(k) / fps;
    if (s > length - 60) {
      reset();
      t_base = t + 1;
      k = 0;
    }
    const Transform tool = tracking_target(simcell->tool_pose_on_seam(s), cfg.path.torch);
    simcell->render_at(tool, k, s + cell.tracking.look_ahead_mm, frame.image, truth);
    frame.t_s = t;
    frame.sequence = k;
    (void)poses->push(StampedPose{t - 0.004, tool});
    (void)poses->push(StampedPose{t + 0.004, tool});
    hal::RobotState rs;
    rs.t_s = t;
    rs.base_T_tool = tool;
    rs.link = hal::RobotLink::connected;
    ++k;

    const auto t0 = std::chrono::steady_clock::now();
    const runtime::SeamMsg m = ex->process(frame, *poses);
    pl->process(m, q, m.proc_ns);
    runtime::CycleSample sample;
    std::int64_t proc = 0;
    const Twist c = mo->cycle(t + dt, &rs, q, sample, proc);
    benchmark::DoNotOptimize(c);
    const auto t1 = std::chrono::steady_clock::now();
    const double sec = std::chrono::duration<double>(t1 - t0).count();
    state.SetIterationTime(sec);
    ms.push_back(sec * 1e3);
    ++frames;
    valid += m.valid ? 1 : 0;
    updates += proc >= 0 ? 1 : 0;
  }
  std::sort(ms.begin(), ms.end());
  if (!ms.empty()) {
    state.counters["p50_ms"] = ms[ms.size() / 2];
    state.counters["p99_ms"] = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
    state.counters["max_ms"] = ms.back();
  }
  state.counters["valid"] = frames ? static_cast<double>(valid) / static_cast<double>(frames) : 0;
  state.counters["updates"] = frames ? static_cast<double>(updates) / static_cast<double>(frames) : 0;
}
BENCHMARK(BM_FrameToCommand)->UseManualTime()->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
