// The done-when: the daemon's motion stage (runtime::MotionStage, as the motion
// thread runs it) streams for 3 s on the wall clock at the control rate through the modbus
// robot to pymodbus playing the robot, and the pose read back follows the commanded motion.
#include "modbus_test_support.hpp"

#include "seamtrack/hal/backend_factories.hpp"
#include "seamtrack/runtime/pipeline.hpp"
#include "seamtrack/runtime/spsc_queue.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <memory>

namespace seamtrack {
namespace {

using runtime::PipelineState;

TEST(ModbusMotion, MotionStageStreamsAStraightSeamAndThePoseReadBackFollows) {
  test::FakePlc plc({"--pose0", "500,0,300,0,0,0"});
  ASSERT_TRUE(plc.ok()) << "fake_plc.py did not start (/usr/bin/python3 with pymodbus)";
  const config::CellConfig cell = test::modbus_cell(plc.port());
  hal::WallClock clock;
  std::string error;
  auto robot = hal::make_modbus_robot(cell, clock, error);
  ASSERT_NE(robot, nullptr) << error;
  const hal::StartupStatus s = robot->connect();
  ASSERT_TRUE(s.ok) << s.message;

  const runtime::PipelineConfig cfg = runtime::PipelineConfig::from_cell(cell);
  runtime::MotionStage motion(cfg);
  runtime::SpscQueue<runtime::PathMsg> q(256);
  const double rate = cfg.law.control_rate_hz;  // tracking.control_rate_hz (250 Hz)
  const double dt = 1.0 / rate;
  const double run_s = 3.0;

  hal::RobotState st;
  ASSERT_GE(test::wait_for([&] { return robot->latest_state(st); }, 1.0), 0);
  const Vec3 start = st.base_T_tool.translation();

  // The planner's part: a straight seam along +x from the start, path points 1 mm apart,
  // released up to look_ahead_mm ahead of the measured tool, stamped now (fresh).
  int next_point = 0;
  auto feed = [&](double now, double measured_x) {
    while (next_point <= static_cast<int>(measured_x - start.x() + cell.tracking.look_ahead_mm)) {
      runtime::PathMsg m;
      m.point.s_mm = next_point;
      m.point.t_s = now;
      m.point.target = Transform::Identity();
      m.point.target.translation() = start + Vec3(next_point, 0, 0);
      m.point.path = m.point.target;
      if (!q.try_push(m)) break;
      ++next_point;
    }
  };

  Vec3 commanded = Vec3::Zero();  // integrated commanded displacement
  Vec3 last_cmd = Vec3::Zero();
  double last_t = -1, max_dev = 0, sum_dev = 0;
  int cycles = 0, not_ok = 0, n_dev = 0, overruns = 0;
  bool reached_tracking = false;
  const double t0 = clock.now_s();
  for (int k = 0; k < static_cast<int>(run_s * rate); ++k) {
    const double now = clock.now_s();
    const bool have = robot->latest_state(st);
    if (have) feed(now, st.base_T_tool.translation().x());
    if (last_t >= 0) commanded += last_cmd * (now - last_t);
    runtime::CycleSample sample;
    std::int64_t proc = -1;
    const Twist cmd = motion.cycle(now, have ? &st : nullptr, q, sample, proc);
    hal::Twist out;
    out.linear_mm_s = cmd.linear_mm_s;
    out.angular_rad_s = cmd.angular_rad_s;
    if (robot->send_twist(out, now) != hal::CommandStatus::ok) ++not_ok;
    last_cmd = cmd.linear_mm_s;
    last_t = now;
    ++cycles;
    reached_tracking = reached_tracking || motion.state() == PipelineState::tracking;
    if (have && k > 0) {
      // The robot runs a few cycles behind (I/O cycle 8 ms + the fake robot's 4 ms + the read
      // back): measured vs commanded, both as displacements from the start.
      const double dev = (st.base_T_tool.translation() - start - commanded).norm();
      max_dev = std::max(max_dev, dev);
      sum_dev += dev;
      ++n_dev;
    }
    const double next = t0 + (k + 1) * dt;
    if (clock.now_s() > next) ++overruns;
    clock.sleep_until(next);
  }
  const double elapsed = clock.now_s() - t0;
  commanded += last_cmd * (clock.now_s() - last_t);
  ASSERT_EQ(robot->stop(clock.now_s()), hal::CommandStatus::ok);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));  // settle
  ASSERT_TRUE(robot->latest_state(st));
  const Vec3 measured = st.base_T_tool.translation() - start;
  const double final_err = (measured - commanded).norm();
  std::printf("motion: %d cycles in %.3f s (%.0f Hz, %d overruns), state %s, commanded [%.3f %.3f %.3f] mm, "
              "measured [%.3f %.3f %.3f] mm, final |error| %.3f mm (%.2f %%), during the run max %.3f mm, "
              "mean %.3f mm\n",
              cycles, elapsed, cycles / elapsed, overruns, runtime::to_string(motion.state()), commanded.x(),
              commanded.y(), commanded.z(), measured.x(), measured.y(), measured.z(), final_err,
              100 * final_err / std::max(commanded.norm(), 1e-9), max_dev, sum_dev / std::max(n_dev, 1));
  EXPECT_EQ(not_ok, 0) << robot->last_error();
  EXPECT_TRUE(reached_tracking);
  EXPECT_NE(motion.state(), PipelineState::fault) << runtime::to_string(motion.fault());
  // 10 mm/s for 3 s, less the approach's acceleration: well over 20 mm along +x.
  EXPECT_GT(commanded.x(), 20.0);
  EXPECT_LT(std::abs(commanded.y()) + std::abs(commanded.z()), 0.5);
  // The pose read back follows: at the end within 0.3 mm (1 %), during the run within the
  // lag of a few cycles at 10 mm/s (1.0 mm).
  EXPECT_LT(final_err, 0.3);
  EXPECT_LT(max_dev, 1.0);
}

}  // namespace
}  // namespace seamtrack
