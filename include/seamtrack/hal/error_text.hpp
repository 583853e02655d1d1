#pragma once
// Preallocated error texts for the backends' last_error(): formatted without allocation, on
// the real-time paths too.
//   ErrorText:  one buffer, for a backend whose last_error() is read by the thread that
//               writes it (a camera: the capture thread calls grab() and last_error()).
//   ErrorRing:  a few buffers written by ONE thread; a pointer handed to another thread stays
//               valid until the ring wraps (kSlots texts later).
//   LastError:  the pointer last_error() returns, written by any of a backend's threads.
#include <atomic>
#include <cstdarg>
#include <cstddef>

namespace seamtrack::hal {

class ErrorText {
 public:
  void set(const char* fmt, ...) noexcept __attribute__((format(printf, 2, 3)));
  void vset(const char* fmt, va_list ap) noexcept;
  const char* c_str() const noexcept { return buf_; }
  void clear() noexcept { buf_[0] = '\0'; }

 private:
  static constexpr std::size_t kLen = 256;
  char buf_[kLen] = {};
};

class ErrorRing {
 public:
  /// Formats into the next buffer and returns it; returns `current` unchanged when the text
  /// equals it (a repeated error does not use up the ring).
  const char* format(const char* current, const char* fmt, ...) noexcept __attribute__((format(printf, 3, 4)));
  const char* vformat(const char* current, const char* fmt, va_list ap) noexcept;

 private:
  static constexpr int kSlots = 8;
  static constexpr std::size_t kLen = 320;
  char buf_[kSlots][kLen] = {};
  unsigned next_ = 0;
};

class LastError {
 public:
  const char* get() const noexcept { return p_.load(std::memory_order_acquire); }
  void set(const char* s) noexcept { p_.store(s, std::memory_order_release); }

 private:
  std::atomic<const char*> p_{""};
};

}  // namespace seamtrack::hal
