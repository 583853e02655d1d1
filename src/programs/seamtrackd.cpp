// seamtrackd: the seam-tracking daemon of one welding cell.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/runtime/check_config.hpp"
#include "seamtrack/runtime/daemon.hpp"
#include "seamtrack/runtime/logging.hpp"
#include "seamtrack/version.hpp"

#include <CLI/CLI.hpp>

#include <atomic>
#include <csignal>
#include <iostream>

namespace {

std::atomic<bool> g_stop{false}, g_reload{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler stores to it");

extern "C" void on_signal(int) { g_stop.store(true, std::memory_order_release); }
extern "C" void on_hangup(int) { g_reload.store(true, std::memory_order_release); }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"seamtrackd: real-time laser seam tracking for robotic arc welding (one cell per config file)",
               "seamtrackd"};
  app.set_version_flag("--version", std::string("seamtrackd ") + seamtrack::kVersion);
  std::string config_path, check_path, log_level;
  app.add_option("--config,-c", config_path, "Cell config file (YAML) to run")->type_name("FILE");
  app.add_option("--check-config", check_path,
                 "Validate a cell config and exit: 0 valid (one-line summary), 2 invalid (all errors), "
                 "1 unreadable")
      ->type_name("FILE");
  app.add_option("--log-level", log_level, "Override logging.level: trace|debug|info|warn|error|critical|off");
  seamtrack::runtime::DaemonOptions run;
  app.add_option("--scenario", run.scenario,
                 "Simulated cell only: the scenario to run instead of camera.sim.scenario")
      ->type_name("FILE");
  app.add_option("--run-for-s", run.max_run_s, "Stop after this many seconds (0: until SIGTERM / SIGINT)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_flag("--start", run.start, "Start the job at once (as `seamtrack ctl start`); else wait IDLE for it");
  app.add_flag("--once", run.once,
               "Exit when the first job ends: 0 the seam finished or a stop was asked, 3 a fault");
  CLI11_PARSE(app, argc, argv);

  if (!check_path.empty()) return seamtrack::check_config(check_path, std::cout, std::cerr);
  if (config_path.empty()) {
    std::cerr << "seamtrackd: --config FILE is required (or --check-config FILE); see --help\n";
    return 2;
  }

  const auto loaded = seamtrack::config::load_cell_config(config_path);
  if (!loaded.ok()) {
    for (const auto& e : loaded.errors) std::cerr << e.to_string() << '\n';
    return loaded.unreadable ? 1 : 2;
  }
  const seamtrack::config::CellConfig& cfg = *loaded.config;

  seamtrack::logging::Settings ls = seamtrack::logging::settings_from(cfg.logging);
  if (!log_level.empty()) {
    const auto lvl = seamtrack::logging::parse_level(log_level);
    if (!lvl) {
      std::cerr << "seamtrackd: --log-level: unknown level '" << log_level
                << "' (expected trace, debug, info, warn, error, critical or off)\n";
      return 2;
    }
    ls.level = *lvl;
  }
  try {
    seamtrack::logging::init("seamtrackd", ls);
  } catch (const std::exception& e) {
    std::cerr << "seamtrackd: " << e.what() << '\n';
    return 1;
  }
  spdlog::info("seamtrackd {} starting: {}", seamtrack::kVersion, seamtrack::config::summary(cfg));
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  struct sigaction hup {};
  hup.sa_handler = on_hangup;
  sigemptyset(&hup.sa_mask);
  sigaction(SIGHUP, &hup, nullptr);
  run.config_path = config_path;
  const int rc = seamtrack::runtime::run_daemon(cfg, run, g_stop, g_reload);
  seamtrack::logging::shutdown();
  return rc;
}
