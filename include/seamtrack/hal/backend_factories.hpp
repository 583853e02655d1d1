#pragma once
// The factory of each real HAL backend. Each is defined by its folder hal/<name>/ when that
// backend is built; create_backends() (factory.hpp) calls it only then
// (SEAMTRACK_HAVE_<NAME> is defined to 1 for the runtime library when hal/<name>/ built
// the target seamtrack_hal_<name>).
//
// Start-up only: may allocate and take time. A factory only constructs (validating what it
// can without the device); open()/connect() talk to the device. On failure it returns
// nullptr and sets `error` to a message naming the backend and what is wrong.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/hal/camera.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/robot.hpp"
#include "seamtrack/hal/welder.hpp"

#include <memory>
#include <string>

namespace seamtrack::hal {

// Cameras.
std::unique_ptr<Camera> make_aravis_camera(const config::CellConfig& cell, Clock& clock, std::string& error);
std::unique_ptr<Camera> make_v4l2_camera(const config::CellConfig& cell, Clock& clock, std::string& error);
// Robots.
std::unique_ptr<Robot> make_tcp_robot(const config::CellConfig& cell, Clock& clock, std::string& error);
std::unique_ptr<Robot> make_modbus_robot(const config::CellConfig& cell, Clock& clock, std::string& error);
// Welders.
std::unique_ptr<Welder> make_modbus_welder(const config::CellConfig& cell, Clock& clock, std::string& error);
std::unique_ptr<Welder> make_socketcan_welder(const config::CellConfig& cell, Clock& clock, std::string& error);
/// The arc on a digital output of the robot controller: `robot` must offer digital_io()
/// (hal/common/robot_io_welder.cpp; always built).
std::unique_ptr<Welder> make_robot_io_welder(const config::CellConfig& cell, Robot& robot, Clock& clock,
                                             std::string& error);

}  // namespace seamtrack::hal
