// Every scenario in config/scenarios/ welds its whole seam (issue 21's done-when): the arc on
// within 1 mm of the true seam's start and off within 1 mm of its end, in closed loop on the
// simulated cell (config/sim-cell.yaml). One test per file, found when the tests are listed,
// so a new scenario is checked without editing this file. A scenario with scripted faults
// ends in FAULT by design: it is checked to fault, not to weld.
#include "seamtrack/simrun/sim_run.hpp"
#include "seamtrack/sim/scenario.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

using namespace seamtrack;

namespace {

std::vector<std::string> scenario_files() {
  std::vector<std::string> names;
  const std::filesystem::path dir = std::filesystem::path(SEAMTRACK_SOURCE_DIR) / "config" / "scenarios";
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.path().extension() == ".yaml") names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

std::string test_name(const testing::TestParamInfo<std::string>& i) {
  std::string n = i.param.substr(0, i.param.size() - 5);  // without ".yaml"
  for (char& c : n)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return n;
}

class ScenarioWeld : public testing::TestWithParam<std::string> {};

}  // namespace

TEST(ScenarioWeldFiles, TheScenariosAreThere) {
  // An empty list would instantiate no test at all and pass.
  EXPECT_GE(scenario_files().size(), 10u);
}

TEST_P(ScenarioWeld, TheArcBurnsFromTheSeamsStartToItsEnd) {
  const std::string name = GetParam();
  const auto load = sim::load_scenario(std::string(SEAMTRACK_SOURCE_DIR) + "/config/scenarios/" + name);
  ASSERT_TRUE(load.ok()) << name << " does not load";
  const sim::Scenario& sc = *load.scenario;
  simrun::SimReport rep;
  std::string err;
  ASSERT_TRUE(simrun::run_sim(test::sim_cell(), sc, {}, rep, err)) << err;
  std::printf("[ figures  ] %s: %s after %.2f s; tracking error max %.3f mm; tracked %.1f of %.1f mm", name.c_str(),
              rep.state.c_str(), rep.sim_time_s, rep.tracking_error_mm.max, rep.tracked_length_mm,
              rep.seam_length_mm);
  if (rep.weld) {
    std::printf("; arc on %.2f mm after the start, off %.2f mm before the end, %.1f mm welded", rep.weld->start_gap_mm,
                rep.weld->end_gap_mm, rep.weld->welded_mm);
  }
  std::printf("\n");
  if (!sc.faults.empty()) {
    EXPECT_EQ(rep.state, "FAULT") << name << ": its scripted faults stop it";
    return;
  }
  EXPECT_EQ(rep.state, "FINISHED") << name;
  EXPECT_TRUE(rep.faults.empty()) << name;
  ASSERT_TRUE(rep.weld.has_value()) << name << ": the arc never went on";
  EXPECT_LE(std::abs(rep.weld->start_gap_mm), 1.0) << name;
  // real-sensor-look.yaml ended 1.30 mm past the end when the plates' end was taken midway
  // between the last frame that saw the joint and the first that did not.
  EXPECT_LE(std::abs(rep.weld->end_gap_mm), 1.0) << name;
  EXPECT_NEAR(rep.weld->welded_mm, rep.seam_length_mm, 2.0) << name;
  EXPECT_TRUE(rep.weld->off_seen) << name << ": the arc was still on when the run ended";
  // Each of the five threads ran and had its CPU time read when it ended (the daemon's
  // "CPU per frame" line).
  for (std::size_t i = 0; i < rep.metrics.thread_cpu_s.size(); ++i)
    EXPECT_GT(rep.metrics.thread_cpu_s[i], 0.0) << name << ": thread " << i;
  // Each scenario's own bound is in its own test; none of them is worse than this.
  EXPECT_LE(rep.tracking_error_mm.max, 0.75) << name;
}

INSTANTIATE_TEST_SUITE_P(Scenarios, ScenarioWeld, testing::ValuesIn(scenario_files()), test_name);
