#include "seamtrack/runtime/pose_history.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace seamtrack::runtime {
namespace {

std::size_t checked_capacity(std::size_t c) {
  if (c < 2) throw std::invalid_argument("PoseHistory: capacity " + std::to_string(c) + " must be at least 2");
  return c;
}

}  // namespace

PoseHistory::PoseHistory(std::size_t capacity)
    : capacity_(checked_capacity(capacity)),
      slots_(std::make_unique<SeqlockCell<StampedPose>[]>(capacity)),
      scratch_(std::make_unique<StampedPose[]>(capacity)) {}

bool PoseHistory::push(const StampedPose& p) noexcept {
  const std::uint64_t k = count_.load(std::memory_order_relaxed);
  if (!std::isfinite(p.t_s) || (k > 0 && !(p.t_s > last_t_s_))) {
    rejected_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  slots_[k % capacity_].store(p);
  last_t_s_ = p.t_s;
  count_.store(k + 1, std::memory_order_release);
  return true;
}

std::span<const StampedPose> PoseHistory::copy_newest(double stop_t_s) noexcept {
  const std::uint64_t n_written = count_.load(std::memory_order_acquire);
  const std::uint64_t n = std::min<std::uint64_t>(n_written, capacity_);
  std::size_t first = capacity_;  // scratch_[first, capacity_) is filled, oldest first
  for (std::uint64_t i = 0; i < n; ++i) {
    const std::uint64_t k = n_written - 1 - i;  // write number, newest first
    const std::uint64_t expected = 2 * (k / capacity_ + 1);
    StampedPose p;
    std::uint64_t seq = 0;
    // One attempt: a slot that is being written is being overwritten by a newer write, so
    // it and everything older is gone from the history anyway.
    if (!slots_[k % capacity_].try_load(p, seq, 1) || seq != expected) break;
    scratch_[--first] = p;
    // Two samples with the oldest at or before stop_t_s bracket (or extrapolate to) it.
    if (i >= 1 && p.t_s <= stop_t_s) break;
  }
  return {scratch_.get() + first, capacity_ - first};
}

std::span<const StampedPose> PoseHistory::snapshot() noexcept {
  return copy_newest(-std::numeric_limits<double>::infinity());
}

std::optional<Transform> PoseHistory::pose_at(double t_s, double max_extrapolation_s) noexcept {
  // Only the newest samples down to the first one at or before t_s are copied: core's
  // pose_at picks the same bracketing pair from them as from the whole history.
  return seamtrack::pose_at(copy_newest(t_s), t_s, max_extrapolation_s);
}

}  // namespace seamtrack::runtime
