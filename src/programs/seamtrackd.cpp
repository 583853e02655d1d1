// seamtrackd: the seam-tracking daemon of one welding cell.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/runtime/check_config.hpp"
#include "seamtrack/runtime/logging.hpp"
#include "seamtrack/version.hpp"

#include <CLI/CLI.hpp>

#include <iostream>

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
  // The tracking pipeline, the HAL backends and the supervisor are not built yet: say so and
  // stop rather than pretend to run a cell.
  spdlog::error("running a cell is not implemented in this version (only --check-config is); exiting");
  seamtrack::logging::shutdown();
  return 1;
}
