#include "seamtrack/hal/factory.hpp"

#include "seamtrack/sim/sim_cell.hpp"

namespace seamtrack::hal {

CameraSettings camera_settings(const config::CameraConfig& c) {
  CameraSettings s;
  s.roi_x_px = c.roi.x_px;
  s.roi_y_px = c.roi.y_px;
  s.roi_width_px = c.roi.width_px;
  s.roi_height_px = c.roi.height_px;
  s.exposure_s = c.exposure_s;
  s.gain_db = c.gain_db;
  s.frame_rate_hz = c.frame_rate_hz;
  s.hardware_trigger = c.trigger == config::TriggerMode::hardware;
  return s;
}

namespace {

std::string not_built(const char* what, const char* name) {
  return std::string(what) + ".backend '" + name + "' is not built in this version of seamtrack (see the HAL " +
         "backends in the configure summary, and docs/hardware.md)";
}

Backends create_sim(const config::CellConfig& cell, Clock& clock, std::string& error) {
  if (cell.robot.backend != config::RobotBackend::sim) {
    error = "camera.backend 'sim' needs robot.backend 'sim': the simulated camera rides on the simulated robot";
    return {};
  }
  if (cell.welder.backend != config::WelderBackend::sim) {
    error = not_built("welder", config::to_string(cell.welder.backend)) + " (with a simulated cell use 'sim')";
    return {};
  }
  const std::string scenario_path = cell.camera.sim ? cell.camera.sim->scenario : std::string();
  if (scenario_path.empty()) {
    error = "camera.sim.scenario: the simulated cell needs a scenario file (the workpiece it welds)";
    return {};
  }
  const sim::ScenarioLoad sl = sim::load_scenario(scenario_path);
  if (!sl.ok()) {
    error = "camera.sim.scenario: " + scenario_path + " does not load:";
    for (const auto& e : sl.errors) error += "\n  " + e.to_string();
    return {};
  }
  std::shared_ptr<sim::SimCell> sc = sim::SimCell::create(cell, *sl.scenario, clock, error);
  if (!sc) {
    error = scenario_path + ": " + error;
    return {};
  }
  Backends b;
  b.camera = &sc->camera();
  b.robot = &sc->robot();
  b.welder = &sc->welder();
  b.owner = sc;
  return b;
}

}  // namespace

Backends create_backends(const config::CellConfig& cell, Clock& clock, std::string& error) {
  switch (cell.camera.backend) {
    case config::CameraBackend::sim:
      return create_sim(cell, clock, error);
    case config::CameraBackend::aravis:
    case config::CameraBackend::v4l2:
      break;
  }
  error = not_built("camera", config::to_string(cell.camera.backend));
  return {};
}

}  // namespace seamtrack::hal
