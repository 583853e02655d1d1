// seamtrack render: moves the sensor along the true seam of a scenario and writes the
// simulated camera's frames as PNG, with one ground-truth JSON line per frame.
#include "cli.hpp"
#include "sim_common.hpp"
#include "seamtrack/sim/sim_cell.hpp"

#include <opencv2/imgcodecs.hpp>

#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

namespace seamtrack::cli {
namespace {

struct Args {
  std::string config, scenario, out;
  int frames = 30;
};

int run(const Args& a) {
  int code = 0;
  auto in = load_sim_inputs(a.config, a.scenario, code);
  if (!in) return code;
  hal::ManualClock clock(0);
  std::string err;
  auto cell = sim::SimCell::create(in->cell, in->scenario, clock, err);
  if (!cell) {
    std::cerr << a.scenario << ": " << err << '\n';
    return kBadInput;
  }
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) {
    std::cerr << "seamtrack render: --out " << a.out << ": " << ec.message() << '\n';
    return kFailed;
  }
  const std::filesystem::path dir(a.out);
  std::ofstream truth_file(dir / "truth.jsonl");
  if (!truth_file) {
    std::cerr << "seamtrack render: cannot write " << (dir / "truth.jsonl").string() << '\n';
    return kFailed;
  }
  const config::CellConfig& c = in->cell;
  const double fps = c.camera.frame_rate_hz;
  const double speed = c.tracking.travel_speed_mm_s;
  const int digits = std::max(4, static_cast<int>(std::to_string(std::max(0, a.frames - 1)).size()));
  hal::Image8 img(c.camera.width_px, c.camera.height_px);
  sim::FrameTruth truth;
  for (int k = 0; k < a.frames; ++k) {
    const double t = k / fps;
    const double s = in->scenario.robot.start_s_mm.value_or(0.0) + speed * t;
    Transform pose = cell->tool_pose_on_seam(s);
    pose.translation() += in->scenario.robot.start_offset_mm;
    cell->render_at(pose, static_cast<std::uint64_t>(k), s + c.tracking.look_ahead_mm, img, truth);
    const std::string name = fmt::format("frame-{:0{}}.png", k, digits);
    const cv::Mat m(img.height, img.width, CV_8UC1, img.data(), static_cast<std::size_t>(img.stride));
    if (!cv::imwrite((dir / name).string(), m)) {
      std::cerr << "seamtrack render: cannot write " << (dir / name).string() << '\n';
      return kFailed;
    }
    nlohmann::json j;
    j["frame"] = k;
    j["file"] = name;
    j["t_s"] = t;
    j.update(truth_json(truth));
    const XyzRxRyRz xp = xyzrpy_from_transform(pose);
    constexpr double kDeg = 180.0 / 3.14159265358979323846;
    j["tool_pose"] = {{"xyz_mm", {xp.x_mm, xp.y_mm, xp.z_mm}},
                      {"rpy_deg", {xp.rx_rad * kDeg, xp.ry_rad * kDeg, xp.rz_rad * kDeg}}};
    truth_file << j.dump() << '\n';
  }
  truth_file.flush();
  if (!truth_file) {
    std::cerr << "seamtrack render: writing truth.jsonl failed\n";
    return kFailed;
  }
  std::cout << "rendered " << a.frames << " frames of " << a.scenario << " to " << a.out << " (truth.jsonl)\n";
  return kOk;
}

}  // namespace

Run add_render(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "render", "Render the simulated camera's frames along a scenario's seam, with ground truth (truth.jsonl)");
  auto a = std::make_shared<Args>();
  sub->add_option("--config,-c", a->config, "Cell config file")->required()->type_name("CELL");
  sub->add_option("--scenario,-s", a->scenario, "Scenario file")->required()->type_name("FILE");
  sub->add_option("--out,-o", a->out, "Output folder (created)")->required()->type_name("DIR");
  sub->add_option("--frames,-n", a->frames, "Number of frames")->check(CLI::Range(1, 100000))->capture_default_str();
  return [a] { return run(*a); };
}

}  // namespace seamtrack::cli
