// The start-point search as a pipeline phase (PipelineConfig::search, state SEARCHING) in
// closed loop with the simulated cell, in lockstep: the robot starts with the laser some mm
// before the seam's start (the simulated plates begin at the seam's start x0), scans along
// the seam, and the pipeline ends FINISHED with the start found (against the simulator's
// truth), or FAULT start_not_found; the arc is never on; the supervisor watches the camera.
// The pipeline is driven here directly (not through run_sim) to read search_result().
// Test names start with Pipeline so that tools/test's TSan pass could run them.
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/factory.hpp"
#include "seamtrack/simrun/job_sim.hpp"
#include "seamtrack/runtime/lockstep_clock.hpp"
#include "seamtrack/runtime/pipeline.hpp"
#include "seamtrack/sim/scenario.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>

namespace seamtrack {
namespace {

using runtime::PipelineFault;
using runtime::PipelineState;

sim::Scenario straight() {
  const auto r = sim::load_scenario(std::string(SEAMTRACK_SOURCE_DIR) + "/config/scenarios/v-groove-straight.yaml");
  EXPECT_TRUE(r.ok());
  sim::Scenario sc = r.scenario.value_or(sim::Scenario{});
  sc.robot.start_offset_mm = Vec3::Zero();
  return sc;
}

/// The torch's start on the seam's line such that the laser cuts it `before_mm` before the
/// seam's start (negative: past it).
void laser_before_start(const config::CellConfig& cell, sim::Scenario& sc, double before_mm) {
  const double look_ahead = config::laser_look_ahead_mm(cell, cell.tracking.pitch_mm).value_or(0.0);
  EXPECT_GT(look_ahead, 0);
  sc.robot.start_s_mm = -look_ahead - before_mm;
}

struct SearchRun {
  PipelineState state = PipelineState::idle;
  PipelineFault fault = PipelineFault::none;
  runtime::SearchResult result;
  runtime::FaultInfo info;
  bool latched = false;
  double t_s = 0;
  Vec3 x0 = Vec3::Zero();         // the true seam start
  Vec3 gamma = Vec3::UnitX();
  bool searching_first = false;   // the first telemetry sample was SEARCHING
  bool arc_ever = false;          // the supervisor's arc or the welder's, at any poll
  bool arc_requested_at_end = false;
  bool commands_finite = true;
  double max_speed_mm_s = 0;
  double min_s_mm = 0, max_s_mm = 0;  // the tool's travel along gamma from its start
  std::uint64_t frames = 0;
  std::string watchdog;
};

/// Builds the cell for `sc`, runs the pipeline (search configured by `tweak`) in lockstep
/// until it is done or `limit_s` of simulated time, and reports.
SearchRun run_search(const config::CellConfig& cell_in, const sim::Scenario& sc,
                     const std::function<void(runtime::PipelineConfig&)>& tweak, double limit_s = 60) {
  SearchRun out;
  config::CellConfig cell = cell_in;
  cell.joint.type = sc.workpiece.joint;
  runtime::LockstepClock clock(0.0);
  std::string err;
  std::unique_ptr<sim::SimCell> simcell = sim::SimCell::create(cell, sc, clock, err);
  EXPECT_TRUE(simcell) << err;
  if (!simcell) return out;
  out.x0 = simcell->workpiece().curve().point(0);
  const Transform start = simcell->start_pose();
  out.gamma = start.linear().col(0);
  hal::Camera& camera = simcell->camera();
  sim::SimRobot& robot = simcell->robot();
  sim::SimWelder& welder = simcell->welder();
  EXPECT_TRUE(static_cast<bool>(welder.connect()));
  EXPECT_TRUE(static_cast<bool>(camera.open(hal::camera_settings(cell.camera))));
  EXPECT_TRUE(static_cast<bool>(robot.connect()));
  EXPECT_TRUE(static_cast<bool>(camera.start()));

  runtime::PipelineConfig pc = runtime::PipelineConfig::from_cell(cell);
  pc.stall_until = simcell->faults().stall_hook();
  runtime::SearchPhaseConfig search;
  search.gamma = out.gamma;
  pc.search = search;
  if (tweak) tweak(pc);
  runtime::Pipeline pipeline(pc, clock, camera, robot, welder);
  runtime::LockstepWatchdog watchdog(clock, std::chrono::duration<double>(20));
  runtime::LockstepThreads binder(clock);
  pipeline.start(binder);
  runtime::SpscQueue<runtime::CycleSample>& telemetry = pipeline.telemetry();
  bool first = true;
  auto drain = [&] {
    runtime::CycleSample c;
    while (telemetry.try_pop(c)) {
      if (first) out.searching_first = c.state == PipelineState::searching;
      first = false;
      if (!c.command.linear_mm_s.allFinite() || !c.command.angular_rad_s.allFinite()) out.commands_finite = false;
      out.max_speed_mm_s = std::max(out.max_speed_mm_s, c.command.linear_mm_s.norm());
      if (c.have_state) {
        const double s = (c.tool.translation() - start.translation()).dot(out.gamma);
        out.min_s_mm = std::min(out.min_s_mm, s);
        out.max_s_mm = std::max(out.max_s_mm, s);
      }
    }
  };
  // Observe (not a participant) until done, latched, or the limit.
  while (!pipeline.done() && !watchdog.tripped() && !clock.stopped() && clock.now_s() < limit_s) {
    drain();
    const double t = clock.now_s();
    if (pipeline.safety().arc_on || welder.state(t).arc == hal::ArcState::on) out.arc_ever = true;
    clock.sleep_until(t + 0.02);
  }
  out.t_s = clock.now_s();
  drain();
  out.state = pipeline.state();
  out.fault = pipeline.fault();
  out.latched = pipeline.fault_latched();
  out.info = pipeline.fault_info();
  // The motion stage publishes its terminal state (and the result) on its next cycle after
  // a latch; the result as it stands now.
  out.result = pipeline.search_result();
  if (watchdog.tripped()) out.watchdog = watchdog.report();
  pipeline.stop();
  drain();
  if (out.result.status == StartSearchStatus::forward || out.result.status == StartSearchStatus::backward)
    out.result = pipeline.search_result();
  out.frames = pipeline.metrics().frames;
  out.arc_requested_at_end = welder.state(clock.now_s()).arc_requested;
  if (welder.state(clock.now_s()).arc == hal::ArcState::on) out.arc_ever = true;
  return out;
}

TEST(PipelineSearch, FindsTheSeamStartFromBeforeIt) {
  const config::CellConfig cell = test::sim_cell();
  for (const double before : {8.0, 15.0}) {
    sim::Scenario sc = straight();
    laser_before_start(cell, sc, before);
    const SearchRun r = run_search(cell, sc, nullptr);
    const double err = (r.result.start_mm - r.x0).norm();
    const double along = (r.result.start_mm - r.x0).dot(r.gamma);
    std::printf("[ search ] laser %.0f mm before the start: %s after %.2f s, %s in %d frames (%d fitted, %s), "
                "start %.3f mm off the truth (%.3f along the seam), travelled %.1f .. %.1f mm, max %.2f mm/s\n",
                before, to_string(r.state), r.t_s, to_string(r.result.status), r.result.frames, r.result.fit_frames,
                r.result.fitted ? "seam line" : "laser point", err, along, r.min_s_mm, r.max_s_mm, r.max_speed_mm_s);
    EXPECT_TRUE(r.watchdog.empty()) << r.watchdog;
    EXPECT_EQ(r.state, PipelineState::finished) << before;
    EXPECT_FALSE(r.latched) << r.info.detail();
    EXPECT_TRUE(r.searching_first);
    EXPECT_TRUE(r.result.done);
    EXPECT_EQ(r.result.status, StartSearchStatus::found);
    EXPECT_TRUE(r.result.fitted);
    EXPECT_GE(r.result.fit_frames, 3);
    EXPECT_LT(err, 0.5) << before;
    EXPECT_FALSE(r.arc_ever) << "the arc burned in a search";
    EXPECT_FALSE(r.arc_requested_at_end);
    EXPECT_TRUE(r.commands_finite);
    EXPECT_LE(r.max_speed_mm_s, 3 + 1e-9);
    // Forward only: from the start to a little past the crossing (fit_to_mm + 0.5 beyond it).
    EXPECT_GT(r.max_s_mm, before + 5);
    EXPECT_LT(r.max_s_mm, before + 10);
    EXPECT_GT(r.min_s_mm, -0.5);
  }
}

TEST(PipelineSearch, FromPastTheStartItScansBackward) {
  // The laser already on the plates 5 mm past the start: the stripe is long at once, the
  // search turns round, finds the crossing behind, and measures the seam on past it again.
  const config::CellConfig cell = test::sim_cell();
  sim::Scenario sc = straight();
  laser_before_start(cell, sc, -5.0);
  const SearchRun r = run_search(cell, sc, nullptr);
  const double err = (r.result.start_mm - r.x0).norm();
  std::printf("[ search ] laser 5 mm past the start: %s after %.2f s, %s in %d frames (%d fitted), start %.3f mm off, "
              "travelled %.1f .. %.1f mm\n",
              to_string(r.state), r.t_s, to_string(r.result.status), r.result.frames, r.result.fit_frames, err,
              r.min_s_mm, r.max_s_mm);
  EXPECT_EQ(r.state, PipelineState::finished);
  EXPECT_EQ(r.result.status, StartSearchStatus::found);
  EXPECT_LT(err, 0.5);
  EXPECT_LT(r.min_s_mm, -5);  // it went back over the start
  EXPECT_FALSE(r.arc_ever);
}

TEST(PipelineSearch, NoStartWithinTheRangeEndsInFaultStartNotFound) {
  // The laser 30 mm before the start with 10 mm of travel each way: no crossing.
  const config::CellConfig cell = test::sim_cell();
  sim::Scenario sc = straight();
  laser_before_start(cell, sc, 30.0);
  const SearchRun r = run_search(cell, sc, [](runtime::PipelineConfig& pc) {
    pc.search->search.max_travel_mm = 10;
    pc.search->range_mm = 18;
    pc.search->speed_mm_s = 6;
  });
  std::printf("[ search ] no start in range: %s (%s) after %.2f s, search %s in %d frames, travelled %.1f .. %.1f mm\n",
              to_string(r.state), to_string(r.fault), r.t_s, to_string(r.result.status), r.result.frames, r.min_s_mm,
              r.max_s_mm);
  EXPECT_TRUE(r.watchdog.empty()) << r.watchdog;
  EXPECT_EQ(r.state, PipelineState::fault);
  EXPECT_EQ(r.fault, PipelineFault::start_not_found);
  EXPECT_EQ(r.result.status, StartSearchStatus::not_found);
  EXPECT_TRUE(r.result.done);
  EXPECT_FALSE(r.arc_ever) << "the arc burned in a search";
  EXPECT_FALSE(r.arc_requested_at_end);
  // Both sides were scanned.
  EXPECT_GT(r.max_s_mm, 10 - 1);
  EXPECT_LT(r.min_s_mm, -10 + 1);
  if (r.latched) {
    EXPECT_EQ(std::string(r.info.name()), "start_not_found");
  }
}

TEST(PipelineSearch, TheTimeBoundEndsInFaultStartNotFound) {
  const config::CellConfig cell = test::sim_cell();
  sim::Scenario sc = straight();
  laser_before_start(cell, sc, 30.0);
  const SearchRun r = run_search(cell, sc, [](runtime::PipelineConfig& pc) { pc.search->max_time_s = 2; });
  std::printf("[ search ] time bound 2 s: %s (%s) after %.2f s\n", to_string(r.state), to_string(r.fault), r.t_s);
  EXPECT_EQ(r.state, PipelineState::fault);
  EXPECT_EQ(r.fault, PipelineFault::start_not_found);
  EXPECT_GE(r.t_s, 2);
  EXPECT_LT(r.t_s, 3);
  EXPECT_FALSE(r.arc_ever);
}

TEST(PipelineSearch, TheSupervisorTripsOnACameraFaultWhileSearching) {
  const config::CellConfig cell = test::sim_cell();
  sim::Scenario sc = straight();
  laser_before_start(cell, sc, 15.0);
  sim::Fault f;
  f.type = sim::FaultType::camera_stall;
  f.at_s = 1.5;  // mid-search
  sc.faults = {f};
  const SearchRun r = run_search(cell, sc, nullptr);
  std::printf("[ search ] camera stall at 1.5 s: %s after %.3f s, %s\n", to_string(r.state), r.t_s,
              r.latched ? r.info.detail().c_str() : "not latched");
  EXPECT_EQ(r.state, PipelineState::fault);
  EXPECT_TRUE(r.latched);
  EXPECT_EQ(r.info.reason, runtime::SafetyFault::camera_timeout);
  EXPECT_GE(r.info.detected_s, 1.5);
  EXPECT_LT(r.info.detected_s, 1.5 + 0.3);
  EXPECT_NE(r.result.status, StartSearchStatus::found);
  EXPECT_FALSE(r.arc_ever);
  EXPECT_FALSE(r.info.arc_was_on);
}

TEST(PipelineSearch, ABadSearchConfigurationIsRefusedAtStartUp) {
  const config::CellConfig cell = test::sim_cell();
  runtime::PipelineConfig pc = runtime::PipelineConfig::from_cell(cell);
  pc.search = runtime::SearchPhaseConfig{};
  const runtime::MotionStage ok(pc);
  EXPECT_EQ(ok.state(), PipelineState::searching);
  EXPECT_STREQ(to_string(PipelineState::searching), "SEARCHING");
  EXPECT_STREQ(to_string(PipelineFault::start_not_found), "start_not_found");
  pc.search->gamma = Vec3::Zero();
  EXPECT_THROW(runtime::MotionStage{pc}, std::invalid_argument);
  pc.search = runtime::SearchPhaseConfig{};
  pc.search->speed_mm_s = 0;
  EXPECT_THROW(runtime::MotionStage{pc}, std::invalid_argument);
  pc.search = runtime::SearchPhaseConfig{};
  pc.search->fit_to_mm = 1;  // below fit_from_mm
  EXPECT_THROW(runtime::MotionStage{pc}, std::invalid_argument);
  pc.search = runtime::SearchPhaseConfig{};
  pc.search->search.confirm_samples = 0;
  EXPECT_THROW(runtime::MotionStage{pc}, std::invalid_argument);
  // A move takes precedence: MOVING.
  pc.search = runtime::SearchPhaseConfig{};
  pc.move_waypoints = {Transform::Identity()};
  EXPECT_EQ(runtime::MotionStage{pc}.state(), PipelineState::moving);
}

}  // namespace
}  // namespace seamtrack
