// The daemon's job runner (issue 9): three fillet welds of one cell, each flown to its scan
// pose by a supervised move, its exact start searched along Gamma (SEARCHING), the robot put
// back on the found start and the weld tracked by a tracking pipeline, one after another on the same
// simulated camera, robot and welder, in lockstep. The tool's TRUE pose is compared with the
// true tracking targets of the weld being tracked; the arc must never burn in a move.
#include "seamtrack/hal/factory.hpp"
#include "seamtrack/runtime/job_runner.hpp"
#include "seamtrack/runtime/lockstep_clock.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "seamtrack/sim/workpiece.hpp"
#include "sim_support.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <limits>
#include <numbers>

using namespace seamtrack;
using namespace seamtrack::runtime;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

sim::WorkpieceSpec fillet(std::vector<Vec3> pts) { return test::fillet_spec(std::move(pts)); }

using test::workpiece_of;

/// The weld as the localisation placed it: the true start off by `err`, the posture turned
/// by turn_deg about the base Z; its end x1 (off by err too) end_s_mm along the true seam
/// (< 0: none, the plates' end ends it).
JobWeldPlan planned(const std::string& name, const sim::WorkpieceSpec& truth, const Vec3& err, double turn_deg,
                    double end_s_mm = -1) {
  const sim::Workpiece wp = workpiece_of(truth);
  const Transform start = wp.tool_pose_on_seam(0);
  JobWeldPlan w;
  w.name = name;
  w.joint = truth.joint;
  w.planned_start_mm = start.translation() + err;
  if (end_s_mm >= 0) w.planned_end_mm = wp.curve().point(end_s_mm) + err;
  w.start_posture = rot_z(turn_deg * kDeg) * start.linear();
  w.scan_direction = w.start_posture.col(0);
  return w;
}

/// The true tracking targets of a weld, every 0.5 mm.
std::vector<Vec3> targets(const sim::WorkpieceSpec& truth, const TorchAngles& torch) {
  const sim::Workpiece wp = workpiece_of(truth);
  std::vector<Vec3> out;
  const double len = wp.curve().length();
  for (double s = 0; s <= len; s += 0.5) out.push_back(tracking_target(wp.tool_pose_on_seam(s), torch).translation());
  return out;
}

/// Distance from p to the polyline through pts; `beyond` when the nearest point is one of
/// its ends and p lies past it (along the seam: the stop's overshoot, not a tracking error).
double nearest(const std::vector<Vec3>& pts, const Vec3& p, bool& beyond) {
  double best = std::numeric_limits<double>::infinity();
  beyond = false;
  for (std::size_t i = 1; i < pts.size(); ++i) {
    const Vec3 ab = pts[i] - pts[i - 1];
    const double raw = (p - pts[i - 1]).dot(ab) / std::max(ab.squaredNorm(), 1e-12);
    const double u = std::clamp(raw, 0.0, 1.0);
    const double d = (pts[i - 1] + u * ab - p).norm();
    if (d < best) {
      best = d;
      beyond = (i == 1 && raw < 0) || (i + 1 == pts.size() && raw > 1);
    }
  }
  return best;
}

struct Cell {
  config::CellConfig cell = test::sim_cell();
  LockstepClock clock{0.0};
  std::unique_ptr<sim::SimCell> sim;
};

/// The job's cell: weld 1 is the scenario's workpiece, the others more_workpieces; the robot
/// starts 60 mm before weld 1's start, 40 mm up.
void make_cell(Cell& c, const std::vector<sim::WorkpieceSpec>& truth, const std::vector<sim::Fault>& faults = {}) {
  c.cell.joint.type = config::JointType::fillet;
  sim::Scenario sc;
  sc.seed = 5;
  sc.duration_s = 1e9;
  sc.workpiece = truth.front();
  for (std::size_t i = 1; i < truth.size(); ++i) sc.more_workpieces.push_back(truth[i]);
  sc.imaging.pixel_noise = 2;
  sc.robot.start_s_mm = -60;
  sc.robot.start_offset_mm = Vec3(0, 0, 40);
  sc.faults = faults;
  std::string err;
  c.sim = sim::SimCell::create(c.cell, sc, c.clock, err);
  ASSERT_TRUE(c.sim) << err;
  ASSERT_TRUE(c.sim->welder().connect());
  ASSERT_TRUE(c.sim->camera().open(hal::camera_settings(c.cell.camera)));
  ASSERT_TRUE(c.sim->robot().connect());
  ASSERT_TRUE(c.sim->camera().start());
}

JobRunner::Starter lockstep_starter(LockstepClock& clock) {
  return [&clock](Pipeline& p) {
    // Time stays where it is until every thread of the phase is reserved.
    LockstepClock::Reservation gate = clock.reserve("gate");
    LockstepThreads binder(clock);
    p.start(binder);
  };
}

struct Observed {
  std::vector<double> max_error_mm;  // per weld, while TRACKING / FINISHING
  std::vector<double> max_error_at_mm;  // ... how far along the weld (from its start)
  std::vector<double> overshoot_mm;     // per weld: the tool past either end of the targets
  std::vector<double> arc_s;         // per weld: time the welder reported the arc on
  std::vector<Vec3> end_tool_mm;     // per weld: the true tool where its track phase left it
  double arc_in_moves_s = 0;
  double wall_s = 0;
};

/// Polls the runner every 20 ms of simulated time until it is done (bounded in wall time),
/// the true tool against the true targets of truth[weld] (the cell's welds).
Observed run(Cell& c, JobRunner& runner, const std::vector<sim::WorkpieceSpec>& truth) {
  std::vector<std::vector<Vec3>> truth_targets;
  const TorchAngles torch = PipelineConfig::from_cell(c.cell).path.torch;
  for (const auto& t : truth) truth_targets.push_back(targets(t, torch));
  Observed o;
  o.max_error_mm.assign(runner.weld_count(), 0);
  o.max_error_at_mm.assign(runner.weld_count(), 0);
  o.overshoot_mm.assign(runner.weld_count(), 0);
  o.arc_s.assign(runner.weld_count(), 0);
  o.end_tool_mm.assign(runner.weld_count(), Vec3::Zero());
  const auto t0 = std::chrono::steady_clock::now();
  double last_t = c.clock.now_s();
  while (runner.poll() == JobRunner::Status::running) {
    o.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (o.wall_s > 90) {
      ADD_FAILURE() << "the job did not end within 90 s of wall time (simulated " << c.clock.now_s() << " s)";
      break;
    }
    if (runner.pipeline() == nullptr) {
      // Waiting for a robot state to build the first move from: no phase's threads run time,
      // so this thread does, for a moment.
      ScopedParticipant me(c.clock, "observer");
      c.clock.sleep_until(c.clock.now_s() + 0.02);
      continue;
    }
    c.clock.sleep_until(c.clock.now_s() + 0.02);
    const double t = c.clock.now_s();
    Pipeline& p = *runner.pipeline();
    const std::size_t w = runner.weld_index();
    const bool arc = c.sim->welder().state(t).arc == hal::ArcState::on;
    if (runner.step() != JobStep::track) {
      if (arc) o.arc_in_moves_s += t - last_t;
    } else {
      if (arc) o.arc_s[w] += t - last_t;
      o.end_tool_mm[w] = c.sim->robot().true_pose_now().translation();
      const PipelineState s = p.state();
      if (s == PipelineState::tracking || s == PipelineState::finishing) {
        const Vec3 tool = c.sim->robot().true_pose_now().translation();
        bool beyond = false;
        const double e = nearest(truth_targets[w], tool, beyond);
        if (beyond) {
          o.overshoot_mm[w] = std::max(o.overshoot_mm[w], e);
        } else if (e > o.max_error_mm[w]) {
          o.max_error_mm[w] = e;
          o.max_error_at_mm[w] = (tool - truth_targets[w].front()).norm();
        }
      }
    }
    last_t = t;
  }
  o.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return o;
}

const std::vector<sim::WorkpieceSpec> kTruth = {
    fillet({Vec3(400, -60, 200), Vec3(400, 60, 200)}),
    fillet({Vec3(460, 80, 200), Vec3(560, 80, 200)}),
    fillet({Vec3(560, -40, 200), Vec3(470, -90, 200)}),
};

constexpr double kWeld1End = 100;  // mm along weld 1's 120 mm seam

/// The localisation's error (docs/localisation.md: within 0.5 mm and 0.2 deg).
std::vector<JobWeldPlan> plans() {
  // Weld 1 ends at x1, 20 mm short of the plates' end (kWeld1End); weld 3's x1 is where the
  // plates end (as a job's usually is), weld 2 has none.
  return {planned("weld 1", kTruth[0], Vec3(0.3, -0.2, 0.1), 0.1, kWeld1End),
          // 2.5 mm short along the seam: the search finds the start the localisation missed.
          planned("weld 2", kTruth[1], Vec3(-2.5, 0.3, -0.1), -0.15),
          planned("weld 3", kTruth[2], Vec3(0.2, 0.25, 0), 0.1, workpiece_of(kTruth[2]).curve().length())};
}

JobRunnerConfig runner_config() {
  JobRunnerConfig rc;
  rc.transit.plane_point_mm = Vec3(0, 0, 200);  // the plate's top
  rc.transit.clearance_mm = 50;
  return rc;
}

/// The runner of plans() on the cell's simulated backends, its phases started in lockstep.
JobRunner runner_on(Cell& c) {
  return JobRunner(c.cell, c.clock, c.sim->camera(), c.sim->robot(), c.sim->welder(), plans(), runner_config(),
                   lockstep_starter(c.clock));
}

}  // namespace

TEST(JobRunner, ThreeWeldsMovedToAndTrackedOneAfterAnother) {
  Cell c;
  make_cell(c, kTruth);
  ASSERT_TRUE(c.sim);
  JobRunner runner = runner_on(c);
  const Observed o = run(c, runner, kTruth);
  std::printf("[ job runner ] %s after %.1f s simulated, %.1f s wall; arc %.3f s in moves\n",
              runner.status() == JobRunner::Status::finished ? "finished" : "NOT finished", c.clock.now_s(), o.wall_s,
              o.arc_in_moves_s);
  for (const JobPhaseReport& r : runner.phases()) {
    std::printf("[ job runner ]   %s %s: %s%s%s, %.1f -> %.1f s, %llu frames (%llu valid), %llu commands\n",
                runner.weld(r.weld).name.c_str(), to_string(r.step), to_string(r.state), r.fault.empty() ? "" : " ",
                r.fault_detail.c_str(), r.started_s, r.ended_s, static_cast<unsigned long long>(r.metrics.frames),
                static_cast<unsigned long long>(r.metrics.frames_valid),
                static_cast<unsigned long long>(r.metrics.commands));
  }
  for (std::size_t i = 0; i < kTruth.size(); ++i)
    std::printf("[ job runner ]   weld %zu: tracking error max %.3f mm (true tool vs true targets) %.1f mm from its "
                "start; %.3f mm past an end; arc %.1f s\n",
                i + 1, o.max_error_mm[i], o.max_error_at_mm[i], o.overshoot_mm[i], o.arc_s[i]);
  EXPECT_EQ(runner.status(), JobRunner::Status::finished) << runner.error();
  EXPECT_EQ(runner.welds_finished(), 3u);
  ASSERT_EQ(runner.phases().size(), 12u);  // move, search, to_start, track per weld
  const JobStep order[] = {JobStep::move, JobStep::search, JobStep::to_start, JobStep::track};
  for (std::size_t k = 0; k < runner.phases().size(); ++k) {
    const JobPhaseReport& r = runner.phases()[k];
    EXPECT_EQ(r.weld, k / 4);
    EXPECT_EQ(r.step, order[k % 4]);
    EXPECT_EQ(r.state, PipelineState::finished) << runner.weld(r.weld).name << " " << to_string(r.step) << ": " << r.fault_detail;
    EXPECT_GT(r.metrics.frames, 10u);  // the camera ran, watched, in every phase
  }
  EXPECT_EQ(o.arc_in_moves_s, 0.0) << "the arc burned in a move or a search";
  for (std::size_t i = 0; i < kTruth.size(); ++i) {
    const Vec3 x0 = workpiece_of(kTruth[i]).curve().point(0);
    const auto found = runner.found_start(i);
    ASSERT_TRUE(found.has_value()) << "weld " << i + 1;
    const double planned_off = (runner.weld(i).planned_start_mm - x0).norm(), off = (*found - x0).norm();
    std::printf("[ job runner ]   weld %zu: start planned %.3f mm off, found %.3f mm off\n", i + 1, planned_off, off);
    EXPECT_LT(off, 0.2) << "weld " << i + 1;
  }
  {
    // Weld 1 stops at its x1 (where the controller was told, the localisation's error with
    // it), not at the plates' end 20 mm on: the tool against the tracking target there.
    const sim::Workpiece wp = workpiece_of(kTruth[0]);
    const TorchAngles torch = PipelineConfig::from_cell(c.cell).path.torch;
    const Vec3 dir = (wp.curve().point(kWeld1End) - wp.curve().point(0)).normalized();
    const Vec3 x1_target = tracking_target(wp.tool_pose_on_seam(kWeld1End), torch).translation() +
                           (*runner.weld(0).planned_end_mm - wp.curve().point(kWeld1End));
    const double along = (o.end_tool_mm[0] - x1_target).dot(dir);
    std::printf("[ job runner ]   weld 1: stopped %.3f mm from its x1 along the seam (%.1f mm short of the plates' "
                "end)\n", along, wp.curve().length() - kWeld1End);
    // The path ends on the crossing or up to its down-sampling distance (1 mm) short of it;
    // the stop itself lands a few tenths either side (-0.31 mm in Release, +0.31 mm under
    // ASan's timing). Without the weld's end it would run 20 mm on.
    EXPECT_LT(along, 1.0);
    EXPECT_GT(along, -(PipelineConfig::from_cell(c.cell).path.downsample_mm + 0.5));
  }
  for (std::size_t i = 0; i < kTruth.size(); ++i) {
    EXPECT_GT(o.arc_s[i], 5.0) << "weld " << i + 1;  // 100-120 mm at 8 mm/s, arc on
    EXPECT_LT(o.max_error_mm[i], 0.3) << "weld " << i + 1;
    EXPECT_LT(o.overshoot_mm[i], 1.5) << "weld " << i + 1;  // the stop at the plates' end
  }
  EXPECT_EQ(c.sim->welder().state(c.clock.now_s()).arc, hal::ArcState::off);
}

TEST(JobRunner, AFaultInAWeldEndsTheJobLatchedWithTheArcOff) {
  // The camera goes while weld 2 is tracked: Flag_cam latches in that phase, the arc goes
  // off, and no further phase starts.
  Cell c;
  // Weld 1 takes ~25 s with its move and search; weld 2's track runs from ~33 s to ~52 s.
  sim::Fault stop;
  stop.type = sim::FaultType::camera_disconnect;
  stop.at_s = 50;
  make_cell(c, kTruth, {stop});
  ASSERT_TRUE(c.sim);
  JobRunner runner = runner_on(c);
  (void)run(c, runner, kTruth);
  ASSERT_EQ(runner.status(), JobRunner::Status::failed) << runner.error();
  const JobPhaseReport& last = runner.phases().back();
  std::printf("[ job runner ] camera lost at 50 s: %s %s %s (%s) at %.2f s\n", runner.weld(last.weld).name.c_str(),
              to_string(last.step), to_string(last.state), last.fault_detail.c_str(), c.clock.now_s());
  EXPECT_EQ(last.weld, 1u);
  EXPECT_EQ(last.step, JobStep::track);
  EXPECT_EQ(last.state, PipelineState::fault);
  EXPECT_EQ(runner.welds_finished(), 1u);  // weld 1 only
  EXPECT_NE(last.fault_detail.find("Flag_cam"), std::string::npos) << last.fault_detail;
  ASSERT_NE(runner.pipeline(), nullptr);
  EXPECT_TRUE(runner.pipeline()->fault_latched());
  EXPECT_EQ(runner.poll(), JobRunner::Status::failed);  // nothing more starts
  runner.stop();
  EXPECT_EQ(c.sim->welder().state(c.clock.now_s()).arc, hal::ArcState::off);
  EXPECT_LT(c.sim->robot().velocity().linear_mm_s.norm(), 1e-3);
}

TEST(JobRunner, ABadPlanIsRefusedAtStartUp) {
  Cell c;
  make_cell(c, kTruth);
  ASSERT_TRUE(c.sim);
  std::vector<JobWeldPlan> bad = plans();
  bad[1].scan_direction = Vec3::Zero();
  EXPECT_THROW(JobRunner(c.cell, c.clock, c.sim->camera(), c.sim->robot(), c.sim->welder(), bad, runner_config()),
               std::invalid_argument);
  EXPECT_THROW(JobRunner(c.cell, c.clock, c.sim->camera(), c.sim->robot(), c.sim->welder(), {}, runner_config()),
               std::invalid_argument);
  bad = plans();
  bad[0].planned_end_mm = bad[0].planned_start_mm + Vec3(0.5, 0, 0);  // x1 on x0
  EXPECT_THROW(JobRunner(c.cell, c.clock, c.sim->camera(), c.sim->robot(), c.sim->welder(), bad, runner_config()),
               std::invalid_argument);
}

namespace {

/// A robot that connects but never reports where it is (a controller that does not stream).
class SilentRobot final : public hal::Robot {
 public:
  hal::StartupStatus connect() override { return hal::StartupStatus::success(); }
  bool latest_state(hal::RobotState&) const noexcept override { return false; }
  hal::CommandStatus send_twist(const hal::Twist&, double) noexcept override {
    ++commands;
    return hal::CommandStatus::ok;
  }
  hal::CommandStatus stop(double) noexcept override { return hal::CommandStatus::ok; }
  hal::RobotLink link() const noexcept override { return hal::RobotLink::connected; }
  int commands = 0;
};

}  // namespace

TEST(JobRunner, NoRobotStateToFlyFromFailsTheJobWithNothingMoved) {
  // The first move cannot be planned without the robot's pose: the job fails after
  // robot_state_timeout_s (the daemon's FAULT job_failed), no phase begun, the arc off.
  Cell c;
  make_cell(c, kTruth);
  ASSERT_TRUE(c.sim);
  SilentRobot silent;
  JobRunner runner(c.cell, c.clock, c.sim->camera(), silent, c.sim->welder(), plans(), runner_config(),
                   lockstep_starter(c.clock));
  const double t0 = c.clock.now_s();
  (void)run(c, runner, kTruth);
  std::printf("[ job runner ] no robot state: %s after %.2f s: %s\n",
              runner.status() == JobRunner::Status::failed ? "failed" : "NOT failed", c.clock.now_s() - t0,
              runner.error().c_str());
  EXPECT_EQ(runner.status(), JobRunner::Status::failed);
  EXPECT_NE(runner.error().find("weld 1: no robot state within 1.0 s"), std::string::npos) << runner.error();
  EXPECT_NEAR(c.clock.now_s() - t0, 1.0, 0.05);
  EXPECT_TRUE(runner.phases().empty());
  EXPECT_EQ(runner.pipeline(), nullptr);
  EXPECT_EQ(runner.welds_finished(), 0u);
  EXPECT_EQ(silent.commands, 0);
  EXPECT_EQ(runner.poll(), JobRunner::Status::failed);  // stays failed
  EXPECT_EQ(c.sim->welder().state(c.clock.now_s()).arc, hal::ArcState::off);
}
