#pragma once
// Latest-value slot with a generation counter: one writer (the robot-state reader thread)
// publishes, any number of readers take the newest value (real-time rule 2). A seqlock:
// the writer never waits for readers, readers retry when they raced with a write, and
// nothing allocates, locks or blocks.
//
//   LatestSlot<hal::RobotState> robot;          // start-up
//   writer:  robot.write(state);
//   reader:  hal::RobotState s; std::uint64_t gen;
//            if (robot.read(s, gen) && gen != last_gen) { ...new state...; last_gen = gen; }
#include "seamtrack/hal/robot.hpp"
#include "seamtrack/runtime/seqlock.hpp"

#include <cstdint>

namespace seamtrack::runtime {

// hal::RobotState is scalars plus an Eigen transform: safe to copy bytewise.
template <>
struct is_bitwise_copyable<hal::RobotState>
    : std::bool_constant<std::is_trivially_destructible_v<hal::RobotState> &&
                         is_bitwise_copyable<Transform>::value> {};

template <typename T>
class LatestSlot {
 public:
  /// A reader gives up after this many tries that each raced with a write. A try costs one
  /// copy of T, so the bound is small; it matters only when the writer was preempted in the
  /// middle of write() by a higher-priority reader on the same core, which would otherwise
  /// spin for the rest of its time slice.
  static constexpr int kMaxReadAttempts = 64;

  LatestSlot() = default;
  LatestSlot(const LatestSlot&) = delete;
  LatestSlot& operator=(const LatestSlot&) = delete;

  /// Single writer. Publishes `v` as generation generation() + 1.
  void write(const T& v) noexcept { cell_.store(v); }

  /// Any thread. Copies the newest value and its generation (1 for the first write, +1 per
  /// write). False when nothing was ever written, or (rarely) when kMaxReadAttempts tries
  /// all raced with a write; `out` and `generation` are then unchanged. Use written() to
  /// tell the two apart.
  bool read(T& out, std::uint64_t& generation) const noexcept {
    std::uint64_t seq = 0;
    if (!cell_.try_load(out, seq, kMaxReadAttempts) || seq == 0) return false;
    generation = seq / 2;
    return true;
  }

  /// Generation of the newest completed write (0 = never written). Cheap: lets a reader
  /// skip the copy when nothing changed.
  std::uint64_t generation() const noexcept { return cell_.sequence() / 2; }
  bool written() const noexcept { return cell_.sequence() >= 2; }

 private:
  SeqlockCell<T> cell_;
};

}  // namespace seamtrack::runtime
