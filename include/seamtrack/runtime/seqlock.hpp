#pragma once
// A single-writer seqlock cell: the writer never waits, readers retry when they raced with
// a write. The building block of LatestSlot (robot state) and PoseHistory.
//
// The value lives in an array of std::atomic<uint64_t> words accessed one word at a time,
// so there is no data race in the C++ sense (and ThreadSanitizer agrees), only possibly
// torn copies, which the sequence check throws away. Ordering, without standalone fences
// (which ThreadSanitizer does not model):
//   writer: seq = s+1 (relaxed); each word stored with release; seq = s+2 (release)
//   reader: s0 = seq (acquire), odd -> retry; each word loaded with acquire;
//           s1 = seq (relaxed); s0 != s1 -> retry
// A reader that loads any word of write s+2 synchronises with the release store of that
// word, which comes after "seq = s+1" in the writer, so its final read of seq sees at least
// s+1 and it retries. On x86-64 acquire loads and release stores are plain moves.
#include "seamtrack/core/pose.hpp"

#include <Eigen/Core>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace seamtrack::runtime {

/// True when a T may be copied with memcpy (what a seqlock does). Trivially copyable types
/// are; Eigen's fixed-size matrices and transforms are plain arrays of scalars but declare
/// copy constructors, so they are listed here explicitly, as are the project's structs made
/// of them. A struct that holds a std::string or a std::vector is not, and must not be
/// added (the trivially-destructible check below catches the obvious cases).
template <typename T>
struct is_bitwise_copyable : std::is_trivially_copyable<T> {};

template <typename S, int R, int C, int O, int MR, int MC>
struct is_bitwise_copyable<Eigen::Matrix<S, R, C, O, MR, MC>>
    : std::bool_constant<R != Eigen::Dynamic && C != Eigen::Dynamic && std::is_trivially_copyable_v<S>> {};

template <typename S, int D, int M, int O>
struct is_bitwise_copyable<Eigen::Transform<S, D, M, O>> : std::is_trivially_copyable<S> {};

template <>
struct is_bitwise_copyable<StampedPose>
    : std::bool_constant<std::is_trivially_destructible_v<StampedPose> &&
                         is_bitwise_copyable<Transform>::value> {};

template <typename T>
inline constexpr bool is_bitwise_copyable_v = is_bitwise_copyable<T>::value;

template <typename T>
class SeqlockCell {
  static_assert(is_bitwise_copyable_v<T>,
                "SeqlockCell<T>: T must be bitwise copyable (see is_bitwise_copyable)");
  static_assert(std::is_default_constructible_v<T>, "SeqlockCell<T>: T must be default constructible");

 public:
  static constexpr std::size_t kWords = (sizeof(T) + sizeof(std::uint64_t) - 1) / sizeof(std::uint64_t);

  SeqlockCell() = default;
  SeqlockCell(const SeqlockCell&) = delete;
  SeqlockCell& operator=(const SeqlockCell&) = delete;

  /// Writer only. Never blocks, never fails.
  void store(const T& v) noexcept {
    std::uint64_t buf[kWords] = {};
    std::memcpy(buf, static_cast<const void*>(&v), sizeof(T));
    const std::uint64_t s = seq_.load(std::memory_order_relaxed);
    seq_.store(s + 1, std::memory_order_relaxed);
    for (std::size_t i = 0; i < kWords; ++i) words_[i].store(buf[i], std::memory_order_release);
    seq_.store(s + 2, std::memory_order_release);
  }

  /// Any thread. Copies a consistent value into `out` and its sequence number (even) into
  /// `seq`. Sequence 0 means "never written": `out` is left as it was. False when each of
  /// `max_attempts` tries raced with a write (the writer was preempted inside store());
  /// `out` is then unchanged too.
  bool try_load(T& out, std::uint64_t& seq, int max_attempts) const noexcept {
    for (int attempt = 0; attempt < max_attempts; ++attempt) {
      const std::uint64_t s0 = seq_.load(std::memory_order_acquire);
      if ((s0 & 1U) != 0) {
        cpu_relax();
        continue;
      }
      if (s0 == 0) {
        seq = 0;
        return true;
      }
      std::uint64_t buf[kWords];
      for (std::size_t i = 0; i < kWords; ++i) buf[i] = words_[i].load(std::memory_order_acquire);
      const std::uint64_t s1 = seq_.load(std::memory_order_relaxed);
      if (s0 != s1) {
        cpu_relax();
        continue;
      }
      std::memcpy(static_cast<void*>(&out), buf, sizeof(T));
      seq = s0;
      return true;
    }
    return false;
  }

  /// Number of completed or started writes times two (odd while a write is in progress).
  std::uint64_t sequence() const noexcept { return seq_.load(std::memory_order_acquire); }

 private:
  static void cpu_relax() noexcept {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    asm volatile("yield" ::: "memory");
#endif
  }

  std::atomic<std::uint64_t> seq_{0};
  std::atomic<std::uint64_t> words_[kWords] = {};
};

}  // namespace seamtrack::runtime
