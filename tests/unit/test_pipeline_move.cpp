// The pipeline flying a move (PipelineConfig::move_waypoints: a weld's approach, the transit
// between welds) in closed loop with the simulated cell, in lockstep: MOVING, then FINISHED
// in position, the arc never on; a robot link loss in the move latches a fault and stops the
// robot. Test names start with Pipeline so that tools/test's TSan pass runs them.
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/runtime/pipeline.hpp"
#include "seamtrack/simrun/sim_run.hpp"
#include "seamtrack/sim/scenario.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <functional>
#include <numbers>
#include <string>
#include <vector>

namespace seamtrack {
namespace {

using runtime::PipelineState;
using simrun::SimReport;

constexpr double kDeg = std::numbers::pi / 180.0;

sim::Scenario straight() {
  const auto r = sim::load_scenario(std::string(SEAMTRACK_SOURCE_DIR) + "/config/scenarios/v-groove-straight.yaml");
  EXPECT_TRUE(r.ok());
  sim::Scenario sc = r.scenario.value_or(sim::Scenario{});
  sc.duration_s = 20;
  return sc;
}

/// Where the simulated robot starts in `sc`.
Transform start_pose(const config::CellConfig& cell, const sim::Scenario& sc) {
  hal::ManualClock clock{0};
  std::string err;
  const auto simcell = sim::SimCell::create(cell, sc, clock, err);
  EXPECT_TRUE(simcell) << err;
  return simcell ? simcell->start_pose() : Transform::Identity();
}

/// Up 40 mm off the seam (the torch's -Z), 80 mm along it turning 20 degrees about the
/// torch axis, down 30 mm.
std::vector<Transform> transit_from(const Transform& p0) {
  const Vec3 up = -p0.linear().col(2), along = p0.linear().col(0);
  Transform w1 = p0;
  w1.translation() += 40 * up;
  Transform w2 = w1;
  w2.translation() += 80 * along;
  w2.linear() = p0.linear() * rot_z(20 * kDeg);
  Transform w3 = w2;
  w3.translation() -= 30 * up;
  return {w1, w2, w3};
}

SimReport fly(const config::CellConfig& cell, const sim::Scenario& sc, const std::vector<Transform>& wps,
               const std::function<void(runtime::PipelineConfig&)>& more = nullptr) {
  simrun::SimRunOptions opt;
  opt.keep_trace = true;
  opt.tweak = [&](runtime::PipelineConfig& pc) {
    pc.move_waypoints = wps;
    pc.move.speed_mm_s = 60;
    if (more) more(pc);
  };
  SimReport rep;
  std::string err;
  EXPECT_TRUE(simrun::run_sim(cell, sc, opt, rep, err)) << err;
  EXPECT_TRUE(rep.watchdog_report.empty()) << rep.watchdog_report;
  return rep;
}

TEST(PipelineMove, FliesTheWaypointsIntoPositionWithTheArcOff) {
  const config::CellConfig cell = test::sim_cell();
  const sim::Scenario sc = straight();
  const std::vector<Transform> wps = transit_from(start_pose(cell, sc));
  const SimReport r = fly(cell, sc, wps);
  ASSERT_FALSE(r.trace.empty());
  const Vec3 end = r.trace.back().tool_mm;
  const double off = (end - wps.back().translation()).norm();
  // The highest the tool rose above the start along the torch's -Z: the crossing.
  double path = 0, rise = 0;
  for (std::size_t i = 1; i < r.trace.size(); ++i) path += (r.trace[i].tool_mm - r.trace[i - 1].tool_mm).norm();
  const Vec3 up = -wps.front().linear().col(2), p0 = wps.front().translation() - 40 * up;
  for (const auto& row : r.trace) rise = std::max(rise, (row.tool_mm - p0).dot(up));
  std::printf("[ move ] %s after %.2f s: %.3f mm off the last waypoint, path %.1f mm, rose %.1f mm, max %.1f mm/s, "
              "%llu frames\n",
              r.state.c_str(), r.sim_time_s, off, path, rise, r.max_speed_mm_s,
              static_cast<unsigned long long>(r.frames));
  EXPECT_EQ(r.state, "FINISHED");
  EXPECT_TRUE(r.completed);
  EXPECT_TRUE(r.faults.empty());
  EXPECT_LE(off, 0.25);  // in position: 0.2 mm measured, the robot's noise on top
  // Up to the crossing height (the lag rounds the corner a little higher), not far over it.
  EXPECT_GE(rise, 40 - 0.5);
  EXPECT_LE(rise, 40 + 5);
  EXPECT_LT(path, 40 + 80 + 30 + 10);  // no detour
  EXPECT_LT(r.arc_on_s, 0) << "the arc burned in a move";
  EXPECT_FALSE(r.arc_on_at_end);
  EXPECT_EQ(r.tracking_error_mm.n, 0u);  // nothing tracked
  EXPECT_TRUE(r.commands_finite);
  EXPECT_LE(r.max_speed_mm_s, 60 + 1e-9);
  EXPECT_LE(r.max_speed_step_mm_s, r.limit_speed_step_mm_s * (1 + 1e-9));
  EXPECT_LE(r.max_angular_rad_s, r.limit_angular_rad_s * (1 + 1e-9));
  EXPECT_GT(r.frames, 30u);  // the camera ran (and was watched) throughout
  bool moving_first = r.trace.front().state == PipelineState::moving;
  EXPECT_TRUE(moving_first);
  EXPECT_EQ(r.trace.back().state, PipelineState::finished);
}

TEST(PipelineMove, ARobotLinkLossInTheMoveLatchesAFaultAndStopsTheRobot) {
  const config::CellConfig cell = test::sim_cell();
  sim::Scenario sc = straight();
  sim::Fault loss;
  loss.type = sim::FaultType::robot_link_loss;
  loss.at_s = 1.5;  // mid-move
  sc.faults = {loss};
  const SimReport r = fly(cell, sc, transit_from(start_pose(cell, sc)));
  std::printf("[ move ] link loss at 1.5 s: %s after %.3f s, %s, robot stopped %.0f ms after\n", r.state.c_str(),
              r.sim_time_s, r.faults.empty() ? "no fault" : r.faults.front().c_str(),
              r.robot_stopped_after_ms.value_or(-1));
  EXPECT_EQ(r.state, "FAULT");
  ASSERT_EQ(r.faults.size(), 1u);
  EXPECT_EQ(r.faults[0], "robot_link_lost");
  EXPECT_GE(r.sim_time_s, 1.5);
  EXPECT_LT(r.sim_time_s, 1.5 + 0.2);
  EXPECT_LT(r.arc_on_s, 0);
  EXPECT_FALSE(r.arc_on_at_end);
  EXPECT_TRUE(r.commands_finite);
  ASSERT_TRUE(r.robot_stopped_after_ms.has_value());
  EXPECT_LT(*r.robot_stopped_after_ms, 500);
}

TEST(PipelineMove, AMoveThatNeverComesIntoPositionEndsInFaultMoveFailed) {
  // The last waypoint re-flown at 40 mm/s: the robot's dead time and lag carry it on past
  // the waypoint by far more than the 0.11 mm in-position tolerance every time, so the move
  // never arrives and, after its one re-flight, fails: move_failed out of the whole
  // pipeline, the robot stopped, the arc off.
  const config::CellConfig cell = test::sim_cell();
  const sim::Scenario sc = straight();
  const std::vector<Transform> wps = transit_from(start_pose(cell, sc));
  const SimReport r = fly(cell, sc, wps, [](runtime::PipelineConfig& pc) {
    pc.move.settle_speed_mm_s = 40;
    pc.move.in_position_mm = 0.11;
    pc.move.max_settles = 1;
  });
  const double off = r.trace.empty() ? -1 : (r.trace.back().tool_mm - wps.back().translation()).norm();
  std::printf("[ move ] never in position: %s after %.2f s, %s, %.2f mm off the last waypoint, robot stopped %.0f ms "
              "after\n",
              r.state.c_str(), r.sim_time_s, r.faults.empty() ? "no fault" : r.faults.front().c_str(), off,
              r.robot_stopped_after_ms.value_or(-1));
  EXPECT_EQ(r.state, "FAULT");
  ASSERT_EQ(r.faults.size(), 1u);
  EXPECT_EQ(r.faults[0], "move_failed");
  EXPECT_FALSE(r.completed);
  EXPECT_LT(r.arc_on_s, 0) << "the arc burned in a move";
  EXPECT_FALSE(r.arc_on_at_end);
  EXPECT_TRUE(r.commands_finite);
  ASSERT_TRUE(r.robot_stopped_after_ms.has_value());
  EXPECT_LT(*r.robot_stopped_after_ms, 500);
  // It did fly there first: near the last waypoint when it gave up.
  ASSERT_FALSE(r.trace.empty());
  EXPECT_LT((r.trace.back().tool_mm - wps.back().translation()).norm(), 5.0);
}

TEST(PipelineMove, AnInvalidWaypointIsRefusedAtStartUp) {
  const config::CellConfig cell = test::sim_cell();
  runtime::PipelineConfig pc = runtime::PipelineConfig::from_cell(cell);
  Transform bad = Transform::Identity();
  bad.translation().x() = std::nan("");
  pc.move_waypoints = {Transform::Identity(), bad};
  EXPECT_THROW(runtime::MotionStage{pc}, std::invalid_argument);
  pc.move_waypoints = {Transform::Identity()};
  const runtime::MotionStage m(pc);
  EXPECT_EQ(m.state(), PipelineState::moving);
}

}  // namespace
}  // namespace seamtrack
