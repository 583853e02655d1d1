#pragma once
// The injected clock. Every periodic loop and every timestamp in the pipeline and the HAL
// goes through a Clock, so the same code runs on the wall clock (the daemon) and on a
// lockstep clock (tests, `seamtrack sim`), faster than real time and repeatably.
// Times are seconds on a monotonic time line.
#include <atomic>

namespace seamtrack::hal {

class Clock {
 public:
  virtual ~Clock() = default;
  virtual double now_s() const noexcept = 0;
  /// Blocks until now_s() >= t_s (absolute deadline; returns at once if it has passed).
  virtual void sleep_until(double t_s) noexcept = 0;
};

/// CLOCK_MONOTONIC; sleep_until is clock_nanosleep(TIMER_ABSTIME), retried on EINTR.
class WallClock final : public Clock {
 public:
  double now_s() const noexcept override;
  void sleep_until(double t_s) noexcept override;
};

/// A clock that only moves when told: sleep_until(t) jumps to t. For single-threaded
/// lockstep runs (the simulator's tests, `seamtrack render`). Thread-safe reads.
class ManualClock final : public Clock {
 public:
  explicit ManualClock(double t0_s = 0) : t_(t0_s) {}
  double now_s() const noexcept override { return t_.load(std::memory_order_acquire); }
  void sleep_until(double t_s) noexcept override { advance_to(t_s); }
  /// Moves time forward to t_s (never backward).
  void advance_to(double t_s) noexcept {
    double cur = t_.load(std::memory_order_relaxed);
    while (t_s > cur && !t_.compare_exchange_weak(cur, t_s, std::memory_order_release)) {
    }
  }

 private:
  std::atomic<double> t_;
};

}  // namespace seamtrack::hal
