#pragma once
// The multi-threaded lockstep clock: simulated time shared by the pipeline's threads and
// the simulated devices, so that a whole job runs as fast as the machine allows and the
// same inputs give the same run, wake-up for wake-up. For tests and `seamtrack sim` only:
// it uses a mutex and condition variables, which the real-time rules allow here because no
// real-time thread of the daemon ever sees this clock (the daemon runs on hal::WallClock).
//
// Rules (see docs/realtime.md):
//  * Threads take part as *participants* (ScopedParticipant). Simulated time advances only
//    when every participant is blocked in sleep_until() (or has left), and then jumps to
//    the earliest pending deadline.
//  * One participant runs at a time. The clock is a discrete-event scheduler: when the
//    running participant blocks, the next to run is the blocked one with the smallest
//    (deadline, registration number); time becomes that deadline if it is later. Equal
//    deadlines wake in registration order, one after the other. Nothing depends on the OS
//    scheduler, so a run is repeatable.
//  * sleep_until(t) with t <= now returns at once and does not yield.
//  * Therefore a participant must block in sleep_until() only: waiting on anything else
//    (a queue, a mutex, a join) stalls time for everyone. Pipeline stages poll their queues
//    on their own period. LockstepWatchdog reports such stalls.
//  * Threads that are not participants may call sleep_until() as *observers*: they wait
//    until time reaches t and never hold time back (e.g. a test's main thread).
//  * stop() wakes everybody; afterwards sleep_until() returns at once, for everyone.
//
// Deterministic start-up: reserve() every participant from the spawning thread before
// starting the threads, in a fixed order; each thread then binds its reservation with
// ScopedParticipant(std::move(reservation)). A reservation counts as a participant waiting
// at the reservation time, so time cannot run ahead before the thread is up, and threads
// start one by one in reservation order.
#include "seamtrack/hal/clock.hpp"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace seamtrack::runtime {

class LockstepClock final : public hal::Clock {
 public:
  /// A participant slot taken by reserve(), to be bound by the thread that will use it.
  /// Move-only; destroying an unbound reservation releases the slot.
  class Reservation {
   public:
    Reservation() = default;
    Reservation(Reservation&& o) noexcept : clock_(o.clock_), id_(o.id_) { o.clock_ = nullptr; }
    Reservation& operator=(Reservation&& o) noexcept;
    Reservation(const Reservation&) = delete;
    Reservation& operator=(const Reservation&) = delete;
    ~Reservation();
    bool valid() const { return clock_ != nullptr; }

   private:
    friend class LockstepClock;
    friend class ScopedParticipant;
    Reservation(LockstepClock* c, std::size_t id) : clock_(c), id_(id) {}
    LockstepClock* clock_ = nullptr;
    std::size_t id_ = 0;
  };

  explicit LockstepClock(double t0_s = 0);
  ~LockstepClock() override;
  LockstepClock(const LockstepClock&) = delete;
  LockstepClock& operator=(const LockstepClock&) = delete;

  double now_s() const noexcept override { return now_.load(std::memory_order_acquire); }
  /// Participant: blocks until it is its turn at time >= t_s. Observer: waits until
  /// now_s() >= t_s. Both return at once after stop(). NaN returns at once; +inf blocks
  /// until stop().
  void sleep_until(double t_s) noexcept override;

  /// Takes a participant slot named `name` (for diagnostics) for a thread to bind later.
  Reservation reserve(std::string name);

  /// Releases every waiting thread; sleep_until() returns at once from now on.
  void stop() noexcept;
  bool stopped() const noexcept { return stopped_.load(std::memory_order_acquire); }

  // ---- diagnostics ----
  /// Bumps whenever a participant is given its turn: "the simulation moves".
  std::uint64_t progress() const noexcept { return progress_.load(std::memory_order_acquire); }
  /// Participants registered and not yet gone (reserved ones included).
  std::size_t participants() const;
  /// One line: time, then each participant with its state, e.g.
  /// "t=0.124000 s; #0 capture: running; #1 extraction: blocked until 0.128000 s".
  std::string describe() const;

 private:
  friend class ScopedParticipant;
  struct Participant;

  void bind(std::size_t id);   // from the participant's thread; waits for its first turn
  void leave(std::size_t id);  // participant gone; time may advance
  void hand_over_locked();     // no one running: give the next participant its turn

  mutable std::mutex m_;
  std::condition_variable observers_cv_;
  std::vector<std::unique_ptr<Participant>> ps_;  // index = registration number
  std::size_t running_ = 0;                       // participants in state running
  std::size_t alive_ = 0;
  std::atomic<double> now_;
  std::atomic<bool> stopped_{false};
  std::atomic<std::uint64_t> progress_{0};
};

/// RAII participation of the calling thread in a LockstepClock. The constructor returns
/// when it is this participant's turn; the destructor leaves (time may then advance
/// without it). One clock per thread at a time.
class ScopedParticipant {
 public:
  /// Registers the calling thread now (joins at the current simulated time; deterministic
  /// only if the moment of registration is, e.g. the single thread of a test).
  ScopedParticipant(LockstepClock& clock, std::string name);
  /// Binds a reservation made by the spawning thread (the deterministic way).
  explicit ScopedParticipant(LockstepClock::Reservation&& r);
  ~ScopedParticipant();
  ScopedParticipant(const ScopedParticipant&) = delete;
  ScopedParticipant& operator=(const ScopedParticipant&) = delete;

 private:
  LockstepClock* clock_;
  std::size_t id_;
};

/// Test helper: watches a LockstepClock from its own (wall-clock) thread and, when the
/// simulation makes no progress for `stall_s` wall seconds while participants exist,
/// records describe() and stops the clock, so that a stalled test fails with a diagnosis
/// instead of hanging.
class LockstepWatchdog {
 public:
  LockstepWatchdog(LockstepClock& clock, std::chrono::duration<double> stall_s);
  ~LockstepWatchdog();
  LockstepWatchdog(const LockstepWatchdog&) = delete;
  LockstepWatchdog& operator=(const LockstepWatchdog&) = delete;

  bool tripped() const noexcept { return tripped_.load(std::memory_order_acquire); }
  /// "no progress for 2.0 s (wall): t=...; #0 capture: running; ..." once tripped, else "".
  std::string report() const;

 private:
  void run();

  LockstepClock& clock_;
  std::chrono::duration<double> stall_s_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  bool quit_ = false;
  std::atomic<bool> tripped_{false};
  std::string report_;
  std::thread th_;
};

}  // namespace seamtrack::runtime
