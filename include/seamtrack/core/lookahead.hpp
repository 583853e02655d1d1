#pragma once
// The look-ahead buffer: a fixed-capacity ring of path points between the planner (push,
// from the PathBuilder) and the velocity law (front/pop). Single-threaded: the pipeline
// puts an SPSC queue in front of it when planner and motion loop run on different threads.
// No allocation after construction, no exceptions after construction.
#include "seamtrack/core/trajectory.hpp"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace seamtrack {

enum class BufferPush : std::uint8_t {
  ok,
  full,          // refused: the newest point is dropped, the targets ahead are kept
  invalid,       // a pose or s_mm not finite, or the rotation not orthonormal
  out_of_order,  // s_mm smaller than the newest point's
};
const char* to_string(BufferPush s);

class LookaheadBuffer {
 public:
  /// Throws std::invalid_argument when capacity is 0 (construction only).
  explicit LookaheadBuffer(std::size_t capacity = 1024);

  BufferPush push(const PathPoint& p) noexcept;
  /// The oldest point (the next target), nullptr when empty.
  const PathPoint* front() const noexcept { return count_ ? &ring_[head_] : nullptr; }
  /// The newest point, nullptr when empty.
  const PathPoint* back() const noexcept;
  /// i-th point from the front (0 = front), nullptr when i >= size().
  const PathPoint* at(std::size_t i) const noexcept;
  /// Drops the front point; false when empty.
  bool pop() noexcept;
  void clear() noexcept;

  std::size_t size() const noexcept { return count_; }
  std::size_t capacity() const noexcept { return ring_.size(); }
  bool empty() const noexcept { return count_ == 0; }
  bool full() const noexcept { return count_ == ring_.size(); }

  /// Path length held: s(back) - s(front), 0 with fewer than two points.
  double span_mm() const noexcept;
  /// Look-ahead distance seen from the tool: |front target - tool| + span_mm(); 0 when empty.
  double lookahead_mm(const Vec3& tool_mm) const noexcept;
  /// Capture time of the newest point ever pushed (survives pops; NaN before the first).
  double newest_t_s() const noexcept { return newest_t_s_; }
  /// Points refused because the buffer was full.
  std::uint64_t dropped() const noexcept { return dropped_; }

 private:
  std::vector<PathPoint> ring_;
  std::size_t head_ = 0, count_ = 0;
  double newest_t_s_;
  double newest_s_mm_;
  std::uint64_t dropped_ = 0;
};

}  // namespace seamtrack
