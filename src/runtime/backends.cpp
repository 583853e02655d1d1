#include "seamtrack/hal/factory.hpp"

#include "seamtrack/hal/backend_factories.hpp"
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
    error = std::string("welder.backend '") + config::to_string(cell.welder.backend) +
            "' with a simulated cell: use welder.backend 'sim' (the simulated cell has its own welder)";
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
  b.stall_hook = sc->faults().stall_hook();
  const Transform on_start = sc->tool_pose_on_seam(0);
  b.seam = Backends::KnownSeam{true, on_start.translation() + sl.scenario->robot.start_offset_mm, on_start.linear()};
  b.owner = sc;
  return b;
}

// A cell of real devices. Declaration order = construction order; the welder goes first
// when destroyed (a robot_io welder uses the robot).
struct RealCell {
  std::unique_ptr<Camera> camera;
  std::unique_ptr<Robot> robot;
  std::unique_ptr<Welder> welder;
};

std::unique_ptr<Camera> make_camera(const config::CellConfig& cell, Clock& clock, std::string& error) {
  [[maybe_unused]] auto& c = cell;
  [[maybe_unused]] auto& k = clock;
  switch (cell.camera.backend) {
    case config::CameraBackend::aravis:
#if SEAMTRACK_HAVE_ARAVIS
      return make_aravis_camera(cell, clock, error);
#else
      break;
#endif
    case config::CameraBackend::v4l2:
#if SEAMTRACK_HAVE_V4L2
      return make_v4l2_camera(cell, clock, error);
#else
      break;
#endif
    case config::CameraBackend::sim:
      error = "camera.backend 'sim' needs robot.backend 'sim' and welder.backend 'sim' (a whole simulated cell)";
      return nullptr;
  }
  error = not_built("camera", config::to_string(cell.camera.backend));
  return nullptr;
}

std::unique_ptr<Robot> make_robot(const config::CellConfig& cell, Clock& clock, std::string& error) {
  [[maybe_unused]] auto& k = clock;
  switch (cell.robot.backend) {
    case config::RobotBackend::tcp:
#if SEAMTRACK_HAVE_TCP
      return make_tcp_robot(cell, clock, error);
#else
      break;
#endif
    case config::RobotBackend::modbus:
#if SEAMTRACK_HAVE_MODBUS
      return make_modbus_robot(cell, clock, error);
#else
      break;
#endif
    case config::RobotBackend::sim:
      error = "robot.backend 'sim' is the simulated cell's robot: it needs camera.backend 'sim'";
      return nullptr;
  }
  error = not_built("robot", config::to_string(cell.robot.backend));
  return nullptr;
}

std::unique_ptr<Welder> make_welder(const config::CellConfig& cell, Robot& robot, Clock& clock, std::string& error) {
  switch (cell.welder.backend) {
    case config::WelderBackend::robot_io:
      return make_robot_io_welder(cell, robot, clock, error);
    case config::WelderBackend::modbus:
#if SEAMTRACK_HAVE_MODBUS
      return make_modbus_welder(cell, clock, error);
#else
      break;
#endif
    case config::WelderBackend::socketcan:
#if SEAMTRACK_HAVE_SOCKETCAN
      return make_socketcan_welder(cell, clock, error);
#else
      break;
#endif
    case config::WelderBackend::sim:
      error = "welder.backend 'sim' is the simulated cell's welder: it needs camera.backend 'sim'";
      return nullptr;
  }
  error = not_built("welder", config::to_string(cell.welder.backend));
  return nullptr;
}

Backends create_real(const config::CellConfig& cell, Clock& clock, std::string& error) {
  auto rc = std::make_shared<RealCell>();
  if (!(rc->camera = make_camera(cell, clock, error))) return {};
  if (!(rc->robot = make_robot(cell, clock, error))) return {};
  if (!(rc->welder = make_welder(cell, *rc->robot, clock, error))) return {};
  Backends b;
  b.camera = rc->camera.get();
  b.robot = rc->robot.get();
  b.welder = rc->welder.get();
  b.owner = rc;
  return b;
}

}  // namespace

Backends create_backends(const config::CellConfig& cell, Clock& clock, std::string& error) {
  if (cell.camera.backend == config::CameraBackend::sim) return create_sim(cell, clock, error);
  return create_real(cell, clock, error);
}

bool check_backends(const config::CellConfig& cell, std::string& error) {
  if (cell.camera.backend != config::CameraBackend::sim || !cell.camera.sim || cell.camera.sim->scenario.empty())
    return true;
  const std::string& path = cell.camera.sim->scenario;
  const sim::ScenarioLoad sl = sim::load_scenario(path);
  if (!sl.ok()) {
    error = "camera.sim.scenario: " + path + " does not load" +
            (sl.errors.empty() ? std::string() : ": " + sl.errors.front().to_string());
    return false;
  }
  if (sl.scenario->workpiece.joint != cell.joint.type) {
    error = std::string("joint.type is '") + config::to_string(cell.joint.type) + "' but the scenario " + path +
            " welds a '" + config::to_string(sl.scenario->workpiece.joint) + "' joint";
    return false;
  }
  return true;
}

std::unique_ptr<Camera> create_camera(const config::CellConfig& cell, Clock& clock, std::string& error) {
  return make_camera(cell, clock, error);
}

}  // namespace seamtrack::hal
