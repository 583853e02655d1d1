// seamtrack ctl: one command to a running seamtrackd over its control socket (docs/control.md);
// prints the daemon's one-line JSON reply.
#include "cli.hpp"
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/runtime/control_socket.hpp"

#include <nlohmann/json.hpp>

#include <iostream>
#include <memory>

namespace seamtrack::cli {
namespace {

struct Args {
  std::string config, socket, command;
  double timeout_s = 2.0;
};

int run(const Args& a) {
  std::string path = a.socket;
  if (!a.config.empty()) {
    // Config errors as the other subcommands report them: every error, 1 unreadable, 2 invalid.
    const config::LoadResult loaded = config::load_cell_config(a.config);
    if (!loaded.ok()) {
      for (const auto& e : loaded.errors) std::cerr << e.to_string() << '\n';
      return loaded.unreadable ? kFailed : kBadInput;
    }
    path = loaded.config->control.socket_path;
  }

  const runtime::ControlReply reply = runtime::control_request(path, a.command, a.timeout_s);
  if (!reply.ok) {
    std::cerr << "seamtrack ctl: " << reply.error << '\n';
    return kNoDaemon;
  }
  const nlohmann::json j = nlohmann::json::parse(reply.json, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    std::cerr << "seamtrack ctl: the reply from " << path << " is not a JSON object: '" << reply.json << "'\n";
    return kFailed;
  }
  const auto ok = j.find("ok");
  if (ok == j.end() || !ok->is_boolean()) {
    std::cerr << "seamtrack ctl: the reply from " << path << " has no boolean \"ok\": '" << reply.json << "'\n";
    return kFailed;
  }
  std::cout << reply.json << std::endl;
  if (ok->get<bool>()) return kOk;
  const auto error = j.find("error");
  std::cerr << "seamtrack ctl: "
            << (error != j.end() && error->is_string() ? error->get<std::string>()
                                                        : "the daemon refused '" + a.command + "' (no error given)")
            << '\n';
  return kFailed;
}

}  // namespace

Run add_ctl(CLI::App& app) {
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("ctl", "Send a command to the running seamtrackd over its control socket");
  sub->footer(
      "Prints the daemon's JSON reply as one line. Exit codes: 0 the reply says \"ok\": true; 1 it says\n"
      "\"ok\": false (its error on stderr), or the reply is not JSON, or the config cannot be read;\n"
      "2 bad usage or an invalid config; 4 no daemon reachable. See docs/control.md.\n");
  // Exactly one way to find the socket.
  auto* where = sub->add_option_group("socket", "Where the daemon listens (exactly one)");
  where->add_option("--config,-c", args->config, "Cell config (YAML): use its control.socket_path")->type_name("CELL.yaml");
  where->add_option("--socket,-s", args->socket, "The control socket itself")->type_name("PATH");
  where->require_option(1);
  sub->add_option("--timeout-s", args->timeout_s, "Give up when no reply arrived within this time (s)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("COMMAND", args->command, "status | start | stop | reset")
      ->required()
      ->check(CLI::IsMember({"status", "start", "stop", "reset"}));
  return [args] { return run(*args); };
}

}  // namespace seamtrack::cli
