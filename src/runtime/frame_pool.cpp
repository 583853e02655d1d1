#include "seamtrack/runtime/frame_pool.hpp"

#include <stdexcept>
#include <string>

namespace seamtrack::runtime {
namespace {

std::size_t checked_count(std::size_t count, int width, int height) {
  if (count == 0 || count > 65536) {
    throw std::invalid_argument("FramePool: count " + std::to_string(count) + " must be 1..65536");
  }
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("FramePool: frame size " + std::to_string(width) + "x" +
                                std::to_string(height) + " must be positive");
  }
  return count;
}

}  // namespace

FramePool::FramePool(std::size_t count, int width, int height)
    : frames_(checked_count(count, width, height)),
      state_(std::make_unique<std::atomic<std::uint8_t>[]>(count)),
      free_(count),
      ready_(count) {
  for (std::size_t i = 0; i < count; ++i) {
    frames_[i].image.allocate(width, height);
    state_[i].store(kFree, std::memory_order_relaxed);
    if (!free_.try_push(static_cast<Handle>(i))) throw std::logic_error("FramePool: free queue too small");
  }
}

bool FramePool::transition(Handle h, State from, State to) noexcept {
  if (h >= frames_.size() || state_[h].load(std::memory_order_relaxed) != from) {
    misuse_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  state_[h].store(to, std::memory_order_relaxed);
  return true;
}

bool FramePool::acquire(Handle& h) noexcept {
  Handle got = 0;
  if (!free_.try_pop(got)) {
    exhausted_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  if (!transition(got, kFree, kCapture)) return false;  // cannot happen unless the pool is corrupt
  h = got;
  return true;
}

bool FramePool::publish(Handle h) noexcept {
  if (!transition(h, kCapture, kReady)) return false;
  return ready_.try_push(h);  // never full: at most count() handles exist
}

bool FramePool::next_ready(Handle& h) noexcept {
  Handle got = 0;
  if (!ready_.try_pop(got)) return false;
  if (!transition(got, kReady, kExtraction)) return false;
  h = got;
  return true;
}

bool FramePool::release(Handle h) noexcept {
  if (!transition(h, kExtraction, kFree)) return false;
  return free_.try_push(h);
}

}  // namespace seamtrack::runtime
