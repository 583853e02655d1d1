// The safety supervisor (docs/safety.md): its decision logic on its own (SupervisorLogic),
// and the fault matrix in closed loop on the simulated cell (PipelineSafety: the whole
// pipeline with its supervisor thread, lockstep). Suite names start with Pipeline or
// Supervisor so that tools/test's TSan pass runs them.
#include "seamtrack/hal/factory.hpp"
#include "seamtrack/runtime/pipeline.hpp"
#include "seamtrack/simrun/sim_run.hpp"
#include "seamtrack/runtime/supervisor.hpp"
#include "seamtrack/sim/scenario.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

namespace seamtrack {
namespace {

using runtime::JobPhase;
using runtime::SafetyFault;
using runtime::SupervisorConfig;
using runtime::SupervisorInputs;
using runtime::SupervisorLogic;

// ---------------------------------------------------------------------------------------
// SupervisorLogic

SupervisorConfig logic_config() {
  SupervisorConfig c = SupervisorConfig::from_cell(test::sim_cell());
  c.flight_recorder_cycles = 100;
  return c;
}

/// A healthy cell at time t: frames, states and beats all fresh, tracking with the arc on,
/// the tool moving at 8 mm/s along x as commanded.
SupervisorInputs healthy(double t, std::uint64_t seq) {
  SupervisorInputs in;
  in.now_s = t;
  in.phase = JobPhase::tracking;
  in.arc_on = true;
  in.have_frame = true;
  in.last_frame_s = t - 0.01;
  in.buffer_size = 40;
  in.have_state = true;
  in.state_sequence = seq;
  in.state_t_s = t - 0.002;
  in.tool = Transform::Identity();
  in.tool.translation() = Vec3(8.0 * in.state_t_s, 0, 0);
  in.have_command = true;
  in.cmd_linear_mm_s = Vec3(8, 0, 0);
  for (double& b : in.beat_s) b = t - 0.004;
  return in;
}

/// Runs `n` healthy cycles (4 ms apart) from t = 0, checking none faults; returns the next t.
double run_healthy(SupervisorLogic& s, int n) {
  double t = 0;
  for (int k = 0; k < n; ++k, t += 0.004) {
    EXPECT_EQ(s.step(healthy(t, static_cast<std::uint64_t>(k + 1))), SafetyFault::none) << "cycle " << k;
  }
  return t;
}

// safety.max_invalid_ms is a time; the supervisor's count of invalid frames follows from the
// camera's rate (at least one frame).
TEST(SupervisorLogic, TheInvalidFramesBoundIsATimeAtTheCamerasRate) {
  config::CellConfig cell = test::sim_cell();
  ASSERT_DOUBLE_EQ(cell.safety.max_invalid_s, 0.333);
  for (const auto& [hz, frames] : {std::pair{30.0, 10}, std::pair{120.0, 40}, std::pair{300.0, 100},
                                   std::pair{1000.0, 333}, std::pair{1.0, 1}}) {
    cell.camera.frame_rate_hz = hz;
    EXPECT_EQ(SupervisorConfig::from_cell(cell).max_invalid_frames, frames) << hz << " frames/s";
  }
}

TEST(SupervisorLogic, AHealthyCellRaisesNothing) {
  SupervisorLogic s(logic_config());
  run_healthy(s, 500);
  EXPECT_LT(s.deviation_mm(), 0.01);
}

TEST(SupervisorLogic, IdleAndFinishedAreNotWatched) {
  SupervisorLogic s(logic_config());
  SupervisorInputs in;  // nothing at all: no frames, no state, no beats
  in.now_s = 100;
  in.phase = JobPhase::idle;
  EXPECT_EQ(s.step(in), SafetyFault::none);
  in.phase = JobPhase::finished;
  EXPECT_EQ(s.step(in), SafetyFault::none);
}

TEST(SupervisorLogic, FlagCamNoFrameWithinTheTimeout) {
  const SupervisorConfig c = logic_config();
  SupervisorLogic s(c);
  // run healthy for longer than the timeout, so the frame's age (not the job's) is what trips
  const int steps = static_cast<int>(c.camera_timeout_s / 0.004) + 50;
  double t = run_healthy(s, steps);
  SupervisorInputs in = healthy(t, static_cast<std::uint64_t>(steps + 1));
  in.last_frame_s = t - c.camera_timeout_s + 0.001;
  EXPECT_EQ(s.step(in), SafetyFault::none);
  in = healthy(t += 0.004, static_cast<std::uint64_t>(steps + 2));
  in.last_frame_s = t - c.camera_timeout_s - 0.001;
  EXPECT_EQ(s.step(in), SafetyFault::camera_timeout);
  EXPECT_STREQ(runtime::flag_of(SafetyFault::camera_timeout), "Flag_cam");
}

TEST(SupervisorLogic, FlagCamNoFrameAtAllCountsFromTheJobsStart) {
  const SupervisorConfig c = logic_config();
  SupervisorLogic s(c);
  SupervisorInputs in = healthy(10, 1);
  in.phase = JobPhase::approach;
  in.have_frame = false;
  EXPECT_EQ(s.step(in), SafetyFault::none);  // the job starts at 10 s
  in.now_s = 10 + c.camera_timeout_s + 0.01;
  in.state_t_s = in.now_s;
  for (double& b : in.beat_s) b = in.now_s;
  EXPECT_EQ(s.step(in), SafetyFault::camera_timeout);
}

TEST(SupervisorLogic, FlagCamDisconnectErrorsInvalidFramesAndEmptyBuffer) {
  const SupervisorConfig c = logic_config();
  {
    SupervisorLogic s(c);
    SupervisorInputs in = healthy(run_healthy(s, 10), 11);
    in.camera_disconnected = true;
    EXPECT_EQ(s.step(in), SafetyFault::camera_disconnected);
  }
  {
    SupervisorLogic s(c);
    const double t = run_healthy(s, 10);
    SupervisorInputs in = healthy(t, 11);
    in.camera_errors_in_a_row = c.camera_errors_in_a_row - 1;
    EXPECT_EQ(s.step(in), SafetyFault::none);
    in = healthy(t + 0.004, 12);
    in.camera_errors_in_a_row = c.camera_errors_in_a_row;
    EXPECT_EQ(s.step(in), SafetyFault::camera_error);
  }
  {
    SupervisorLogic s(c);
    const double t = run_healthy(s, 10);
    SupervisorInputs in = healthy(t, 11);
    in.invalid_in_a_row = c.max_invalid_frames;  // "more than" the limit
    EXPECT_EQ(s.step(in), SafetyFault::none);
    in = healthy(t + 0.004, 12);
    in.invalid_in_a_row = c.max_invalid_frames + 1;
    EXPECT_EQ(s.step(in), SafetyFault::invalid_frames);
  }
  {
    SupervisorLogic s(c);
    const double t = run_healthy(s, 10);
    SupervisorInputs in = healthy(t, 11);
    in.buffer_size = 0;
    in.phase = JobPhase::finishing;  // running the buffer out at the seam's end: fine
    EXPECT_EQ(s.step(in), SafetyFault::none);
    in = healthy(t + 0.004, 12);
    in.buffer_size = 0;
    in.arc_on = false;  // approach-like: the arc is not on
    EXPECT_EQ(s.step(in), SafetyFault::none);
    in = healthy(t + 0.008, 13);
    in.buffer_size = 0;
    EXPECT_EQ(s.step(in), SafetyFault::buffer_empty);
  }
}

TEST(SupervisorLogic, AMoveIsWatchedButForInvalidFrames) {
  // MOVING (a transit or an approach): no seam in view, so invalid frames are no fault; the
  // camera must still deliver frames (Flag_cam) and the robot is watched as ever (Flag_R).
  const SupervisorConfig c = logic_config();
  auto moving = [](double t, std::uint64_t seq) {
    SupervisorInputs in = healthy(t, seq);
    in.phase = JobPhase::moving;
    in.arc_on = false;
    in.buffer_size = 0;
    return in;
  };
  SupervisorLogic s(c);
  double t = 0;
  std::uint64_t seq = 1;
  for (int k = 0; k < 100; ++k, t += 0.004) EXPECT_EQ(s.step(moving(t, seq++)), SafetyFault::none);
  SupervisorInputs in = moving(t, seq++);
  in.invalid_in_a_row = 10 * c.max_invalid_frames;
  EXPECT_EQ(s.step(in), SafetyFault::none);
  t += 0.004;
  in = moving(t, seq++);
  in.last_frame_s = t - 2 * c.camera_timeout_s;
  EXPECT_EQ(s.step(in), SafetyFault::camera_timeout);
  SupervisorLogic r(c);
  t = 0;
  for (int k = 0; k < 10; ++k, t += 0.004) EXPECT_EQ(r.step(moving(t, seq++)), SafetyFault::none);
  in = moving(t, seq++);
  in.link_up = false;
  EXPECT_EQ(r.step(in), SafetyFault::robot_link_lost);
}

TEST(SupervisorLogic, FlagRAJumpOfThePoseIsADeviation) {
  const SupervisorConfig c = logic_config();
  SupervisorLogic s(c);
  const double t = run_healthy(s, 100);
  SupervisorInputs in = healthy(t, 101);
  in.tool.translation().y() += c.max_deviation_mm * 0.8;
  EXPECT_EQ(s.step(in), SafetyFault::none);
  SupervisorLogic s2(c);
  run_healthy(s2, 100);
  in = healthy(t, 101);
  in.tool.translation().y() += c.max_deviation_mm * 1.2;
  EXPECT_EQ(s2.step(in), SafetyFault::robot_deviation);
  EXPECT_NEAR(s2.deviation_mm(), c.max_deviation_mm * 1.2, 0.05);
  EXPECT_STREQ(runtime::flag_of(SafetyFault::robot_deviation), "Flag_R");
}

TEST(SupervisorLogic, FlagRARotationJumpIsADeviation) {
  const SupervisorConfig c = logic_config();
  SupervisorLogic s(c);
  const double t = run_healthy(s, 100);
  SupervisorInputs in = healthy(t, 101);
  in.tool.linear() = rot_z(c.max_deviation_rad * 1.3);
  EXPECT_EQ(s.step(in), SafetyFault::robot_deviation);
}

TEST(SupervisorLogic, FlagRARobotThatDoesNotFollowItsCommandsDrifts) {
  // The robot stands still while told to move at 8 mm/s: the expectation runs away from it
  // (pulled back with a 1 s time constant: steady state 8 mm > 5 mm), within a few seconds.
  const SupervisorConfig c = logic_config();
  SupervisorLogic s(c);
  SafetyFault f = SafetyFault::none;
  double t = 0;
  for (int k = 0; k < 2000 && f == SafetyFault::none; ++k, t += 0.004) {
    SupervisorInputs in = healthy(t, static_cast<std::uint64_t>(k + 1));
    in.tool.translation() = Vec3::Zero();
    f = s.step(in);
  }
  EXPECT_EQ(f, SafetyFault::robot_deviation);
  EXPECT_GT(t, 0.5);
  EXPECT_LT(t, 3.0);
}

TEST(SupervisorLogic, FlagRStaleStateAndLinkLoss) {
  const SupervisorConfig c = logic_config();
  {
    SupervisorLogic s(c);
    const double t = run_healthy(s, 10);
    SupervisorInputs in = healthy(t, 10);  // the same state again ...
    in.state_t_s = t - c.robot_state_timeout_s - 0.001;  // ... now too old
    EXPECT_EQ(s.step(in), SafetyFault::robot_state_stale);
  }
  {
    SupervisorLogic s(c);
    SupervisorInputs in = healthy(run_healthy(s, 10), 11);
    in.link_up = false;
    EXPECT_EQ(s.step(in), SafetyFault::robot_link_lost);
  }
  {
    SupervisorLogic s(c);
    SupervisorInputs in = healthy(run_healthy(s, 10), 11);
    in.command_link_down = true;
    EXPECT_EQ(s.step(in), SafetyFault::robot_link_lost);
  }
}

TEST(SupervisorLogic, HeartbeatsWelderCommandsAndTrackingFaults) {
  const SupervisorConfig c = logic_config();
  {
    SupervisorLogic s(c);
    const double t = run_healthy(s, 200);
    SupervisorInputs in = healthy(t, 201);
    in.beat_s[static_cast<int>(runtime::WatchedThread::planner)] = t - c.heartbeat_timeout_s - 0.001;
    EXPECT_EQ(s.step(in), SafetyFault::heartbeat_missed);
    EXPECT_EQ(s.missed_thread(), runtime::WatchedThread::planner);
  }
  {
    SupervisorLogic s(c);
    SupervisorInputs in = healthy(run_healthy(s, 10), 11);
    in.beat_s[0] = -1;  // a thread that has not started yet is not late
    EXPECT_EQ(s.step(in), SafetyFault::none);
  }
  {
    SupervisorLogic s(c);
    SupervisorInputs in = healthy(run_healthy(s, 10), 11);
    in.welder_fault = true;
    EXPECT_EQ(s.step(in), SafetyFault::welder_fault);
  }
  {
    SupervisorLogic s(c);
    SupervisorInputs in = healthy(run_healthy(s, 10), 11);
    in.cmd_linear_mm_s = Vec3(c.max_speed_mm_s * 1.01, 0, 0);
    EXPECT_EQ(s.step(in), SafetyFault::command_invalid);
  }
  {
    SupervisorLogic s(c);
    SupervisorInputs in = healthy(run_healthy(s, 10), 11);
    in.cmd_angular_rad_s = Vec3(std::numeric_limits<double>::quiet_NaN(), 0, 0);
    EXPECT_EQ(s.step(in), SafetyFault::command_invalid);
  }
  {
    SupervisorLogic s(c);
    SupervisorInputs in = healthy(run_healthy(s, 10), 11);
    in.command_rejected = true;
    EXPECT_EQ(s.step(in), SafetyFault::command_rejected);
  }
  {
    SupervisorLogic s(c);
    SupervisorInputs in = healthy(run_healthy(s, 10), 11);
    in.phase = JobPhase::fault;
    in.tracking_fault = true;
    EXPECT_EQ(s.step(in), SafetyFault::tracking_fault);
    // A specific reason wins over the pipeline's own stop.
    in.camera_disconnected = true;
    EXPECT_EQ(s.step(in), SafetyFault::camera_disconnected);
  }
}

TEST(SupervisorLogic, TheFlightRecorderKeepsTheLastCycles) {
  SupervisorConfig c = logic_config();
  c.flight_recorder_cycles = 50;
  SupervisorLogic s(c);
  run_healthy(s, 120);
  SupervisorInputs in = healthy(0.48, 121);
  in.camera_disconnected = true;
  EXPECT_EQ(s.step(in), SafetyFault::camera_disconnected);
  const auto rec = s.flight_record();
  ASSERT_EQ(rec.size(), 50u);
  EXPECT_EQ(rec.back().fault, SafetyFault::camera_disconnected);
  EXPECT_NEAR(rec.back().t_s, 0.48, 1e-12);
  for (std::size_t i = 1; i < rec.size(); ++i) EXPECT_GT(rec[i].t_s, rec[i - 1].t_s - 1e-12);
  EXPECT_NEAR(rec.front().t_s, 0.004 * 71, 1e-9);
  EXPECT_TRUE(rec.front().arc_on);
  EXPECT_NEAR(rec.front().cmd_speed_mm_s, 8, 1e-12);
}

// ---------------------------------------------------------------------------------------
// The fault matrix, closed loop

sim::Scenario spatial() {
  const auto r = sim::load_scenario(std::string(SEAMTRACK_SOURCE_DIR) + "/config/scenarios/v-groove-spatial.yaml");
  EXPECT_TRUE(r.ok());
  sim::Scenario sc = r.scenario.value_or(sim::Scenario{});
  // The torch on the seam's start (the arc on from about 6 s), as the faults' times assume
  // (by default the torch starts before the seam, the arc on from about 10 s).
  sc.robot.start_s_mm = 0;
  return sc;
}

simrun::SimReport run_with(const sim::Fault& f, double duration_s = 20) {
  sim::Scenario sc = spatial();
  sc.faults = {f};
  sc.duration_s = duration_s;
  simrun::SimReport rep;
  std::string err;
  EXPECT_TRUE(simrun::run_sim(test::sim_cell(), sc, {}, rep, err)) << err;
  EXPECT_TRUE(rep.watchdog_report.empty()) << rep.watchdog_report;
  return rep;
}

sim::Fault fault(sim::FaultType t, double at_s = 8.0) {
  sim::Fault f;
  f.type = t;
  f.at_s = at_s;
  return f;
}

void print(const char* what, const simrun::SimReport& r) {
  const simrun::FaultRecord* f = r.fault_records.empty() ? nullptr : &r.fault_records.front();
  std::printf("[ figures  ] %s: %s at %.3f s, fault %s (cause %s), detected after %.1f ms, arc-off command %.4f ms "
              "after detection (arc was %s), robot stopped %.0f ms later; arc burned %.2f s\n",
              what, r.state.c_str(), r.sim_time_s, f ? f->type.c_str() : "-", f ? f->cause.c_str() : "-",
              f && f->detected_after_ms ? *f->detected_after_ms : -1.0,
              f && f->arc_off_after_ms ? *f->arc_off_after_ms : -1.0, f && f->arc_was_on ? "on" : "off",
              r.robot_stopped_after_ms ? *r.robot_stopped_after_ms : -1.0, r.arc_burn_s);
}

/// Every faulted run: FAULT with the named reason, the arc was on (tracking since ~6 s) and
/// is off at the end, the arc-off command within 1 ms of detection, the robot stopped (zero
/// commands, its own deceleration), every command within the limits.
void expect_safe_fault(const simrun::SimReport& r, const std::string& type, double max_detect_ms) {
  EXPECT_EQ(r.state, "FAULT");
  EXPECT_FALSE(r.completed);
  ASSERT_EQ(r.fault_records.size(), 1u);
  const simrun::FaultRecord& f = r.fault_records[0];
  EXPECT_EQ(f.type, type);
  EXPECT_DOUBLE_EQ(f.at_s, 8.0);
  ASSERT_TRUE(f.detected_after_ms.has_value());
  EXPECT_GE(*f.detected_after_ms, 0.0);
  EXPECT_LE(*f.detected_after_ms, max_detect_ms + 1e-6);
  ASSERT_TRUE(f.arc_off_after_ms.has_value());
  EXPECT_LT(*f.arc_off_after_ms, 1.0);
  EXPECT_TRUE(f.arc_was_on);
  EXPECT_GT(r.arc_on_s, 0);
  EXPECT_FALSE(r.arc_on_at_end);
  ASSERT_TRUE(r.robot_stopped_after_ms.has_value()) << "the robot did not stop within 1 s";
  EXPECT_LT(*r.robot_stopped_after_ms, 500);
  EXPECT_TRUE(r.commands_finite);
  EXPECT_LE(r.max_speed_mm_s, r.limit_speed_mm_s * (1 + 1e-9));
}

constexpr double kPeriodMs = 4;  // the control (and supervisor) period at 250 Hz
double camera_timeout_ms() { return test::sim_cell().safety.camera_timeout_s * 1e3; }
double frame_timeout_ms() { return test::sim_cell().camera.frame_timeout_s * 1e3; }

TEST(PipelineSafety, CameraStallWithinTheTimeoutAndOnePeriod) {
  const auto r = run_with(fault(sim::FaultType::camera_stall));
  print("camera_stall", r);
  expect_safe_fault(r, "camera_timeout", camera_timeout_ms() + kPeriodMs);
  EXPECT_EQ(r.fault_records[0].cause, "camera_stall");
}

TEST(PipelineSafety, CameraDisconnect) {
  const auto r = run_with(fault(sim::FaultType::camera_disconnect));
  print("camera_disconnect", r);
  expect_safe_fault(r, "camera_disconnected", frame_timeout_ms() + kPeriodMs);  // seen at the next grab
}

TEST(PipelineSafety, TooManyInvalidFrames) {
  const auto r = run_with(fault(sim::FaultType::camera_garbage));
  print("camera_garbage", r);
  // More than 10 unreadable frames at 30 fps, plus the planner's poll.
  expect_safe_fault(r, "invalid_frames", 12 * 1000.0 / 30 + kPeriodMs);
}

TEST(PipelineSafety, RobotDeviationWithinTwoControlPeriods) {
  sim::Fault f = fault(sim::FaultType::robot_deviation);
  f.mm = 8;
  const auto r = run_with(f);
  print("robot_deviation 8 mm", r);
  // The simulated robot publishes at 125 Hz (every 8 ms = 2 control periods); the fault's
  // onset at 8.0 s falls on a publication.
  expect_safe_fault(r, "robot_deviation", 2 * kPeriodMs);
}

TEST(PipelineSafety, RobotLinkLoss) {
  const auto r = run_with(fault(sim::FaultType::robot_link_loss));
  print("robot_link_loss", r);
  expect_safe_fault(r, "robot_link_lost", kPeriodMs);
}

TEST(PipelineSafety, ArcFault) {
  const auto r = run_with(fault(sim::FaultType::arc_fault));
  print("arc_fault", r);
  expect_safe_fault(r, "welder_fault", kPeriodMs);
}

TEST(PipelineSafety, StalledPipelineThreads) {
  for (sim::StallThread t : {sim::StallThread::extraction, sim::StallThread::planner, sim::StallThread::motion}) {
    sim::Fault f = fault(sim::FaultType::thread_stall);
    f.thread = t;
    const auto r = run_with(f);
    const std::string what = std::string("thread_stall ") + sim::to_string(t);
    print(what.c_str(), r);
    SCOPED_TRACE(what);
    expect_safe_fault(r, "heartbeat_missed", 500 + kPeriodMs);
  }
  // A stalled capture thread stops the frames: the camera timeout sees it first.
  sim::Fault f = fault(sim::FaultType::thread_stall);
  f.thread = sim::StallThread::capture;
  const auto r = run_with(f);
  print("thread_stall capture", r);
  expect_safe_fault(r, "camera_timeout", frame_timeout_ms() + camera_timeout_ms() + kPeriodMs);
}

TEST(PipelineSafety, AWedgedSupervisorIsCaughtFromOutside) {
  // The supervisor itself stops: the evaluator (in the daemon: the main loop) sees its
  // heartbeat go stale and switches the arc off and stops the robot itself.
  sim::Fault f = fault(sim::FaultType::thread_stall);
  f.thread = sim::StallThread::supervisor;
  const auto r = run_with(f);
  print("thread_stall supervisor", r);
  expect_safe_fault(r, "heartbeat_missed", 500 + kPeriodMs);
}

TEST(PipelineSafety, TheStatesInOrderAndTheArcOnlyWhileTracking) {
  // A clean run: APPROACH (arc off) -> TRACKING (arc on) -> FINISHING -> FINISHED (arc off).
  sim::Scenario sc = spatial();
  simrun::SimRunOptions opt;
  opt.keep_trace = true;
  simrun::SimReport r;
  std::string err;
  ASSERT_TRUE(simrun::run_sim(test::sim_cell(), sc, opt, r, err)) << err;
  ASSERT_EQ(r.state, "FINISHED");
  std::vector<runtime::PipelineState> seen;
  double tracking_from = -1;
  for (const simrun::SimTraceRow& row : r.trace) {
    if (seen.empty() || seen.back() != row.state) seen.push_back(row.state);
    if (tracking_from < 0 && row.state == runtime::PipelineState::tracking) tracking_from = row.t_s;
  }
  using S = runtime::PipelineState;
  EXPECT_EQ(seen, (std::vector<S>{S::approach, S::tracking, S::finishing, S::finished}));
  // The arc burns from tracking on (the welder's 50 ms arc-on delay) until the end.
  EXPECT_GE(r.arc_on_s, tracking_from);
  EXPECT_LE(r.arc_on_s, tracking_from + 0.06);
  EXPECT_GT(r.arc_burn_s, 0.8 * (r.sim_time_s - tracking_from));
  EXPECT_FALSE(r.arc_on_at_end);
  EXPECT_TRUE(r.faults.empty());
}

TEST(PipelineSafety, IdleBeforeStartAndACleanStopSwitchesTheArcOff) {
  // Before start(): IDLE. A stop mid-weld (SIGTERM in the daemon): the supervisor switches
  // the arc off and stops the robot, the run is not a fault.
  sim::Scenario sc = spatial();
  sc.faults.clear();
  sc.duration_s = 9;  // mid-weld: tracking since ~6 s
  simrun::SimReport r;
  std::string err;
  ASSERT_TRUE(simrun::run_sim(test::sim_cell(), sc, {}, r, err)) << err;
  EXPECT_EQ(r.state, "TRACKING");
  ASSERT_EQ(r.faults.size(), 1u);
  EXPECT_EQ(r.faults[0], "duration_exceeded");
  EXPECT_GT(r.arc_on_s, 0);
  EXPECT_FALSE(r.arc_on_at_end);  // run_sim's pipeline->stop(): the clean stop
}

TEST(PipelineSafety, APipelineNotStartedIsIdleAndSwitchesNothing) {
  const config::CellConfig cell = test::sim_cell();
  hal::ManualClock clock;
  std::string err;
  auto simcell = sim::SimCell::create(cell, spatial(), clock, err);
  ASSERT_TRUE(simcell) << err;
  ASSERT_TRUE(simcell->camera().open(hal::camera_settings(cell.camera)));
  ASSERT_TRUE(simcell->robot().connect());
  runtime::Pipeline p(runtime::PipelineConfig::from_cell(cell), clock, simcell->camera(), simcell->robot(),
                      simcell->welder());
  EXPECT_EQ(p.state(), runtime::PipelineState::idle);
  EXPECT_STREQ(runtime::to_string(p.state()), "IDLE");
  EXPECT_FALSE(p.fault_latched());
  EXPECT_FALSE(p.safety().arc_on);
  p.stop();  // nothing started: nothing to stop, and no arc command
  EXPECT_LT(simcell->welder().last_arc_off_command_s(), 0);
  EXPECT_EQ(p.state(), runtime::PipelineState::idle);
}

// camera.auto_exposure with a camera that cannot change its exposure while streaming: start-up
// refuses it, naming the key (a tracker that silently keeps a saturated exposure is worse).
TEST(PipelineSafety, AutoExposureOnACameraWithoutExposureControlIsRefusedAtStartUp) {
  class FixedExposure final : public hal::Camera {
   public:
    explicit FixedExposure(hal::Camera& c) : c_(c) {}
    hal::StartupStatus open(const hal::CameraSettings& s) override { return c_.open(s); }
    hal::StartupStatus start() override { return c_.start(); }
    void stop() noexcept override { c_.stop(); }
    int width() const noexcept override { return c_.width(); }
    int height() const noexcept override { return c_.height(); }
    hal::CameraStatus grab(double d, hal::Image8& dst, hal::FrameMeta& m) noexcept override { return c_.grab(d, dst, m); }
    const char* last_error() const noexcept override { return c_.last_error(); }

   private:
    hal::Camera& c_;
  };
  config::CellConfig cell = test::sim_cell();
  ASSERT_TRUE(cell.camera.auto_exposure.enabled);
  hal::ManualClock clock;
  std::string err;
  auto simcell = sim::SimCell::create(cell, spatial(), clock, err);
  ASSERT_TRUE(simcell) << err;
  FixedExposure cam(simcell->camera());
  ASSERT_TRUE(cam.open(hal::camera_settings(cell.camera)));
  EXPECT_FALSE(cam.has_exposure_control());
  EXPECT_FALSE(cam.set_exposure(100e-6));
  try {
    runtime::Pipeline p(runtime::PipelineConfig::from_cell(cell), clock, cam, simcell->robot(), simcell->welder());
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("camera.auto_exposure.enabled"), std::string::npos) << e.what();
  }
  cell.camera.auto_exposure.enabled = false;
  EXPECT_NO_THROW(runtime::Pipeline(runtime::PipelineConfig::from_cell(cell), clock, cam, simcell->robot(),
                                    simcell->welder()));
}

}  // namespace
}  // namespace seamtrack
