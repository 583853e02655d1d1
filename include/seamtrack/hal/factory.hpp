#pragma once
// Creates the cell's HAL backends by the names in its config (camera.backend,
// robot.backend, welder.backend). Start-up only: may allocate and fails with a message.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/hal/camera.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/robot.hpp"
#include "seamtrack/hal/welder.hpp"

#include <functional>
#include <memory>
#include <string>

namespace seamtrack::hal {

/// The three devices of a cell. The pointers stay valid as long as this object lives
/// (`owner` keeps whatever they belong to, e.g. the simulated cell).
struct Backends {
  Camera* camera = nullptr;
  Robot* robot = nullptr;
  Welder* welder = nullptr;
  std::shared_ptr<void> owner;
  /// The simulated cell's scripted thread stalls (PipelineConfig::stall_until: a thread's
  /// index and the time, the time it stalls until); empty for real devices.
  std::function<double(int, double)> stall_hook;
  /// A seam the cell knows without being taught: the simulated cell's workpiece, as a welder
  /// would teach it. Its start (the true one moved by the scenario's robot.start_offset_mm,
  /// the teaching error) and the seam's frame there (X along the seam, Z into the work).
  /// Empty for real devices: their seam is taught (seamtrackd --weld) or localised (--job).
  /// (Not an optional: GCC 12 takes a moved empty optional of Eigen members for uninitialised.)
  struct KnownSeam {
    bool known = false;
    Vec3 start_mm = Vec3::Zero();
    Mat3 frame = Mat3::Identity();
  };
  KnownSeam seam;
  explicit operator bool() const { return camera && robot && welder; }
};

/// The camera settings the cell config asks for.
CameraSettings camera_settings(const config::CameraConfig& c);

/// Creates the backends. On failure returns empty Backends and sets `error` to a message
/// naming the backend and what is wrong (an unbuilt backend, a sim camera without a sim
/// robot, a scenario that does not load, ...).
Backends create_backends(const config::CellConfig& cell, Clock& clock, std::string& error);

/// What can be checked of the backends before any is created (start-up, config reload): a
/// simulated cell's scenario must load and weld the joint the cell is set up for
/// (joint.type). False with `error` naming what is wrong; true for real devices.
bool check_backends(const config::CellConfig& cell, std::string& error);

/// Only the camera of a cell of real devices (camera.backend aravis or v4l2), without its
/// robot and welder: for `seamtrack grab`. A sim camera rides on its simulated cell: use
/// create_backends() for it (this returns nullptr with a message saying so).
std::unique_ptr<Camera> create_camera(const config::CellConfig& cell, Clock& clock, std::string& error);

}  // namespace seamtrack::hal
