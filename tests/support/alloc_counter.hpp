#pragma once
// Counts heap allocations for the no-allocation tests: replaces the global operator new and
// delete (every form) with malloc/free plus a count. Two counters:
//   alloc_armed / alloc_count:         every thread's allocations while armed (I/O threads too)
//   t_alloc_armed / t_alloc_count:     the calling thread's only
// Include this header in exactly one .cpp of a test executable: the replacement applies to
// the whole executable. Under ASan/TSan (which replace operator new themselves) nothing is
// replaced and SEAMTRACK_ALLOC_COUNTING is 0: the tests then skip.
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define SEAMTRACK_ALLOC_COUNTING 0
#else
#define SEAMTRACK_ALLOC_COUNTING 1
#endif

namespace seamtrack::test {
inline std::atomic<bool> alloc_armed{false};
inline std::atomic<long> alloc_count{0};
inline thread_local bool t_alloc_armed = false;
inline thread_local long t_alloc_count = 0;

inline void count_allocation() noexcept {
  if (alloc_armed.load(std::memory_order_relaxed)) alloc_count.fetch_add(1, std::memory_order_relaxed);
  if (t_alloc_armed) ++t_alloc_count;
}

/// Arms the all-threads counter for its scope; count() is what was allocated so far.
struct AllocScope {
  AllocScope() {
    alloc_count = 0;
    alloc_armed = true;
  }
  ~AllocScope() { alloc_armed = false; }
  AllocScope(const AllocScope&) = delete;
  AllocScope& operator=(const AllocScope&) = delete;
  long count() const { return alloc_count.load(); }
};
}  // namespace seamtrack::test

#if SEAMTRACK_ALLOC_COUNTING
void* operator new(std::size_t n) {
  seamtrack::test::count_allocation();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  seamtrack::test::count_allocation();
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void* operator new(std::size_t n, std::align_val_t a) {
  seamtrack::test::count_allocation();
  const std::size_t al = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
#endif
