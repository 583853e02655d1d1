// The Aravis Fake camera through the daemon's own pipeline (the capture thread and the
// rest, runtime::Pipeline, exactly as seamtrackd runs it on the wall clock): frames flow
// through the capture stage, and when the stream stops the supervisor latches
// camera_timeout (Flag_cam) and sends arc off and the robot's stop. The robot and the
// welder are stand-ins: an ideal robot that follows every command exactly, and a welder
// that records what it is told.
#include "aravis_camera.hpp"
#include "seamtrack/hal/factory.hpp"
#include "seamtrack/runtime/pipeline.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <mutex>
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>

namespace {

namespace cfg = seamtrack::config;
namespace hal = seamtrack::hal;
namespace rt = seamtrack::runtime;
using seamtrack::test::kMinimalCell;
using seamtrack::test::replaced;
using namespace std::chrono_literals;

// Follows the commanded twist exactly (an ideal robot): what it reports is the integral of
// what it was told, so the supervisor's expected pose agrees and only the camera matters.
class IdealRobot final : public hal::Robot {
 public:
  explicit IdealRobot(hal::Clock& c) : clock_(c) {
    pose_.translation() = seamtrack::Vec3(400, 0, 200);
  }
  hal::StartupStatus connect() override { return hal::StartupStatus::success(); }
  bool latest_state(hal::RobotState& out) const noexcept override {
    std::lock_guard lk(m_);
    const double now = clock_.now_s();
    out.sequence = ++seq_;
    out.t_s = now;
    out.base_T_tool = advanced(now);
    out.link = hal::RobotLink::connected;
    return true;
  }
  hal::CommandStatus send_twist(const hal::Twist& cmd, double t_s) noexcept override {
    std::lock_guard lk(m_);
    pose_ = advanced(t_s);
    cmd_ = cmd;
    t_ = t_s;
    return hal::CommandStatus::ok;
  }
  hal::CommandStatus stop(double t_s) noexcept override {
    stops.fetch_add(1);
    return send_twist(hal::Twist{}, t_s);
  }
  hal::RobotLink link() const noexcept override { return hal::RobotLink::connected; }
  std::atomic<int> stops{0};

 private:
  seamtrack::Transform advanced(double now) const {
    if (t_ < 0) return pose_;
    const double dt = std::max(0.0, now - t_);
    seamtrack::Transform p = pose_;
    p.translation() += cmd_.linear_mm_s * dt;
    const double w = cmd_.angular_rad_s.norm();
    if (w > 0) p.linear() = Eigen::AngleAxisd(w * dt, cmd_.angular_rad_s / w).toRotationMatrix() * pose_.linear();
    return p;
  }
  hal::Clock& clock_;
  mutable std::mutex m_;
  mutable std::uint64_t seq_ = 0;
  seamtrack::Transform pose_ = seamtrack::Transform::Identity();
  hal::Twist cmd_;
  double t_ = -1;
};

class RecordingWelder final : public hal::Welder {
 public:
  hal::StartupStatus connect() override { return hal::StartupStatus::success(); }
  hal::WelderCommandStatus arc_on(double) noexcept override {
    ons.fetch_add(1);
    return hal::WelderCommandStatus::ok;
  }
  hal::WelderCommandStatus arc_off(double) noexcept override {
    offs.fetch_add(1);
    return hal::WelderCommandStatus::ok;
  }
  hal::WelderState state(double t_s) const noexcept override {
    hal::WelderState w;
    w.t_s = t_s;
    return w;
  }
  std::atomic<int> ons{0}, offs{0};
};

cfg::CellConfig fake_pipeline_cell(int max_invalid_frames) {
  const auto r = cfg::parse_cell_config(
      replaced(kMinimalCell, "  backend: sim\n  width_px: 1536\n  height_px: 1024\n",
               "  backend: aravis\n  width_px: 1536\n  height_px: 1024\n"
               "  roi: {x_px: 0, y_px: 0, width_px: 512, height_px: 256}\n"
               "  frame_rate_hz: 50\n  exposure_us: 2000\n  frame_timeout_ms: 100\n  buffer_count: 4\n"
               "  aravis:\n    device_id: Fake_1\n    interfaces: fake\n") +
          "safety:\n  max_invalid_ms: " + std::to_string(std::min(max_invalid_frames * 20, 60000)) + "\n",  // 50 frames/s
      "fake-pipeline.yaml");
  EXPECT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors.front().to_string());
  return r.config.value_or(cfg::CellConfig{});
}

double wait_for_latch(const rt::Pipeline& p, double limit_s) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto limit = t0 + std::chrono::duration<double>(limit_s);
  while (!p.fault_latched() && std::chrono::steady_clock::now() < limit) std::this_thread::sleep_for(2ms);
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// The Fake's frames are a gray ramp, not a laser stripe. Before the seam's first point the
// pipeline is looking for the seam (the torch starts before it): frames without the joint are
// not the camera's failure; the approach's distance (approach_max_mm, 10 mm here) ends the
// search: tracking_fault no_seam_found, arc off (it never went on) and robot stop.
TEST(AravisPipeline, FakeCameraFramesFlowThroughTheCaptureStageAndNoStripeIsNoSeamFound) {
  const cfg::CellConfig cell = fake_pipeline_cell(10);
  hal::WallClock clock;
  hal::AravisCamera cam(cell, clock);
  ASSERT_TRUE(cam.open(hal::camera_settings(cell.camera))) << cam.last_error();
  ASSERT_TRUE(cam.start());
  IdealRobot robot(clock);
  RecordingWelder welder;
  rt::PipelineConfig pc = rt::PipelineConfig::from_cell(cell);
  pc.approach_max_mm = 10;  // 1.25 s of creeping at 8 mm/s
  rt::Pipeline pipeline(pc, clock, cam, robot, welder);
  rt::FreeThreads binder;
  pipeline.start(binder);
  const double after_ms = wait_for_latch(pipeline, 10.0);
  ASSERT_TRUE(pipeline.fault_latched()) << "no fault after " << after_ms << " ms";
  const rt::FaultInfo f = pipeline.fault_info();
  const rt::PipelineMetrics m = pipeline.metrics();
  pipeline.stop();
  EXPECT_EQ(f.reason, rt::SafetyFault::tracking_fault) << f.detail();
  EXPECT_EQ(pipeline.fault(), rt::PipelineFault::no_seam_found);
  EXPECT_GE(m.frames, 11u);
  EXPECT_EQ(m.frames_valid, 0u);
  EXPECT_EQ(m.grab_errors, 0u);
  EXPECT_EQ(welder.ons.load(), 0);
  EXPECT_GE(welder.offs.load(), 1);
  EXPECT_GE(robot.stops.load(), 1);
  std::printf("Fake camera through the pipeline: %llu frames, none valid -> %s after %.0f ms\n",
              static_cast<unsigned long long>(m.frames), f.name(), after_ms);
}

// With max_invalid_frames out of the way, the stream stopping is Flag_cam camera_timeout.
TEST(AravisPipeline, FakeCameraFramesFlowThroughTheCaptureStageAndAStopIsCameraTimeout) {
  const cfg::CellConfig cell = fake_pipeline_cell(10000);
  hal::WallClock clock;
  hal::AravisCamera cam(cell, clock);
  ASSERT_TRUE(cam.open(hal::camera_settings(cell.camera))) << cam.last_error();
  IdealRobot robot(clock);
  RecordingWelder welder;
  ASSERT_TRUE(cam.start());
  rt::Pipeline pipeline(rt::PipelineConfig::from_cell(cell), clock, cam, robot, welder);
  rt::FreeThreads binder;
  pipeline.start(binder);

  std::this_thread::sleep_for(1500ms);
  const rt::PipelineMetrics before = pipeline.metrics();
  EXPECT_FALSE(pipeline.fault_latched()) << pipeline.fault_info().detail();
  EXPECT_GE(before.frames, 50u) << "1.5 s at 50 Hz";
  EXPECT_EQ(before.grab_errors, 0u);
  EXPECT_EQ(before.grab_timeouts, 0u);
  EXPECT_EQ(welder.ons.load(), 0) << "no seam in the Fake's test pattern: the arc must stay off";

  cam.pause_stream_for_test();
  const double after_ms = wait_for_latch(pipeline, cell.safety.camera_timeout_s + 1.0);
  ASSERT_TRUE(pipeline.fault_latched()) << "no fault " << after_ms << " ms after the stream stopped";
  const rt::FaultInfo f = pipeline.fault_info();
  EXPECT_EQ(f.reason, rt::SafetyFault::camera_timeout) << f.detail();
  EXPECT_GE(welder.offs.load(), 1) << "arc off first";
  EXPECT_LE(f.arc_off_after_ms, 1.0);
  pipeline.stop();
  EXPECT_GE(robot.stops.load(), 1) << "the robot's stop";
  std::printf("Fake camera through the pipeline: %llu frames in 1.5 s, %llu valid; stream stopped -> %s after %.0f ms "
              "(camera_timeout_ms %.0f), arc off %.4f ms after detection\n",
              static_cast<unsigned long long>(before.frames), static_cast<unsigned long long>(before.frames_valid),
              f.name(), after_ms, cell.safety.camera_timeout_s * 1000, f.arc_off_after_ms);
}

}  // namespace
