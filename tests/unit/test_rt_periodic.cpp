#include "seamtrack/runtime/periodic.hpp"

#include "seamtrack/hal/clock.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

using seamtrack::hal::ManualClock;
using seamtrack::hal::WallClock;
using seamtrack::runtime::PeriodicLoop;

TEST(RtPeriodicLoop, AbsoluteDeadlinesDoNotDrift) {
  ManualClock clock(2.0);
  PeriodicLoop loop(clock, 0.004);
  loop.start();
  for (std::uint64_t k = 1; k <= 100000; ++k) {
    const auto tick = loop.wait_next();
    ASSERT_EQ(tick.cycle, k);
    ASSERT_EQ(tick.deadline_s, 2.0 + static_cast<double>(k) * 0.004);  // computed from k, exactly
    ASSERT_EQ(clock.now_s(), tick.deadline_s);
    ASSERT_FALSE(tick.overrun);
  }
  EXPECT_EQ(loop.overruns(), 0u);
  EXPECT_EQ(loop.skipped(), 0u);
  EXPECT_EQ(loop.cycles(), 100000u);
}

TEST(RtPeriodicLoop, CountsOverrunsAndSkipsMissedCycles) {
  ManualClock clock(0.0);
  PeriodicLoop loop(clock, 0.01);
  loop.start(0.0);
  auto tick = loop.wait_next();
  EXPECT_EQ(tick.cycle, 1u);
  clock.advance_to(0.035);  // cycle 1 runs until 35 ms: deadlines 20 and 30 ms are missed
  tick = loop.wait_next();
  EXPECT_TRUE(tick.overrun);
  EXPECT_EQ(tick.skipped, 2u);
  EXPECT_EQ(tick.cycle, 4u);
  EXPECT_EQ(tick.deadline_s, loop.deadline(4));
  EXPECT_EQ(clock.now_s(), loop.deadline(4));
  clock.advance_to(loop.deadline(5));  // ends exactly at the next deadline: not an overrun
  tick = loop.wait_next();
  EXPECT_FALSE(tick.overrun);
  EXPECT_EQ(tick.cycle, 5u);
  clock.advance_to(loop.deadline(6) + 1e-9);  // just after: overrun, nothing to skip but cycle 6
  tick = loop.wait_next();
  EXPECT_TRUE(tick.overrun);
  EXPECT_EQ(tick.skipped, 1u);
  EXPECT_EQ(tick.cycle, 7u);
  EXPECT_EQ(loop.overruns(), 2u);
  EXPECT_EQ(loop.skipped(), 3u);
}

// The real clock: one cycle sleeps 35 ms in a 10 ms loop. Bounded to ~0.1 s of wall time.
TEST(RtPeriodicLoop, WallClockCountsAnOverrunWhenACycleSleepsTooLong) {
  WallClock clock;
  PeriodicLoop loop(clock, 0.010);
  loop.start();
  bool saw = false;
  for (int i = 0; i < 6; ++i) {
    if (i == 2) std::this_thread::sleep_for(std::chrono::milliseconds(35));
    const auto tick = loop.wait_next();
    if (i == 2) {
      EXPECT_TRUE(tick.overrun);
      EXPECT_GE(tick.skipped, 3u);
      saw = tick.overrun;
    }
    EXPECT_GE(clock.now_s(), tick.deadline_s);
  }
  EXPECT_TRUE(saw);
  EXPECT_GE(loop.overruns(), 1u);  // more only if this machine is badly overloaded
  EXPECT_GE(loop.skipped(), 3u);
  RecordProperty("max_late_us", static_cast<int>(loop.max_late_s() * 1e6));
}
