// seamtrack: the engineer's command-line tool for a seamtrack welding cell.
#include "cli/cli.hpp"
#include "seamtrack/version.hpp"

#include <cstring>
#include <iostream>
#include <vector>

int main(int argc, char** argv) {
  CLI::App app{"seamtrack: the engineer's tool for a seamtrack welding cell", "seamtrack"};
  app.set_version_flag("--version", std::string("seamtrack ") + seamtrack::kVersion);
  app.require_subcommand(1);

  struct Command {
    CLI::App* sub;
    seamtrack::cli::Run run;
  };
  std::vector<Command> commands;
  auto add = [&](seamtrack::cli::Run run) { commands.push_back({app.get_subcommands({}).back(), std::move(run)}); };
  add(seamtrack::cli::add_check_config(app));
  add(seamtrack::cli::add_triangulate(app));
  add(seamtrack::cli::add_render(app));
  add(seamtrack::cli::add_extract(app));
  add(seamtrack::cli::add_sim(app));
  add(seamtrack::cli::add_calib(app));
  add(seamtrack::cli::add_ctl(app));
  add(seamtrack::cli::add_grab(app));
  add(seamtrack::cli::add_reconstruct(app));
  add(seamtrack::cli::add_scan_sim(app));
  add(seamtrack::cli::add_locate(app));
  add(seamtrack::cli::add_cloud(app));
  add(seamtrack::cli::add_teach(app));
  auto* version = app.add_subcommand("version", "Print the version");

  // CLI11 answers --help before it looks at the subcommand, so `seamtrack nosuch --help`
  // would print the main help and succeed: name the unknown command instead.
  if (argc > 1 && argv[1][0] != '-') {
    bool known = false;
    std::string names;
    for (const CLI::App* s : app.get_subcommands({})) {
      known = known || s->get_name() == argv[1];
      names += (names.empty() ? "" : ", ") + s->get_name();
    }
    if (!known) {
      std::cerr << "seamtrack: unknown command '" << argv[1] << "' (expected one of: " << names << ")\n";
      return seamtrack::cli::kBadInput;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : seamtrack::cli::kBadInput;
  }
  if (*version) {
    std::cout << "seamtrack " << seamtrack::kVersion << '\n';
    return 0;
  }
  for (const Command& c : commands) {
    if (*c.sub) return c.run();
  }
  return seamtrack::cli::kBadInput;
}
