#include "cli.hpp"
#include "seamtrack/runtime/check_config.hpp"

#include <iostream>
#include <memory>

namespace seamtrack::cli {

Run add_check_config(CLI::App& app) {
  auto* sub = app.add_subcommand("check-config", "Validate a cell config (same as seamtrackd --check-config)");
  auto path = std::make_shared<std::string>();
  sub->add_option("FILE", *path, "Cell config file")->required();
  return [path] { return check_config(*path, std::cout, std::cerr); };
}

}  // namespace seamtrack::cli
