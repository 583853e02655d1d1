#include "seamtrack/runtime/lockstep_clock.hpp"

#include "seamtrack/runtime/periodic.hpp"
#include "seamtrack/runtime/spsc_queue.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <limits>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

using namespace seamtrack::runtime;
using namespace std::chrono_literals;

namespace {

#if defined(__SANITIZE_THREAD__) || defined(__SANITIZE_ADDRESS__)
constexpr double kWallBudgetS = 20.0;  // sanitizers slow every hand-over down
#else
constexpr double kWallBudgetS = 1.0;
#endif

double wall_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Expected wake-ups of a loop started at 0: k * period for k >= 1 while <= end.
std::vector<double> expected_wakeups(double period, double end) {
  std::vector<double> v;
  for (std::uint64_t k = 1;; ++k) {
    const double t = 0.0 + static_cast<double>(k) * period;
    if (t > end) break;
    v.push_back(t);
  }
  return v;
}

// A periodic participant: wakes on its loop until `end`, recording the time of each wake-up.
void periodic_body(LockstepClock& clock, LockstepClock::Reservation r, double period, double end,
                   std::vector<double>& wakes, std::vector<std::pair<int, double>>* log, int who) {
  ScopedParticipant p(std::move(r));
  PeriodicLoop loop(clock, period);
  loop.start(0.0);
  while (!clock.stopped() && loop.deadline(loop.cycle() + 1) <= end) {
    const auto tick = loop.wait_next();
    wakes.push_back(clock.now_s());
    if (log != nullptr) log->emplace_back(who, clock.now_s());  // only one participant runs at a time
    EXPECT_EQ(clock.now_s(), tick.deadline_s);
    EXPECT_FALSE(tick.overrun);
  }
}

}  // namespace

TEST(RtLockstepClock, TwoPeriodicThreadsRunTenSimulatedSecondsFast) {
  LockstepClock clock(0.0);
  LockstepWatchdog watchdog(clock, 5s);
  std::vector<double> fast, slow;
  const double t0 = wall_s();
  auto r_fast = clock.reserve("fast-4ms");
  auto r_slow = clock.reserve("slow-33.3ms");
  std::thread a(periodic_body, std::ref(clock), std::move(r_fast), 0.004, 10.0, std::ref(fast), nullptr, 0);
  std::thread b(periodic_body, std::ref(clock), std::move(r_slow), 0.0333, 10.0, std::ref(slow), nullptr, 1);
  a.join();
  b.join();
  const double wall = wall_s() - t0;
  EXPECT_FALSE(watchdog.tripped()) << watchdog.report();
  const auto want_fast = expected_wakeups(0.004, 10.0);
  const auto want_slow = expected_wakeups(0.0333, 10.0);
  EXPECT_EQ(want_fast.size(), 2500u);
  EXPECT_EQ(want_slow.size(), 300u);
  EXPECT_EQ(fast, want_fast);  // exact times, bit for bit
  EXPECT_EQ(slow, want_slow);
  EXPECT_LT(wall, kWallBudgetS) << "10 simulated seconds took " << wall << " s of wall time";
  RecordProperty("wall_ms", static_cast<int>(wall * 1000));
  EXPECT_EQ(clock.participants(), 0u);
}

TEST(RtLockstepClock, EqualDeadlinesWakeInRegistrationOrderOneAtATime) {
  LockstepClock clock(0.0);
  LockstepWatchdog watchdog(clock, 5s);
  std::vector<double> wa, wb;
  std::vector<std::pair<int, double>> log;
  auto r_b = clock.reserve("b-500ms");  // registered first
  auto r_a = clock.reserve("a-250ms");
  // Start the later-registered thread first: registration order must still win.
  std::thread ta(periodic_body, std::ref(clock), std::move(r_a), 0.25, 2.0, std::ref(wa), &log, 1);
  std::this_thread::sleep_for(5ms);
  std::thread tb(periodic_body, std::ref(clock), std::move(r_b), 0.5, 2.0, std::ref(wb), &log, 0);
  ta.join();
  tb.join();
  ASSERT_FALSE(watchdog.tripped()) << watchdog.report();
  const std::vector<std::pair<int, double>> want = {{1, 0.25}, {0, 0.5},  {1, 0.5},  {1, 0.75}, {0, 1.0}, {1, 1.0},
                                                    {1, 1.25}, {0, 1.5},  {1, 1.5},  {1, 1.75}, {0, 2.0}, {1, 2.0}};
  EXPECT_EQ(log, want);
}

namespace {

struct Item {
  std::uint64_t seq = 0;
  double t_s = 0;
};

struct RunResult {
  std::vector<std::tuple<double, std::uint64_t, double>> received;  // (consumer time, seq, stamp)
  std::uint64_t dropped = 0;
  std::uint64_t produced = 0;
  std::uint64_t left = 0;  // still queued at the end
  bool operator==(const RunResult&) const = default;
};

// Producer every 1/256 s into a queue of 7, consumer draining every 1/32 s (8 producer
// periods, so 8 items arrive per consumer period and one is dropped): the two meet at every
// consumer deadline, and who goes first there decides whether the item stamped at that
// instant is received at once or one period later. Registration order decides, so the
// result is fixed for each order.
RunResult run_pipeline(bool producer_first) {
  LockstepClock clock(0.0);
  LockstepWatchdog watchdog(clock, 5s);
  SpscQueue<Item> q(7);
  RunResult res;
  constexpr double kEnd = 2.0;
  auto producer = [&](LockstepClock::Reservation r) {
    ScopedParticipant p(std::move(r));
    PeriodicLoop loop(clock, 1.0 / 256);
    loop.start(0.0);
    for (;;) {
      if (q.try_push(Item{res.produced, clock.now_s()})) {
      }
      ++res.produced;
      if (loop.deadline(loop.cycle() + 1) > kEnd || clock.stopped()) break;
      loop.wait_next();
    }
  };
  auto consumer = [&](LockstepClock::Reservation r) {
    ScopedParticipant p(std::move(r));
    PeriodicLoop loop(clock, 1.0 / 32);
    loop.start(0.0);
    for (;;) {
      Item it;
      while (q.try_pop(it)) res.received.emplace_back(clock.now_s(), it.seq, it.t_s);
      if (loop.deadline(loop.cycle() + 1) > kEnd || clock.stopped()) break;
      loop.wait_next();
    }
  };
  LockstepClock::Reservation rp, rc;
  if (producer_first) {
    rp = clock.reserve("producer");
    rc = clock.reserve("consumer");
  } else {
    rc = clock.reserve("consumer");
    rp = clock.reserve("producer");
  }
  std::thread tc(consumer, std::move(rc));
  std::thread tp(producer, std::move(rp));
  tc.join();
  tp.join();
  EXPECT_FALSE(watchdog.tripped()) << watchdog.report();
  res.dropped = q.dropped();
  res.left = q.size_approx();
  return res;
}

}  // namespace

TEST(RtLockstepClock, ProducerConsumerThroughSpscQueueIsRepeatable) {
  std::vector<RunResult> by_order;
  for (bool producer_first : {true, false}) {
    const RunResult first = run_pipeline(producer_first);
    for (int run = 1; run < 5; ++run) {
      EXPECT_EQ(run_pipeline(producer_first), first) << "run " << run << ", producer_first " << producer_first;
    }
    EXPECT_EQ(first.produced, 513u);  // t = 0, 1/256, ..., 2.0
    EXPECT_EQ(first.received.size() + first.dropped + first.left, first.produced);
    EXPECT_EQ(first.dropped, 64u);  // one per consumer period
    // Which item of each consumer period is dropped depends on who goes first at the
    // meeting: producer first, the one stamped at the consumer's deadline (seq 8k) finds the
    // queue full; consumer first, the one just before it (seq 8k - 1).
    std::vector<bool> got(first.produced, false);
    for (const auto& [t_recv, seq, stamp] : first.received) got[seq] = true;
    std::size_t missing = 0, expected_kind = 0;
    for (std::uint64_t seq = 0; seq < first.produced - first.left; ++seq) {
      if (got[seq]) continue;
      ++missing;
      expected_kind += (seq % 8 == (producer_first ? 0u : 7u)) ? 1u : 0u;
    }
    EXPECT_EQ(missing, 64u);
    EXPECT_EQ(expected_kind, 64u) << "producer_first " << producer_first;
    by_order.push_back(first);
  }
  EXPECT_NE(by_order[0], by_order[1]);
}

TEST(RtLockstepClock, StopReleasesBlockedParticipantsAndObservers) {
  LockstepClock clock(0.0);
  std::atomic<int> returned{0};
  std::atomic<bool> participant_sleeping{false};
  auto r = clock.reserve("sleeper");
  std::thread participant([&, r = std::move(r)]() mutable {
    ScopedParticipant p(std::move(r));
    participant_sleeping.store(true);
    clock.sleep_until(std::numeric_limits<double>::infinity());  // never due: only stop() ends it
    clock.sleep_until(1e9);  // after stop: returns at once
    returned.fetch_add(1);
  });
  std::thread observer([&] {
    clock.sleep_until(5.0);  // an observer: time cannot get there
    returned.fetch_add(1);
  });
  while (!participant_sleeping.load()) std::this_thread::sleep_for(1ms);
  std::this_thread::sleep_for(20ms);
  EXPECT_EQ(returned.load(), 0);
  EXPECT_NE(clock.describe().find("#0 sleeper: blocked until inf s"), std::string::npos) << clock.describe();
  clock.stop();
  participant.join();
  observer.join();
  EXPECT_EQ(returned.load(), 2);
  EXPECT_TRUE(clock.stopped());
  EXPECT_EQ(clock.now_s(), 0.0);
}

TEST(RtLockstepClock, ObserversWaitForTimeWithoutHoldingItBack) {
  LockstepClock clock(0.0);
  LockstepWatchdog watchdog(clock, 5s);
  std::vector<double> wakes;
  std::thread t(periodic_body, std::ref(clock), clock.reserve("p"), 0.1, 3.0, std::ref(wakes), nullptr, 0);
  clock.sleep_until(1.0);  // the test's own thread is not a participant
  EXPECT_GE(clock.now_s(), 1.0);
  t.join();
  EXPECT_EQ(wakes.size(), expected_wakeups(0.1, 3.0).size());
  EXPECT_FALSE(watchdog.tripped()) << watchdog.report();
}

// A participant that waits on something other than the clock stalls simulated time; the
// watchdog names it and stops the clock so the test ends instead of hanging.
TEST(RtLockstepClock, WatchdogReportsAParticipantBlockedOutsideSleepUntil) {
  LockstepClock clock(0.0);
  LockstepWatchdog watchdog(clock, 0.3s);
  std::atomic<bool> release{false};
  std::vector<double> wakes;
  auto r_stuck = clock.reserve("stuck");
  auto r_ok = clock.reserve("periodic");
  std::thread stuck([&, r = std::move(r_stuck)]() mutable {
    ScopedParticipant p(std::move(r));
    clock.sleep_until(0.5);
    while (!release.load()) std::this_thread::sleep_for(1ms);  // the mistake: not the clock
  });
  std::thread ok(periodic_body, std::ref(clock), std::move(r_ok), 0.1, 100.0, std::ref(wakes), nullptr, 1);
  const double t0 = wall_s();
  while (!watchdog.tripped() && wall_s() - t0 < 10) std::this_thread::sleep_for(5ms);
  ASSERT_TRUE(watchdog.tripped());
  const std::string report = watchdog.report();
  EXPECT_NE(report.find("no progress"), std::string::npos) << report;
  EXPECT_NE(report.find("t=0.500000 s"), std::string::npos) << report;
  EXPECT_NE(report.find("#0 stuck: running (holds time"), std::string::npos) << report;
  // Both were due at 0.5; "stuck" registered first, so it ran first and then never slept.
  EXPECT_NE(report.find("#1 periodic: blocked until 0.500000 s"), std::string::npos) << report;
  EXPECT_TRUE(clock.stopped());
  release.store(true);
  stuck.join();
  ok.join();  // released by the stop
  EXPECT_EQ(wakes.size(), 4u + 1u);  // 0.1 .. 0.4, then the wake-up the stop released
}

TEST(RtLockstepClock, ScopedParticipantRegistersTheCallingThread) {
  LockstepClock clock(1.0);
  {
    ScopedParticipant p(clock, "main");
    EXPECT_EQ(clock.participants(), 1u);
    clock.sleep_until(0.5);  // past: returns at once
    EXPECT_EQ(clock.now_s(), 1.0);
    clock.sleep_until(3.25);  // the only participant: time jumps
    EXPECT_EQ(clock.now_s(), 3.25);
    EXPECT_THROW(ScopedParticipant(clock, "again"), std::logic_error);
  }
  EXPECT_EQ(clock.participants(), 0u);
}
