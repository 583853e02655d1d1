#include "seamtrack/runtime/daemon.hpp"

#include "seamtrack/hal/factory.hpp"
#include "seamtrack/runtime/extraction.hpp"
#include "seamtrack/runtime/pipeline.hpp"
#include "seamtrack/sim/scenario.hpp"

#include <spdlog/spdlog.h>

#ifdef SEAMTRACK_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

#include <chrono>
#include <exception>
#include <memory>
#include <thread>

namespace seamtrack::runtime {
namespace {

void notify(const char* state) {
#ifdef SEAMTRACK_HAVE_SYSTEMD
  sd_notify(0, state);  // no-op outside systemd (NOTIFY_SOCKET unset)
#else
  (void)state;
#endif
}

/// The wall clock counted from the start of the run: the simulated cell's scenario times
/// (scripted faults at_s) are from the start, as in `seamtrack sim`.
class RunClock final : public hal::Clock {
 public:
  RunClock() : t0_(wall_.now_s()) {}
  double now_s() const noexcept override { return wall_.now_s() - t0_; }
  void sleep_until(double t_s) noexcept override { wall_.sleep_until(t_s + t0_); }

 private:
  hal::WallClock wall_;
  double t0_;
};

}  // namespace

int run_cell(const config::CellConfig& cell_in, const DaemonOptions& opt, const std::atomic<bool>& stop) {
  config::CellConfig cell = cell_in;
  if (!opt.scenario.empty()) {
    if (cell.camera.backend != config::CameraBackend::sim) {
      spdlog::error("--scenario is for the simulated cell only (camera.backend is '{}')",
                    config::to_string(cell.camera.backend));
      return kDaemonStartFailed;
    }
    if (!cell.camera.sim) cell.camera.sim = config::SimCameraConfig{};
    cell.camera.sim->scenario = opt.scenario;
  }
  // The simulated workpiece must be the joint the cell is set up for.
  if (cell.camera.backend == config::CameraBackend::sim && cell.camera.sim && !cell.camera.sim->scenario.empty()) {
    const sim::ScenarioLoad sl = sim::load_scenario(cell.camera.sim->scenario);
    if (sl.ok() && sl.scenario->workpiece.joint != cell.joint.type) {
      spdlog::error("joint.type is '{}' but the scenario {} welds a '{}' joint", config::to_string(cell.joint.type),
                    cell.camera.sim->scenario, config::to_string(sl.scenario->workpiece.joint));
      return kDaemonStartFailed;
    }
  }
  RunClock clock;
  std::string err;
  hal::Backends dev = hal::create_backends(cell, clock, err);
  if (!dev) {
    spdlog::error("{}", err);
    return kDaemonStartFailed;
  }
  if (const hal::StartupStatus s = dev.camera->open(hal::camera_settings(cell.camera)); !s) {
    spdlog::error("camera: {}", s.message);
    return kDaemonStartFailed;
  }
  if (const hal::StartupStatus s = dev.robot->connect(); !s) {
    spdlog::error("robot: {}", s.message);
    return kDaemonStartFailed;
  }
  if (const hal::StartupStatus s = dev.camera->start(); !s) {
    spdlog::error("camera: {}", s.message);
    return kDaemonStartFailed;
  }
  std::unique_ptr<Pipeline> pipeline;
  try {
    pipeline = std::make_unique<Pipeline>(PipelineConfig::from_cell(cell), clock, *dev.camera, *dev.robot);
  } catch (const std::exception& e) {
    dev.camera->stop();
    spdlog::error("pipeline: {}", e.what());
    return kDaemonStartFailed;
  }
  FreeThreads binder;
  pipeline->start(binder);
  notify("READY=1");
  spdlog::info("tracking a {} joint at {} mm/s (camera {}, robot {})", config::to_string(cell.joint.type),
               cell.tracking.travel_speed_mm_s, config::to_string(cell.camera.backend),
               config::to_string(cell.robot.backend));
  const double t0 = clock.now_s();
  PipelineState last = pipeline->state();
  double next_report = t0 + 5;
  while (!stop.load(std::memory_order_acquire) && !pipeline->done() &&
         (opt.max_run_s <= 0 || clock.now_s() - t0 < opt.max_run_s)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const PipelineState s = pipeline->state();
    if (s != last) {
      spdlog::info("state {} -> {}", to_string(last), to_string(s));
      last = s;
    }
    if (clock.now_s() >= next_report) {
      const PipelineMetrics m = pipeline->metrics();
      spdlog::info("{:.0f} s: {} frames ({} valid), {} outliers rejected, {} queue drops", clock.now_s() - t0,
                   m.frames, m.frames_valid, m.outliers_rejected, m.queue_drops());
      next_report += 5;
    }
  }
  const bool asked = stop.load(std::memory_order_acquire);
  notify("STOPPING=1");
  pipeline->stop();
  dev.robot->stop(clock.now_s());
  dev.camera->stop();
  const PipelineMetrics m = pipeline->metrics();
  const PipelineState st = pipeline->state();
  spdlog::info("{} after {:.1f} s: {} frames ({} valid), {} outliers rejected, {} queue drops, {} commands",
               asked && st != PipelineState::fault && st != PipelineState::finished ? "stopped" : to_string(st),
               clock.now_s() - t0, m.frames, m.frames_valid, m.outliers_rejected, m.queue_drops(), m.commands);
  if (st == PipelineState::fault) {
    spdlog::error("fault: {}", to_string(pipeline->fault()));
    return kDaemonFault;
  }
  return kDaemonFinished;
}

}  // namespace seamtrack::runtime
