#pragma once
// Shared by the subcommands that run the simulated cell (render, sim).
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/simrun/sim_run.hpp"
#include "seamtrack/sim/renderer.hpp"
#include "seamtrack/sim/scenario.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <optional>
#include <string>

namespace seamtrack::cli {

/// Loads a cell config and a scenario, printing every error to stderr. On failure returns
/// nullopt and sets exit_code (1 unreadable, 2 invalid).
struct SimInputs {
  config::CellConfig cell;
  sim::Scenario scenario;
};
std::optional<SimInputs> load_sim_inputs(const std::string& config_path, const std::string& scenario_path,
                                         int& exit_code);

/// `seamtrack sim --job`: a multi-weld job from an unknown placement (sim_job.cpp).
struct SimJobArgs {
  std::string config, job;
  std::uint64_t seed = 1;          // the placement, the cloud and the images
  double max_variation_mm = 4;     // every non-reference part displaced by up to this
  int max_welds = 0;               // the first N welds of the job (0: all)
  bool json = false;
};
int run_sim_job(const SimJobArgs& args);

/// The ground-truth line of one frame (the `seamtrack render` truth.jsonl contract, without
/// the frame number, file name and time, which the caller adds).
nlohmann::json truth_json(const sim::FrameTruth& t);

/// `"weld"` of `seamtrack sim --json` and of each weld of `sim --job --json`: where the arc
/// burned along the true seam ({start_gap_mm, end_gap_mm, welded_mm}; null: it never burned).
nlohmann::ordered_json weld_json(const std::optional<simrun::SimReport::Weld>& w);
/// The same as a sentence: "weld: 305.8 mm welded; the arc went on 0.58 mm after the seam's
/// start and off 1.35 mm before its end" (empty when the arc never burned).
std::string weld_text(const std::optional<simrun::SimReport::Weld>& w);

}  // namespace seamtrack::cli
