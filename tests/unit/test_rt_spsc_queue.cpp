#include "seamtrack/runtime/spsc_queue.hpp"

#include <gtest/gtest.h>
// moodycamel's queue uses std::atomic_thread_fence, which GCC's -Wtsan rejects under
// ThreadSanitizer (it does not model standalone fences); its test is left out there.
#if !defined(__SANITIZE_THREAD__)
#include <readerwriterqueue/readerwriterqueue.h>
#define SEAMTRACK_TEST_MOODYCAMEL 1
#endif

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>
#include <vector>

using seamtrack::runtime::SpscQueue;

TEST(RtSpscQueue, PushPopInOrderAndCountsDropsWhenFull) {
  SpscQueue<int> q(3);
  EXPECT_EQ(q.capacity(), 3u);
  EXPECT_TRUE(q.empty_approx());
  EXPECT_TRUE(q.try_push(1));
  EXPECT_TRUE(q.try_push(2));
  EXPECT_TRUE(q.try_push(3));
  EXPECT_EQ(q.size_approx(), 3u);
  EXPECT_FALSE(q.try_push(4));
  EXPECT_FALSE(q.try_push(5));
  EXPECT_EQ(q.dropped(), 2u);
  int v = 0;
  ASSERT_TRUE(q.try_pop(v));
  EXPECT_EQ(v, 1);
  EXPECT_TRUE(q.try_push(6));
  for (int want : {2, 3, 6}) {
    ASSERT_TRUE(q.try_pop(v));
    EXPECT_EQ(v, want);
  }
  EXPECT_FALSE(q.try_pop(v));
  EXPECT_EQ(q.size_approx(), 0u);
  EXPECT_EQ(q.dropped(), 2u);
}

TEST(RtSpscQueue, WrapsAroundManyTimes) {
  SpscQueue<std::uint64_t> q(5);
  std::uint64_t next_in = 0, next_out = 0;
  for (int round = 0; round < 1000; ++round) {
    const int n = 1 + round % 5;
    for (int i = 0; i < n; ++i) ASSERT_TRUE(q.try_push(next_in++));
    ASSERT_EQ(q.size_approx(), static_cast<std::size_t>(n));
    std::uint64_t v = 0;
    while (q.try_pop(v)) ASSERT_EQ(v, next_out++);
  }
  EXPECT_EQ(next_in, next_out);
  EXPECT_EQ(q.dropped(), 0u);
}

TEST(RtSpscQueue, ZeroCapacityBecomesOne) {
  SpscQueue<int> q(0);
  EXPECT_EQ(q.capacity(), 1u);
  EXPECT_TRUE(q.try_push(7));
  EXPECT_FALSE(q.try_push(8));
}

TEST(RtSpscQueue, MoveOnlyElementsAndDestructionOfLeftovers) {
  auto tracker = std::make_shared<int>(0);
  {
    SpscQueue<std::shared_ptr<int>> q(4);
    ASSERT_TRUE(q.try_push(tracker));
    ASSERT_TRUE(q.try_push(tracker));
    EXPECT_EQ(tracker.use_count(), 3);
    std::shared_ptr<int> out;
    ASSERT_TRUE(q.try_pop(out));
    EXPECT_EQ(tracker.use_count(), 3);  // moved out, not copied
    out.reset();
    EXPECT_EQ(tracker.use_count(), 2);
  }  // the element left in the queue is destroyed with it
  EXPECT_EQ(tracker.use_count(), 1);

  SpscQueue<std::unique_ptr<int>> uq(2);
  ASSERT_TRUE(uq.try_emplace(std::make_unique<int>(42)));
  std::unique_ptr<int> u;
  ASSERT_TRUE(uq.try_pop(u));
  EXPECT_EQ(*u, 42);
}

TEST(RtSpscQueue, IndicesLiveOnSeparateCacheLines) {
  EXPECT_EQ(alignof(SpscQueue<int>), seamtrack::runtime::kCacheLineSize);
  EXPECT_GE(sizeof(SpscQueue<int>), 4 * seamtrack::runtime::kCacheLineSize);
}

// Two threads, a small queue, every element arrives once and in order; pushes that found
// the queue full are exactly the drops.
TEST(RtSpscQueue, TwoThreadsDeliverInOrderAndCountDropsExactly) {
  constexpr std::uint64_t kN = 200000;
  SpscQueue<std::uint64_t> q(16);
  std::uint64_t accepted = 0, attempted = 0;
  std::atomic<bool> producer_done{false}, consumer_up{false};
  std::thread producer([&] {
    while (!consumer_up.load()) std::this_thread::yield();
    // Attempt kN pushes, and go on until 20000 got through (so the two threads really
    // overlapped, even on a loaded machine).
    // A yield now and then when full lets the consumer in when both share one CPU.
    for (std::uint64_t i = 0; i < kN || accepted < 20000; ++i) {
      if (q.try_push(i)) {
        ++accepted;
      } else if (i % 64 == 0) {
        std::this_thread::yield();
      }
      ++attempted;
    }
    producer_done.store(true, std::memory_order_release);
  });
  std::vector<std::uint64_t> got;
  got.reserve(kN);
  std::thread consumer([&] {
    std::uint64_t v = 0;
    std::uint64_t empty = 0;
    consumer_up.store(true);
    for (;;) {
      const bool finished = producer_done.load(std::memory_order_acquire);
      if (q.try_pop(v)) {
        got.push_back(v);
      } else if (finished) {
        break;  // empty after the producer finished: nothing more will come
      } else if (++empty % 64 == 0) {
        std::this_thread::yield();
      }
    }
  });
  producer.join();
  consumer.join();
  EXPECT_EQ(got.size(), accepted);
  EXPECT_EQ(accepted + q.dropped(), attempted);
  EXPECT_GE(attempted, kN);
  for (std::size_t i = 1; i < got.size(); ++i) ASSERT_LT(got[i - 1], got[i]) << "at " << i;
  EXPECT_GE(got.size(), 20000u);
  RecordProperty("dropped", static_cast<int>(q.dropped()));
}

// The alternative considered (docs/realtime.md): moodycamel::ReaderWriterQueue preallocates
// at construction and try_enqueue takes its CannotAlloc path, so it never grows. Its
// capacity is rounded up, which is why we do not use it for exact-capacity stage queues.
#ifdef SEAMTRACK_TEST_MOODYCAMEL
TEST(RtSpscQueue, MoodycamelTryEnqueueNeverGrowsButRoundsCapacityUp) {
  moodycamel::ReaderWriterQueue<int> q(10);
  const std::size_t cap = q.max_capacity();
  EXPECT_GE(cap, 10u);
  int accepted = 0;
  for (int i = 0; i < 1000; ++i) accepted += q.try_enqueue(i) ? 1 : 0;
  EXPECT_EQ(static_cast<std::size_t>(accepted), cap);
  EXPECT_EQ(q.max_capacity(), cap);  // no new block was allocated
  int v = 0;
  while (q.try_dequeue(v)) {
  }
  for (int i = 0; i < 1000; ++i) (void)q.try_enqueue(i);
  EXPECT_EQ(q.max_capacity(), cap);
  RecordProperty("moodycamel_capacity_for_10", static_cast<int>(cap));
}
#endif
