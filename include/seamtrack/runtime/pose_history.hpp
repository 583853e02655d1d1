#pragma once
// A short history of robot poses for interpolating the pose at a frame's exposure time.
// One writer (the robot-state thread pushes each new measured pose), one reader (the
// extraction thread asks for the pose at a time). Lock-free; nothing allocates after
// construction.
//
//   PoseHistory h(64);                          // start-up
//   writer:  h.push({state.t_s, state.base_T_tool});
//   reader:  if (auto p = h.pose_at(frame.t_s, 0.004)) ...    // nullopt: too old / too new
//
// Each slot is a seqlock cell; write number k (0-based) goes to slot k % capacity and
// leaves that slot's sequence at 2 * (k / capacity + 1). The reader reads the published
// write count, then copies from the newest entry backwards, checking each slot still holds
// the write it expects; it stops at the first one the writer has since overwritten (or is
// overwriting). The copy is therefore a consistent, time-sorted run of the newest entries,
// in a scratch array owned by the reader, and core's pose_at() interpolates on it.
#include "seamtrack/core/pose.hpp"
#include "seamtrack/runtime/seqlock.hpp"

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>

namespace seamtrack::runtime {

class PoseHistory {
 public:
  /// Start-up only. capacity >= 2 (throws std::invalid_argument otherwise).
  explicit PoseHistory(std::size_t capacity);
  PoseHistory(const PoseHistory&) = delete;
  PoseHistory& operator=(const PoseHistory&) = delete;

  // ---- writer ----
  /// Appends a pose. False (counted in rejected()) when its time is not finite or not after
  /// the previous pose's: the history stays sorted.
  bool push(const StampedPose& p) noexcept;

  // ---- reader (one thread) ----
  /// A consistent copy of up to capacity() newest poses, oldest first. The span points into
  /// the reader's scratch array: valid until the next snapshot() or pose_at().
  std::span<const StampedPose> snapshot() noexcept;
  /// Pose at t_s, interpolated between the bracketing samples of a consistent copy (see
  /// core's pose_at for max_extrapolation_s); only the samples from the newest back to the
  /// first at or before t_s are copied. nullopt when empty or t_s is out of range.
  std::optional<Transform> pose_at(double t_s, double max_extrapolation_s = 0.0) noexcept;

  // ---- any thread ----
  std::size_t capacity() const noexcept { return capacity_; }
  /// Poses pushed so far (accepted ones).
  std::uint64_t pushed() const noexcept { return count_.load(std::memory_order_acquire); }
  std::uint64_t rejected() const noexcept { return rejected_.load(std::memory_order_relaxed); }

 private:
  // Copies newest-first into the scratch array; stops after two or more entries once one is
  // at or before stop_t_s (or at the first entry the writer has overwritten).
  std::span<const StampedPose> copy_newest(double stop_t_s) noexcept;

  const std::size_t capacity_;
  std::unique_ptr<SeqlockCell<StampedPose>[]> slots_;
  std::unique_ptr<StampedPose[]> scratch_;      // reader only
  std::atomic<std::uint64_t> count_{0};         // writes published
  std::atomic<std::uint64_t> rejected_{0};
  double last_t_s_ = 0;                         // writer only
};

}  // namespace seamtrack::runtime
