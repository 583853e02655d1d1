// seamtrack triangulate: pixel -> camera frame -> base frame with the cell's calibration.
#include "cli.hpp"
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/core/sensor_model.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <iostream>
#include <memory>
#include <numbers>
#include <vector>

namespace seamtrack::cli {
namespace {

struct Args {
  std::string config;
  std::vector<double> pixel, pose;
};

int run(const Args& a) {
  for (double v : a.pixel) {
    if (!std::isfinite(v)) {
      std::cerr << "seamtrack triangulate: --pixel: not a finite number\n";
      return kBadInput;
    }
  }
  for (double v : a.pose) {
    if (!std::isfinite(v)) {
      std::cerr << "seamtrack triangulate: --pose: not a finite number\n";
      return kBadInput;
    }
  }
  const auto loaded = config::load_cell_config(a.config);
  if (!loaded.ok()) {
    for (const auto& e : loaded.errors) std::cerr << e.to_string() << '\n';
    return loaded.unreadable ? kFailed : kBadInput;
  }
  const SensorModel sensor = loaded.config->calibration.sensor_model();
  const Vec2 uv(a.pixel[0], a.pixel[1]);
  nlohmann::json j;
  j["pixel"] = {uv.x(), uv.y()};
  const Triangulated tc = sensor.pixel_to_camera(uv);
  j["ok"] = tc.ok();
  if (!tc.ok()) {
    j["reason"] = to_string(tc.status);
    std::cout << j.dump() << '\n';
    return kFault;
  }
  j["camera_mm"] = {tc.p.x(), tc.p.y(), tc.p.z()};
  if (!a.pose.empty()) {
    constexpr double k = std::numbers::pi / 180.0;
    const Transform base_T_tool =
        transform_from_xyzrpy({a.pose[0], a.pose[1], a.pose[2], a.pose[3] * k, a.pose[4] * k, a.pose[5] * k});
    const Vec3 pb = sensor.camera_to_base(tc.p, base_T_tool);
    j["base_mm"] = {pb.x(), pb.y(), pb.z()};
  }
  std::cout << j.dump() << '\n';
  return kOk;
}

}  // namespace

Run add_triangulate(CLI::App& app) {
  auto* sub = app.add_subcommand("triangulate",
                                 "Pixel -> 3D point on the laser plane (camera frame, and base frame with --pose)");
  auto a = std::make_shared<Args>();
  sub->add_option("--config,-c", a->config, "Cell config file")->required()->type_name("FILE");
  sub->add_option("--pixel", a->pixel, "Pixel U V")->required()->expected(2)->type_name("U V");
  sub->add_option("--pose", a->pose, "Robot tool pose X Y Z (mm) RX RY RZ (deg), R = Rz*Ry*Rx")
      ->expected(6)
      ->type_name("X Y Z RX RY RZ");
  return [a] { return run(*a); };
}

}  // namespace seamtrack::cli
