// Steady-state paths make no heap allocation: the global operator new is replaced to count
// allocations while a scope is armed (alloc_counter.hpp; under ASan/TSan these tests skip,
// they run in the normal build).
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/core/waypoint_move.hpp"
#include "seamtrack/extract/extractor.hpp"
#include "seamtrack/runtime/extraction.hpp"
#include "seamtrack/runtime/pipeline.hpp"
#include "seamtrack/runtime/supervisor.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <array>

#include "alloc_counter.hpp"

namespace {

using seamtrack::test::sim_cell;
}  // namespace

namespace {

using Armed = seamtrack::test::AllocScope;

using namespace seamtrack;

sim::Scenario scenario(config::JointType joint, double spatter) {
  sim::Scenario s;
  s.seed = 5;
  s.workpiece.joint = joint;
  s.workpiece.groove_angle_rad = joint == config::JointType::fillet ? M_PI / 2 : M_PI / 3;
  s.workpiece.root_gap_mm = joint == config::JointType::butt ? 1.0 : 0.5;
  s.workpiece.thickness_mm = 5;
  s.workpiece.seam_points_mm = {Vec3(400, -120, 200), Vec3(410, 0, 205), Vec3(400, 130, 210)};
  s.imaging.spatter = spatter;
  s.imaging.arc_glare = spatter;
  s.imaging.arc_light = sim::ArcLight::always;  // the welder stays off here: spatter and glare anyway
  s.robot.start_s_mm = 0;                        // the camera on the seam from the first frame
  s.imaging.pixel_noise = 3;
  s.imaging.corrupt_frame_ratio = 0.05;
  return s;
}

}  // namespace

TEST(NoAlloc, SimulatedCameraAndExtractionInSteadyState) {
  if (!SEAMTRACK_ALLOC_COUNTING) GTEST_SKIP() << "allocation counting is off under sanitizers";
  for (auto joint : {config::JointType::v_groove, config::JointType::fillet, config::JointType::lap,
                     config::JointType::butt}) {
    const config::CellConfig cfg = sim_cell();
    hal::ManualClock clock(0);
    std::string err;
    auto cell = sim::SimCell::create(cfg, scenario(joint, 0.5), clock, err);
    ASSERT_TRUE(cell) << err;
    hal::Camera& cam = cell->camera();
    ASSERT_TRUE(cam.open(hal::CameraSettings{0, 0, cfg.camera.width_px, cfg.camera.height_px, 0, 0, 30, false}));
    ASSERT_TRUE(cam.start());
    hal::Image8 img(cfg.camera.width_px, cfg.camera.height_px);
    extract::Extractor x(runtime::to_extract_joint(joint), img.width, img.height, {}, cfg.calibration.sensor_model());
    hal::FrameMeta meta;
    // Warm-up: the first frames (cold search, first tracking) may touch lazily built state.
    for (int i = 0; i < 5; ++i) {
      ASSERT_EQ(cam.grab(clock.now_s() + 1, img, meta), hal::CameraStatus::ok);
      x.process(GrayView{img.data(), img.width, img.height, img.stride});
    }
    int valid = 0;
    long allocs = 0;
    {
      Armed armed;
      for (int i = 0; i < 60; ++i) {
        if (cam.grab(clock.now_s() + 1, img, meta) != hal::CameraStatus::ok) break;
        valid += x.process(GrayView{img.data(), img.width, img.height, img.stride}).valid ? 1 : 0;
        // Frames the tracker loses go back to a cold search: that path is covered too.
        if (i == 30) x.reset();
      }
      allocs = armed.count();
    }
    EXPECT_EQ(allocs, 0) << config::to_string(joint) << ": heap allocations in 60 steady-state frames";
    // Enough valid frames that the accepting path ran in steady state too (accuracy is tested
    // elsewhere). Under this glare (0.5) the butt extractor refuses about 4 frames in 10 at
    // the seam start (docs/extraction.md, known limits); none of them wrongly.
    EXPECT_GE(valid, 30) << config::to_string(joint);
  }
}

TEST(NoAlloc, SupervisorStepInSteadyStateAndAtAFault) {
  if (!SEAMTRACK_ALLOC_COUNTING) GTEST_SKIP() << "allocation counting is off under sanitizers";
  runtime::SupervisorConfig c = runtime::SupervisorConfig::from_cell(sim_cell());
  runtime::SupervisorLogic s(c);  // the flight recorder is allocated here
  runtime::SupervisorInputs in;
  in.phase = runtime::JobPhase::tracking;
  in.have_frame = in.have_state = in.have_command = true;
  in.cmd_linear_mm_s = Vec3(8, 0, 0);
  long allocs = 0;
  int faults = 0;
  {
    Armed armed;
    // More cycles than the flight recorder holds (it wraps), then a deviation.
    for (int k = 0; k < 6000; ++k) {
      const double t = 0.004 * k;
      in.now_s = t;
      in.last_frame_s = t;
      in.state_t_s = t;
      in.state_sequence = static_cast<std::uint64_t>(k + 1);
      in.tool.translation() = Vec3(8 * t, k == 5999 ? 20.0 : 0.0, 0);
      for (double& b : in.beat_s) b = t;
      faults += s.step(in) != runtime::SafetyFault::none ? 1 : 0;
    }
    allocs = armed.count();
  }
  EXPECT_EQ(allocs, 0) << "heap allocations in supervisor cycles";
  EXPECT_EQ(faults, 1);
}

// The move between welds (WaypointMove): start() and every step() of a whole flight, with
// the settling at the end, allocate nothing (the buffer and both laws are built up front).
TEST(NoAlloc, WaypointMoveStartAndSteps) {
  if (!SEAMTRACK_ALLOC_COUNTING) GTEST_SKIP() << "allocation counting is off under sanitizers";
  VelocityLawConfig law;
  WaypointMove m(law, WaypointMoveConfig{}, 8);
  const std::array<Transform, 3> wps = {make_transform(Mat3::Identity(), Vec3(0, 0, 40)),
                                        make_transform(rot_z(1.0), Vec3(150, 80, 40)),
                                        make_transform(rot_z(1.0), Vec3(150, 80, 10))};
  long allocs = 0;
  MoveStatus st = MoveStatus::idle;
  {
    Armed armed;
    Transform tool = Transform::Identity();
    Twist prev;  // a robot one cycle late: the command of the previous cycle is integrated
    m.start(wps);
    const double dt = 1.0 / law.control_rate_hz;
    for (int k = 1; k < 20000 && (st = m.status()) != MoveStatus::arrived && st != MoveStatus::failed; ++k) {
      const double t = k * dt;
      tool.translation() += prev.linear_mm_s * dt;
      const Vec3 w = prev.angular_rad_s * dt;
      if (w.norm() > 0) tool.linear() = (Eigen::AngleAxisd(w.norm(), w.normalized()) * tool.linear()).eval();
      m.step(tool, t, t, prev);
    }
    allocs = armed.count();
  }
  EXPECT_EQ(allocs, 0) << "heap allocations in a waypoint move";
  EXPECT_EQ(m.status(), MoveStatus::arrived);
}

TEST(NoAlloc, MotionStageFlyingAMove) {
  // The motion thread's stage in a move (PipelineConfig::move_waypoints): every cycle from
  // MOVING to FINISHED, path messages arriving meanwhile (dropped), without an allocation.
  if (!SEAMTRACK_ALLOC_COUNTING) GTEST_SKIP() << "allocation counting is off under sanitizers";
  runtime::PipelineConfig pc = runtime::PipelineConfig::from_cell(sim_cell());
  pc.move_waypoints = {make_transform(Mat3::Identity(), Vec3(0, 0, 40)), make_transform(rot_z(0.5), Vec3(120, 60, 40))};
  runtime::MotionStage m(pc);
  runtime::SpscQueue<runtime::PathMsg> in(16);
  hal::RobotState st;
  st.link = hal::RobotLink::connected;
  long allocs = 0;
  {
    Armed armed;
    Twist prev;
    const double dt = 1.0 / pc.law.control_rate_hz;
    for (int k = 1; k < 20000 && m.state() == runtime::PipelineState::moving; ++k) {
      const double t = k * dt;
      st.t_s = t;
      ++st.sequence;
      st.base_T_tool.translation() += prev.linear_mm_s * dt;
      const Vec3 w = prev.angular_rad_s * dt;
      if (w.norm() > 0) st.base_T_tool.linear() = (Eigen::AngleAxisd(w.norm(), w.normalized()) * st.base_T_tool.linear()).eval();
      if (k % 8 == 0) (void)in.try_push(runtime::PathMsg{});
      runtime::CycleSample sample;
      std::int64_t proc = 0;
      prev = m.cycle(t, &st, in, sample, proc);
    }
    allocs = armed.count();
  }
  EXPECT_EQ(allocs, 0) << "heap allocations in a move";
  EXPECT_EQ(m.state(), runtime::PipelineState::finished);
}

TEST(NoAlloc, MotionStageSearchingForTheStart) {
  // The motion thread's stage in the start-point search (PipelineConfig::search): every cycle
  // from SEARCHING to FINISHED, a search sample every 8 cycles (no stripe before s = 5 mm,
  // a long one from there, seam points on the line), without an allocation.
  if (!SEAMTRACK_ALLOC_COUNTING) GTEST_SKIP() << "allocation counting is off under sanitizers";
  runtime::PipelineConfig pc = runtime::PipelineConfig::from_cell(sim_cell());
  pc.search = runtime::SearchPhaseConfig{};
  runtime::MotionStage m(pc);
  runtime::SpscQueue<runtime::PathMsg> in(16);
  hal::RobotState st;
  st.link = hal::RobotLink::connected;
  const Transform tool_T_cam = pc.cell.calibration.tool_T_camera;
  const double s0 = tool_T_cam.translation().x();  // the camera origin's s at the start
  long allocs = 0;
  {
    Armed armed;
    Twist prev;
    const double dt = 1.0 / pc.law.control_rate_hz;
    for (int k = 1; k < 20000 && m.state() == runtime::PipelineState::searching; ++k) {
      const double t = k * dt;
      st.t_s = t;
      ++st.sequence;
      st.base_T_tool.translation() += prev.linear_mm_s * dt;
      if (k % 8 == 0) {
        runtime::PathMsg s;
        s.kind = runtime::PathMsg::kSample;
        s.s_mm = (st.base_T_tool * tool_T_cam).translation().x();
        const double x = s.s_mm - s0;
        s.length_px = x < 5 ? 0 : 600;
        s.seam_valid = x > 5;
        s.seam_mm = Vec3(x + 20, 0, 15);
        (void)in.try_push(s);
      }
      runtime::CycleSample sample;
      std::int64_t proc = 0;
      prev = m.cycle(t, &st, in, sample, proc);
    }
    allocs = armed.count();
  }
  EXPECT_EQ(allocs, 0) << "heap allocations in a search";
  EXPECT_EQ(m.state(), runtime::PipelineState::finished);
  EXPECT_EQ(m.search_result().status, StartSearchStatus::found);
  EXPECT_TRUE(m.search_result().fitted);
}
