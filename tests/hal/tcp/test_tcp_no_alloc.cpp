// The steady-state calls of the tcp robot (latest_state, send_twist, stop, link,
// set_digital_out, digital_in/out, last_error) make no heap allocation: counted on the
// calling thread by a replacement operator new (this executable only).
#include "seamtrack/hal/tcp_robot.hpp"

#include "fake_controller.hpp"

#include <gtest/gtest.h>

#include <string>

#include "alloc_counter.hpp"

namespace {
using seamtrack::test::t_alloc_armed;
using seamtrack::test::t_alloc_count;
}  // namespace

namespace {

using seamtrack::test::FakeController;

TEST(TcpRobotNoAlloc, SteadyStateCallsDoNotAllocate) {
#if !SEAMTRACK_ALLOC_COUNTING
  GTEST_SKIP() << "the sanitizer replaces operator new";
#endif
  // The counter counts (a string that does not fit the small-string buffer allocates).
  t_alloc_count = 0;
  t_alloc_armed = true;
  { const std::string probe(100, 'x'); }
  t_alloc_armed = false;
  ASSERT_GT(t_alloc_count, 0);
  for (const auto d : {seamtrack::config::TcpDialect::ur, seamtrack::config::TcpDialect::generic}) {
    FakeController fake(d == seamtrack::config::TcpDialect::ur ? FakeController::Dialect::ur
                                                               : FakeController::Dialect::generic);
    seamtrack::hal::TcpRobotSettings s;
    s.dialect = d;
    s.host = "127.0.0.1";
    s.port = s.state_port = fake.port();
    s.cycle_s = 0.005;
    s.state_timeout_s = 0.2;
    s.connect_timeout_s = 3;
    seamtrack::hal::WallClock clock;
    seamtrack::hal::TcpRobot robot(s, clock);
    const auto c = robot.connect();
    ASSERT_TRUE(c.ok) << c.message;
    seamtrack::hal::RobotState st;
    seamtrack::hal::Twist tw;
    tw.linear_mm_s = seamtrack::Vec3(1, 2, 3);
    bool v = false;
    long n = 0;
    for (int i = 0; i < 200; ++i) {
      t_alloc_armed = true;
      t_alloc_count = 0;
      robot.latest_state(st);
      robot.send_twist(tw, clock.now_s());
      (void)robot.link();
      (void)robot.last_error();
      if (i % 50 == 0) robot.stop(clock.now_s());
      if (i % 20 == 0) robot.set_digital_out(1, (i / 20) % 2 == 0, clock.now_s());
      robot.digital_in(0, v);
      robot.digital_out(1, v);
      n += t_alloc_count;
      t_alloc_armed = false;
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
    EXPECT_EQ(n, 0) << seamtrack::config::to_string(d);
  }
}

}  // namespace
