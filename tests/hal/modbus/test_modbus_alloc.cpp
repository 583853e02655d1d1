// Steady state of the modbus robot and welder makes no heap allocation (C++ operator new,
// counted in this test executable while a scope is armed; the I/O threads run inside the
// scope too). libmodbus is C: its request functions build requests and replies on the
// stack; (re)connecting (getaddrinfo) allocates and is not steady state.
#include "modbus_test_support.hpp"

#include "seamtrack/hal/backend_factories.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "alloc_counter.hpp"

namespace seamtrack {
namespace {

TEST(ModbusAlloc, SteadyStateOfRobotAndWelderAllocatesNothing) {
#if !SEAMTRACK_ALLOC_COUNTING
  GTEST_SKIP() << "the sanitizer replaces operator new";
#endif
  test::FakePlc plc({"--fault", "120", "--enable-coil", "5"});
  ASSERT_TRUE(plc.ok());
  const config::CellConfig cell =
      test::modbus_cell(plc.port(), "    fault_register: 120\n    enable_coil: 5\n",
                        "    arc_fault_input: 1\n    arc_established_input: 2\n    fault_register: 130\n"
                        "    heartbeat_register: 131\n");
  hal::WallClock clock;
  std::string error;
  auto robot = hal::make_modbus_robot(cell, clock, error);
  auto welder = hal::make_modbus_welder(cell, clock, error);
  ASSERT_TRUE(robot && welder) << error;
  ASSERT_TRUE(robot->connect().ok);
  ASSERT_TRUE(welder->connect().ok);
  test::Client c(plc.port());
  ASSERT_TRUE(c.ok());
  long count = 0;
  int states = 0;
  {
    seamtrack::test::alloc_count = 0;
    seamtrack::test::alloc_armed = true;
    hal::RobotState st;
    const double t0 = clock.now_s();
    for (int k = 0; k < 150; ++k) {  // 0.6 s at 250 Hz, with an arc, a stop, errors
      const double now = clock.now_s();
      if (robot->latest_state(st)) ++states;
      hal::Twist tw;
      tw.linear_mm_s = Vec3(5, 0, 0);
      (void)robot->send_twist(tw, now);
      (void)robot->link();
      (void)robot->last_error();
      if (k == 20) (void)welder->arc_on(now);
      if (k == 60) (void)robot->stop(now);
      if (k == 80) (void)welder->arc_off(now);
      if (k == 90) tw.linear_mm_s.x() = std::nan("");
      // The PLC drops and restores the enable, the robot and the power source report faults
      // (libmodbus writes of the test's client: no operator new).
      if (k == 30) (void)c.write_coil(5, false);
      if (k == 45) (void)c.write_coil(5, true);
      if (k == 100) (void)c.write_reg(120, 9);
      if (k == 110) (void)c.write_reg(1000, 1);
      if (k == 120) (void)c.write_reg(120, 0);
      if (k == 130) (void)c.write_reg(1000, 0);
      (void)robot->send_twist(tw, now);
      (void)welder->state(now);
      (void)welder->last_error();
      clock.sleep_until(t0 + (k + 1) * 0.004);
    }
    seamtrack::test::alloc_armed = false;
    count = seamtrack::test::alloc_count.load();
  }
  EXPECT_EQ(count, 0);
  EXPECT_GT(states, 100);
}

}  // namespace
}  // namespace seamtrack
