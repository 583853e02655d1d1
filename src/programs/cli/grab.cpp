// seamtrack grab: saves N frames from the cell's configured camera as PNG, with their
// sequence numbers and time stamps (frames.csv) — the first thing to run on site.
#include "cli.hpp"
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/hal/camera.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/factory.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

namespace seamtrack::cli {
namespace {

struct Args {
  std::string config, out, scenario;
  int frames = 10;
  int max_failures = 10;
};

/// The wall clock (CLOCK_MONOTONIC) counted from the start of the grab, as the daemon counts
/// from the start of its job: the simulated cell's scripted times are from there.
class GrabClock final : public hal::Clock {
 public:
  GrabClock() : t0_(wall_.now_s()) {}
  double now_s() const noexcept override { return wall_.now_s() - t0_; }
  void sleep_until(double t_s) noexcept override { wall_.sleep_until(t_s + t0_); }

 private:
  hal::WallClock wall_;
  double t0_;
};

int run(const Args& a) {
  const auto loaded = config::load_cell_config(a.config);
  if (!loaded.ok()) {
    for (const auto& e : loaded.errors) std::cerr << e.to_string() << '\n';
    return loaded.unreadable ? kFailed : kBadInput;
  }
  config::CellConfig cell = *loaded.config;
  if (!a.scenario.empty()) {
    if (cell.camera.backend != config::CameraBackend::sim) {
      std::cerr << "seamtrack grab: --scenario is for the simulated cell only (camera.backend is '"
                << config::to_string(cell.camera.backend) << "')\n";
      return kBadInput;
    }
    if (!cell.camera.sim) cell.camera.sim = config::SimCameraConfig{};
    cell.camera.sim->scenario = std::filesystem::absolute(a.scenario).lexically_normal().string();
  }
  if (a.frames < 1) {
    std::cerr << "seamtrack grab: --frames must be at least 1\n";
    return kBadInput;
  }
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) {
    std::cerr << "seamtrack grab: --out " << a.out << ": " << ec.message() << '\n';
    return kFailed;
  }
  const std::filesystem::path dir(a.out);
  std::ofstream csv(dir / "frames.csv");
  if (!csv) {
    std::cerr << "seamtrack grab: cannot write " << (dir / "frames.csv").string() << '\n';
    return kFailed;
  }

  // The camera, opened and started as the daemon's job does. The simulated camera rides on the
  // simulated cell, whose robot must be connected (it stands still here); a real camera is
  // created alone (no robot or welder is touched).
  GrabClock clock;
  std::string err;
  hal::Backends sim;
  std::unique_ptr<hal::Camera> real;
  hal::Camera* cam = nullptr;
  if (cell.camera.backend == config::CameraBackend::sim) {
    sim = hal::create_backends(cell, clock, err);
    cam = sim.camera;
  } else {
    real = hal::create_camera(cell, clock, err);
    cam = real.get();
  }
  if (cam == nullptr) {
    std::cerr << "seamtrack grab: " << err << '\n';
    return kFailed;
  }
  if (const hal::StartupStatus s = cam->open(hal::camera_settings(cell.camera)); !s) {
    std::cerr << "seamtrack grab: camera does not open: " << s.message << '\n';
    return kFailed;
  }
  if (sim.robot) {
    if (const hal::StartupStatus s = sim.robot->connect(); !s) {
      std::cerr << "seamtrack grab: simulated robot: " << s.message << '\n';
      return kFailed;
    }
  }
  if (const hal::StartupStatus s = cam->start(); !s) {
    std::cerr << "seamtrack grab: camera does not start: " << s.message << '\n';
    return kFailed;
  }

  const int w = cam->width(), h = cam->height();
  hal::Image8 img(w, h);
  const cv::Mat mat(h, w, CV_8UC1, img.data(), static_cast<std::size_t>(img.stride));
  const int digits = std::max(4, static_cast<int>(std::to_string(a.frames - 1).size()));
  csv << "file,sequence,t_s,status\n";
  int saved = 0, timeouts = 0, errors = 0, in_a_row = 0;
  std::string last_timeout, last_error;
  std::uint64_t first_seq = 0, last_seq = 0;
  double first_t = 0, last_t = 0;
  bool disconnected = false;
  while (saved < a.frames && in_a_row < a.max_failures) {
    hal::FrameMeta m;
    const hal::CameraStatus st = cam->grab(clock.now_s() + cell.camera.frame_timeout_s, img, m);
    if (st == hal::CameraStatus::ok) {
      const std::string name = fmt::format("frame-{:0{}}.png", saved, digits);
      if (!cv::imwrite((dir / name).string(), mat)) {
        std::cerr << "seamtrack grab: cannot write " << (dir / name).string() << '\n';
        cam->stop();
        return kFailed;
      }
      csv << name << ',' << m.sequence << ',' << fmt::format("{:.6f}", m.t_s) << ",ok\n";
      if (saved == 0) {
        first_seq = m.sequence;
        first_t = m.t_s;
      }
      last_seq = m.sequence;
      last_t = m.t_s;
      ++saved;
      in_a_row = 0;
      continue;
    }
    ++in_a_row;
    csv << ',' << m.sequence << ',' << fmt::format("{:.6f}", clock.now_s()) << ',' << hal::to_string(st) << '\n';
    if (st == hal::CameraStatus::timeout) {
      ++timeouts;
      last_timeout = cam->last_error();
    } else {
      ++errors;
      last_error = cam->last_error();
      if (st == hal::CameraStatus::disconnected || st == hal::CameraStatus::not_streaming) {
        disconnected = true;
        break;
      }
    }
  }
  cam->stop();
  csv.close();

  std::cout << "saved " << saved << " of " << a.frames << " frames (" << w << "x" << h << ", camera "
            << config::to_string(cell.camera.backend) << ") to " << a.out << " (frames.csv)";
  if (saved >= 2 && last_t > first_t)
    std::cout << fmt::format("; sequence {} … {}, {:.1f} frames/s", first_seq, last_seq,
                             static_cast<double>(saved - 1) / (last_t - first_t));
  std::cout << '\n';
  if (timeouts > 0)
    std::cerr << "seamtrack grab: " << timeouts << " timeout(s) of camera.frame_timeout_ms = "
              << fmt::format("{:g}", cell.camera.frame_timeout_s * 1e3) << " ms (last: " << last_timeout << ")\n";
  if (errors > 0) std::cerr << "seamtrack grab: " << errors << " bad frame(s) (last: " << last_error << ")\n";
  if (disconnected) {
    std::cerr << "seamtrack grab: stopped: the camera is gone\n";
    return kFailed;
  }
  if (saved < a.frames) {
    std::cerr << "seamtrack grab: gave up after " << a.max_failures << " failed grabs in a row\n";
    return kFailed;
  }
  return kOk;
}

}  // namespace

Run add_grab(CLI::App& app) {
  auto* sub = app.add_subcommand("grab", "Save frames from the cell's camera as PNG, with their time stamps (frames.csv)");
  auto a = std::make_shared<Args>();
  sub->add_option("--config", a->config, "Cell config file")->required();
  sub->add_option("--frames", a->frames, "Number of frames to save")->capture_default_str();
  sub->add_option("--out", a->out, "Output folder (created)")->required();
  sub->add_option("--scenario", a->scenario,
                  "Simulated cell only: the scenario to run instead of camera.sim.scenario");
  sub->add_option("--max-failures", a->max_failures, "Give up after this many failed grabs in a row")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  return [a] { return run(*a); };
}

}  // namespace seamtrack::cli
