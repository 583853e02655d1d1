#pragma once
// Preallocated camera frames that move between threads by handle; pixels never move
// (real-time rule 2).
//
//   FramePool pool(8, 1536, 1024);                 // start-up: every buffer allocated here
//   capture:     FramePool::Handle h;
//                if (!pool.acquire(h)) { /* exhausted: counted, skip this frame */ }
//                fill(pool.frame(h).image); pool.frame(h).t_s = t; pool.publish(h);
//   extraction:  while (pool.next_ready(h)) { process(pool.frame(h)); pool.release(h); }
//
// Two SPSC queues of handles: `free` (extraction -> capture) and `ready` (capture ->
// extraction). Each holds up to count() handles, and only count() handles exist, so
// neither can overflow. A handle is owned by exactly one side at a time; the queue hand-off
// (release/acquire) makes the owner's writes to the frame visible to the next owner.
// Each handle's state is tracked, so a double release or a publish of a frame one does not
// own is refused and counted (misuse()) instead of corrupting the pool.
//
// Threading: acquire/publish from the capture thread only, next_ready/release from the
// extraction thread only. A capture thread that cannot use a frame it acquired keeps the
// handle and refills it next time (it must not release it: that is the other side's queue).
#include "seamtrack/hal/image.hpp"
#include "seamtrack/runtime/spsc_queue.hpp"

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace seamtrack::runtime {

struct Frame {
  hal::Image8 image;
  double t_s = 0;              // exposure time stamp, on the cell's clock
  std::uint64_t sequence = 0;  // capture's frame counter
};

class FramePool {
 public:
  using Handle = std::uint32_t;

  /// Start-up only: `count` frames of width x height (count >= 1).
  FramePool(std::size_t count, int width, int height);
  FramePool(const FramePool&) = delete;
  FramePool& operator=(const FramePool&) = delete;

  // ---- capture thread ----
  /// Takes a free frame. False when every frame is in use (counted in exhausted()).
  [[nodiscard]] bool acquire(Handle& h) noexcept;
  /// Hands a filled frame to extraction. False (misuse) if capture does not own `h`.
  [[nodiscard]] bool publish(Handle h) noexcept;

  // ---- extraction thread ----
  /// The oldest published frame. False when none is waiting.
  [[nodiscard]] bool next_ready(Handle& h) noexcept;
  /// Gives a frame back to capture. False (misuse) if extraction does not own `h`.
  bool release(Handle h) noexcept;

  // ---- the current owner of h ----
  Frame& frame(Handle h) noexcept { return frames_[h]; }
  const Frame& frame(Handle h) const noexcept { return frames_[h]; }

  // ---- metrics, any thread ----
  std::size_t count() const noexcept { return frames_.size(); }
  std::uint64_t exhausted() const noexcept { return exhausted_.load(std::memory_order_relaxed); }
  std::uint64_t misuse() const noexcept { return misuse_.load(std::memory_order_relaxed); }
  std::size_t free_approx() const noexcept { return free_.size_approx(); }
  std::size_t ready_approx() const noexcept { return ready_.size_approx(); }

 private:
  enum State : std::uint8_t { kFree, kCapture, kReady, kExtraction };
  bool transition(Handle h, State from, State to) noexcept;

  std::vector<Frame> frames_;
  std::unique_ptr<std::atomic<std::uint8_t>[]> state_;
  SpscQueue<Handle> free_;   // producer: extraction (release), consumer: capture (acquire)
  SpscQueue<Handle> ready_;  // producer: capture (publish), consumer: extraction (next_ready)
  std::atomic<std::uint64_t> exhausted_{0};
  std::atomic<std::uint64_t> misuse_{0};
};

}  // namespace seamtrack::runtime
