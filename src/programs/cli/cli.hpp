#pragma once
// The subcommands of `seamtrack`. Each registers its options on the app and returns the
// function that runs it once the command line has been parsed.
#include <CLI/CLI.hpp>

#include <functional>
#include <string>

namespace seamtrack::cli {

using Run = std::function<int()>;

/// Exit codes shared by the subcommands (kNoDaemon: `ctl` found no daemon to talk to).
enum Exit : int { kOk = 0, kFailed = 1, kBadInput = 2, kFault = 3, kNoDaemon = 4 };

Run add_check_config(CLI::App& app);
Run add_triangulate(CLI::App& app);
Run add_render(CLI::App& app);
Run add_extract(CLI::App& app);
Run add_sim(CLI::App& app);
Run add_calib(CLI::App& app);
Run add_ctl(CLI::App& app);
Run add_grab(CLI::App& app);
Run add_reconstruct(CLI::App& app);
Run add_scan_sim(CLI::App& app);
Run add_locate(CLI::App& app);
Run add_cloud(CLI::App& app);
Run add_teach(CLI::App& app);

}  // namespace seamtrack::cli
