#pragma once
// Fixed-capacity, lock-free, single-producer/single-consumer queue: the link between two
// pipeline stages (real-time rule 2).
//
//   SpscQueue<SeamPoint> q(64);          // start-up: the only allocation
//   producer:  if (!q.try_push(p)) { /* dropped; q.dropped() counted it */ }
//   consumer:  SeamPoint p; while (q.try_pop(p)) use(p);
//
// The design is the one of rigtorp/SPSCQueue: a ring of capacity + 1 slots (one slack slot
// tells full from empty), the write index and the read index each on its own cache line,
// and each side keeps a private cached copy of the other side's index so that it touches
// the shared line only when the cached value says "full" (producer) or "empty" (consumer).
// Differences: try_push never blocks and counts what it drops; there is no blocking push;
// pops move the element out (try_pop) instead of front()/pop().
//
// Threading contract: exactly one thread calls the producer side (try_push, try_emplace),
// exactly one thread calls the consumer side (try_pop, front, pop). size_approx(),
// dropped(), capacity() may be called from any thread (metrics).
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>

namespace seamtrack::runtime {

/// Cache line size used for padding (64 on x86-64 and most ARMv8 cores).
inline constexpr std::size_t kCacheLineSize = 64;

template <typename T>
class SpscQueue {
  static_assert(std::is_nothrow_destructible_v<T>, "SpscQueue<T>: T must be nothrow destructible");
  static_assert(std::is_nothrow_move_constructible_v<T> || std::is_nothrow_copy_constructible_v<T>,
                "SpscQueue<T>: T must be nothrow movable or copyable (no exceptions in steady state)");

 public:
  /// Start-up only: allocates capacity + 1 slots plus a cache line of padding on each side.
  /// A capacity of 0 is raised to 1.
  explicit SpscQueue(std::size_t capacity)
      : slots_count_((capacity < 1 ? 1 : capacity) + 1),
        slots_(std::allocator<T>().allocate(slots_count_ + 2 * kPadding)) {}

  ~SpscQueue() {
    if constexpr (!std::is_trivially_destructible_v<T>) {
      std::size_t r = read_idx_.load(std::memory_order_relaxed);
      const std::size_t w = write_idx_.load(std::memory_order_relaxed);
      while (r != w) {
        std::destroy_at(slot(r));
        r = next(r);
      }
    }
    std::allocator<T>().deallocate(slots_, slots_count_ + 2 * kPadding);
  }

  SpscQueue(const SpscQueue&) = delete;
  SpscQueue& operator=(const SpscQueue&) = delete;

  // ---- producer side ----

  /// Constructs an element in place. False (and one more drop counted) when full.
  template <typename... Args>
  [[nodiscard]] bool try_emplace(Args&&... args) noexcept {
    static_assert(std::is_nothrow_constructible_v<T, Args&&...>,
                  "SpscQueue<T>::try_emplace: construction must not throw");
    const std::size_t w = write_idx_.load(std::memory_order_relaxed);
    const std::size_t n = next(w);
    if (n == read_idx_cache_) {
      read_idx_cache_ = read_idx_.load(std::memory_order_acquire);
      if (n == read_idx_cache_) {
        // Single writer: a plain load + store is enough and cheaper than fetch_add.
        dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        return false;
      }
    }
    ::new (static_cast<void*>(slot(w))) T(std::forward<Args>(args)...);
    write_idx_.store(n, std::memory_order_release);
    return true;
  }
  [[nodiscard]] bool try_push(const T& v) noexcept { return try_emplace(v); }
  [[nodiscard]] bool try_push(T&& v) noexcept { return try_emplace(std::move(v)); }

  // ---- consumer side ----

  /// Moves the oldest element into `out`. False when empty.
  [[nodiscard]] bool try_pop(T& out) noexcept {
    T* p = front();
    if (p == nullptr) return false;
    out = std::move(*p);
    pop();
    return true;
  }
  /// The oldest element, or nullptr when empty. Valid until pop().
  [[nodiscard]] T* front() noexcept {
    const std::size_t r = read_idx_.load(std::memory_order_relaxed);
    if (r == write_idx_cache_) {
      write_idx_cache_ = write_idx_.load(std::memory_order_acquire);
      if (r == write_idx_cache_) return nullptr;
    }
    return slot(r);
  }
  /// Removes the oldest element; only after front() returned non-null.
  void pop() noexcept {
    const std::size_t r = read_idx_.load(std::memory_order_relaxed);
    std::destroy_at(slot(r));
    read_idx_.store(next(r), std::memory_order_release);
  }

  // ---- any thread ----

  /// Elements queued right now, as seen by the calling thread (exact on either side when
  /// the other side is idle).
  [[nodiscard]] std::size_t size_approx() const noexcept {
    const std::size_t w = write_idx_.load(std::memory_order_acquire);
    const std::size_t r = read_idx_.load(std::memory_order_acquire);
    return w >= r ? w - r : w + slots_count_ - r;
  }
  [[nodiscard]] bool empty_approx() const noexcept { return size_approx() == 0; }
  [[nodiscard]] std::size_t capacity() const noexcept { return slots_count_ - 1; }
  /// try_push calls that found the queue full (a metric).
  [[nodiscard]] std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }

 private:
  // Padding slots before and after the ring so that neighbouring heap objects never share
  // a cache line with the first or last slot.
  static constexpr std::size_t kPadding = (kCacheLineSize - 1) / sizeof(T) + 1;

  std::size_t next(std::size_t i) const noexcept { return i + 1 == slots_count_ ? 0 : i + 1; }
  T* slot(std::size_t i) const noexcept { return slots_ + kPadding + i; }

  const std::size_t slots_count_;  // capacity + 1
  T* const slots_;

  // Producer line: the published write index.
  alignas(kCacheLineSize) std::atomic<std::size_t> write_idx_{0};
  // Producer-private line: cached read index and the drop counter.
  alignas(kCacheLineSize) std::size_t read_idx_cache_ = 0;
  std::atomic<std::uint64_t> dropped_{0};
  // Consumer line: the published read index.
  alignas(kCacheLineSize) std::atomic<std::size_t> read_idx_{0};
  // Consumer-private line: cached write index.
  // (alignas makes sizeof a multiple of the line, so nothing else shares this line.)
  alignas(kCacheLineSize) std::size_t write_idx_cache_ = 0;
};

}  // namespace seamtrack::runtime
