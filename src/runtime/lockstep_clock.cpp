#include "seamtrack/runtime/lockstep_clock.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace seamtrack::runtime {
namespace {

// Which clock (if any) the calling thread participates in, and as which participant.
struct Binding {
  const LockstepClock* clock = nullptr;
  std::size_t id = 0;
};
thread_local Binding tl_binding;

}  // namespace

struct LockstepClock::Participant {
  enum class State { blocked, running, gone };
  std::string name;
  State state = State::blocked;
  double deadline = 0;
  bool bound = false;
  std::uint64_t turns = 0;
  std::condition_variable cv;
};

// ---- Reservation ----

LockstepClock::Reservation& LockstepClock::Reservation::operator=(Reservation&& o) noexcept {
  if (this != &o) {
    if (clock_ != nullptr) clock_->leave(id_);
    clock_ = o.clock_;
    id_ = o.id_;
    o.clock_ = nullptr;
  }
  return *this;
}

LockstepClock::Reservation::~Reservation() {
  if (clock_ != nullptr) clock_->leave(id_);
}

// ---- LockstepClock ----

LockstepClock::LockstepClock(double t0_s) : now_(t0_s) {}

LockstepClock::~LockstepClock() = default;

LockstepClock::Reservation LockstepClock::reserve(std::string name) {
  std::lock_guard lk(m_);
  const std::size_t id = ps_.size();
  auto p = std::make_unique<Participant>();
  p->name = std::move(name);
  p->state = Participant::State::blocked;
  p->deadline = now_.load(std::memory_order_relaxed);
  ps_.push_back(std::move(p));
  ++alive_;
  hand_over_locked();
  return Reservation(this, id);
}

void LockstepClock::bind(std::size_t id) {
  std::unique_lock lk(m_);
  Participant& p = *ps_.at(id);
  if (p.bound || p.state == Participant::State::gone) {
    throw std::logic_error("LockstepClock: participant '" + p.name + "' bound twice");
  }
  p.bound = true;
  tl_binding = {this, id};
  p.cv.wait(lk, [&] { return p.state == Participant::State::running || stopped(); });
}

void LockstepClock::leave(std::size_t id) {
  std::lock_guard lk(m_);
  Participant& p = *ps_.at(id);
  if (p.state == Participant::State::gone) return;
  if (p.state == Participant::State::running) --running_;
  p.state = Participant::State::gone;
  --alive_;
  hand_over_locked();
}

void LockstepClock::hand_over_locked() {
  if (running_ > 0 || stopped()) return;
  Participant* best = nullptr;
  for (const auto& up : ps_) {
    // Strict '<': on equal deadlines the lowest registration number wins.
    if (up->state == Participant::State::blocked && (best == nullptr || up->deadline < best->deadline)) {
      best = up.get();
    }
  }
  if (best == nullptr || std::isinf(best->deadline)) return;
  if (best->deadline > now_.load(std::memory_order_relaxed)) {
    now_.store(best->deadline, std::memory_order_release);
    observers_cv_.notify_all();
  }
  best->state = Participant::State::running;
  ++best->turns;
  ++running_;
  progress_.fetch_add(1, std::memory_order_acq_rel);
  best->cv.notify_one();
}

void LockstepClock::sleep_until(double t_s) noexcept {
  if (std::isnan(t_s)) return;
  std::unique_lock lk(m_);
  if (stopped()) return;
  if (tl_binding.clock != this) {
    // Observer: waits for time to reach t_s, never holds it back.
    observers_cv_.wait(lk, [&] { return now_.load(std::memory_order_relaxed) >= t_s || stopped(); });
    return;
  }
  Participant& p = *ps_[tl_binding.id];
  if (t_s <= now_.load(std::memory_order_relaxed)) return;
  p.state = Participant::State::blocked;
  p.deadline = t_s;
  --running_;
  hand_over_locked();
  p.cv.wait(lk, [&] { return p.state == Participant::State::running || stopped(); });
}

void LockstepClock::stop() noexcept {
  std::lock_guard lk(m_);
  stopped_.store(true, std::memory_order_release);
  for (const auto& up : ps_) up->cv.notify_all();
  observers_cv_.notify_all();
}

std::size_t LockstepClock::participants() const {
  std::lock_guard lk(m_);
  return alive_;
}

std::string LockstepClock::describe() const {
  std::lock_guard lk(m_);
  std::string s = fmt::format("t={:.6f} s{}", now_.load(std::memory_order_relaxed), stopped() ? " (stopped)" : "");
  for (std::size_t i = 0; i < ps_.size(); ++i) {
    const Participant& p = *ps_[i];
    switch (p.state) {
      case Participant::State::running:
        s += fmt::format("; #{} {}: running{}", i, p.name,
                         p.bound ? " (holds time: blocked outside sleep_until or busy?)" : " (reserved, thread not started)");
        break;
      case Participant::State::blocked:
        s += fmt::format("; #{} {}: blocked until {:.6f} s", i, p.name, p.deadline);
        break;
      case Participant::State::gone:
        s += fmt::format("; #{} {}: gone", i, p.name);
        break;
    }
  }
  return s;
}

// ---- ScopedParticipant ----

ScopedParticipant::ScopedParticipant(LockstepClock& clock, std::string name)
    : ScopedParticipant(clock.reserve(std::move(name))) {}

ScopedParticipant::ScopedParticipant(LockstepClock::Reservation&& r) : clock_(r.clock_), id_(r.id_) {
  if (clock_ == nullptr) throw std::logic_error("ScopedParticipant: empty reservation");
  if (tl_binding.clock != nullptr) throw std::logic_error("ScopedParticipant: this thread already participates");
  r.clock_ = nullptr;  // the participant owns the slot now
  try {
    clock_->bind(id_);
  } catch (...) {
    clock_->leave(id_);
    throw;
  }
}

ScopedParticipant::~ScopedParticipant() {
  tl_binding = {};
  clock_->leave(id_);
}

// ---- LockstepWatchdog ----

LockstepWatchdog::LockstepWatchdog(LockstepClock& clock, std::chrono::duration<double> stall_s)
    : clock_(clock), stall_s_(stall_s), th_([this] { run(); }) {}

LockstepWatchdog::~LockstepWatchdog() {
  {
    std::lock_guard lk(m_);
    quit_ = true;
  }
  cv_.notify_all();
  th_.join();
}

std::string LockstepWatchdog::report() const {
  std::lock_guard lk(m_);
  return report_;
}

void LockstepWatchdog::run() {
  using wall = std::chrono::steady_clock;
  const auto poll = std::chrono::duration_cast<wall::duration>(
      std::min<std::chrono::duration<double>>(stall_s_ / 10, std::chrono::milliseconds(50)));
  std::uint64_t last = clock_.progress();
  auto last_change = wall::now();
  std::unique_lock lk(m_);
  while (!quit_) {
    cv_.wait_for(lk, poll);
    if (quit_) break;
    const std::uint64_t p = clock_.progress();
    const auto t = wall::now();
    if (p != last || clock_.participants() == 0 || clock_.stopped()) {
      last = p;
      last_change = t;
      continue;
    }
    const std::chrono::duration<double> idle = t - last_change;
    if (idle >= stall_s_) {
      report_ = fmt::format("lockstep clock made no progress for {:.1f} s (wall): {}", idle.count(), clock_.describe());
      tripped_.store(true, std::memory_order_release);
      lk.unlock();
      clock_.stop();
      return;
    }
  }
}

}  // namespace seamtrack::runtime
