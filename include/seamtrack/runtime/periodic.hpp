#pragma once
// A periodic loop on absolute deadlines (real-time rule 3): cycle k is due at
// start + k * period on the injected clock, computed from k (never by adding periods up),
// so there is no drift. A cycle that ends after the next cycle's deadline is an overrun;
// the cycles whose deadlines have passed are skipped (counted), and the loop resumes at the
// first deadline that is not yet past, so a late cycle never causes a burst of catch-up
// cycles.
//
//   PeriodicLoop loop(clock, 0.004);      // 250 Hz
//   loop.start();                         // cycle 0 begins now
//   while (!stop) { work(); loop.wait_next(); }
//
// With the wall clock, sleeping is clock_nanosleep(TIMER_ABSTIME) (hal::WallClock); with the
// lockstep clock, the deadline is a simulated time. No allocation, no exceptions.
#include "seamtrack/hal/clock.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace seamtrack::runtime {

class PeriodicLoop {
 public:
  struct Tick {
    std::uint64_t cycle = 0;     // index k of the cycle now beginning
    double deadline_s = 0;       // start + k * period
    double late_s = 0;           // how long after its deadline the cycle began (wake-up latency)
    std::uint64_t skipped = 0;   // cycles skipped just before this one
    bool overrun = false;        // the previous cycle ended after the deadline of the cycle after it
  };

  /// period_s > 0 (a non-positive or non-finite period is taken as 1 ms).
  PeriodicLoop(hal::Clock& clock, double period_s) noexcept
      : clock_(clock), period_s_(std::isfinite(period_s) && period_s > 0 ? period_s : 1e-3) {}

  /// Cycle 0 begins now (or at t0_s: deadlines are t0_s + k * period).
  void start() noexcept { start(clock_.now_s()); }
  void start(double t0_s) noexcept {
    t0_s_ = t0_s;
    cycle_ = 0;
  }

  /// Ends the current cycle and sleeps until the next one is due.
  Tick wait_next() noexcept {
    const double now = clock_.now_s();
    std::uint64_t next = cycle_ + 1;
    Tick tick;
    if (now > deadline(next)) {
      tick.overrun = true;
      ++overruns_;
      // First cycle whose deadline is not yet past.
      const double k = std::floor((now - t0_s_) / period_s_);
      std::uint64_t target = k > static_cast<double>(next) ? static_cast<std::uint64_t>(k) : next + 1;
      while (deadline(target) < now) ++target;
      while (target > next + 1 && deadline(target - 1) >= now) --target;
      tick.skipped = target - next;
      skipped_ += tick.skipped;
      next = target;
    }
    const double due = deadline(next);
    clock_.sleep_until(due);
    cycle_ = next;
    ++cycles_;
    tick.cycle = next;
    tick.deadline_s = due;
    tick.late_s = std::max(0.0, clock_.now_s() - due);
    max_late_s_ = std::max(max_late_s_, tick.late_s);
    return tick;
  }

  double deadline(std::uint64_t k) const noexcept { return t0_s_ + static_cast<double>(k) * period_s_; }
  double period_s() const noexcept { return period_s_; }
  std::uint64_t cycle() const noexcept { return cycle_; }
  /// Cycles begun by wait_next() (cycle 0 is not counted).
  std::uint64_t cycles() const noexcept { return cycles_; }
  std::uint64_t overruns() const noexcept { return overruns_; }
  std::uint64_t skipped() const noexcept { return skipped_; }
  double max_late_s() const noexcept { return max_late_s_; }

 private:
  hal::Clock& clock_;
  double period_s_;
  double t0_s_ = 0;
  std::uint64_t cycle_ = 0;
  std::uint64_t cycles_ = 0;
  std::uint64_t overruns_ = 0;
  std::uint64_t skipped_ = 0;
  double max_late_s_ = 0;
};

}  // namespace seamtrack::runtime
