// The SocketCAN welder's steady state makes no heap allocation (operator new counted on
// every thread of this test executable while the scope is armed, the welder's I/O thread too).
#include "seamtrack/hal/socketcan.hpp"
#include "socketcan_test_support.hpp"

#include <gtest/gtest.h>

#include "alloc_counter.hpp"

namespace {

namespace cfg = seamtrack::config;
namespace hal = seamtrack::hal;
namespace can = seamtrack::hal::can;
using namespace std::chrono_literals;
using namespace seamtrack::test::socketcan;

TEST(SocketCanAlloc, SteadyStateAllocatesNothing) {
#if !SEAMTRACK_ALLOC_COUNTING
  GTEST_SKIP() << "the sanitizer replaces operator new";
#endif
  // The motion and supervisor threads' calls, and the welder's own I/O thread (heartbeats,
  // status frames, a fault and its clearing), for 0.4 s: no heap allocation on any thread.
  const cfg::SocketCanWelderConfig c = can_config();
  hal::WallClock clock;
  Bus bus;
  FakePowerSource psu(c, bus.theirs);
  can::SocketCanWelder w(c, clock, bus.ours);
  ASSERT_TRUE(w.connect()) << w.last_error();
  std::this_thread::sleep_for(20ms);
  long count = 0;
  {
    seamtrack::test::AllocScope scope;
    const double t0 = clock.now_s();
    for (int k = 0; k < 100; ++k) {  // 0.4 s at 250 Hz
      const double now = clock.now_s();
      if (k == 10) (void)w.arc_on(now);
      if (k == 40) psu.fault = true;
      if (k == 60) (void)w.arc_off(now);
      if (k == 70) psu.fault = false;
      (void)w.state(now);
      (void)w.last_error();
      clock.sleep_until(t0 + (k + 1) * 0.004);
    }
    count = scope.count();
  }
  EXPECT_EQ(count, 0);
  EXPECT_GT(w.counters().status.load(), 40u);
}

}  // namespace
