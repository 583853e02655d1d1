#include "seamtrack/runtime/frame_pool.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

using seamtrack::runtime::FramePool;

TEST(RtFramePool, HandsOutEveryBufferOnceThenCountsExhaustion) {
  FramePool pool(3, 64, 48);
  EXPECT_EQ(pool.count(), 3u);
  std::set<FramePool::Handle> seen;
  for (int i = 0; i < 3; ++i) {
    FramePool::Handle h = 99;
    ASSERT_TRUE(pool.acquire(h));
    EXPECT_LT(h, 3u);
    seen.insert(h);
    EXPECT_EQ(pool.frame(h).image.width, 64);
    EXPECT_EQ(pool.frame(h).image.height, 48);
  }
  EXPECT_EQ(seen.size(), 3u);
  FramePool::Handle h = 99;
  EXPECT_FALSE(pool.acquire(h));
  EXPECT_FALSE(pool.acquire(h));
  EXPECT_EQ(h, 99u);
  EXPECT_EQ(pool.exhausted(), 2u);
  EXPECT_EQ(pool.misuse(), 0u);
}

TEST(RtFramePool, RoundTripMovesHandlesNotPixels) {
  FramePool pool(2, 16, 8);
  std::vector<const std::uint8_t*> buffers;
  for (FramePool::Handle i = 0; i < 2; ++i) buffers.push_back(pool.frame(i).image.data());
  for (int cycle = 0; cycle < 10; ++cycle) {
    FramePool::Handle h = 0;
    ASSERT_TRUE(pool.acquire(h));
    auto& f = pool.frame(h);
    f.image.at(3, 2) = static_cast<std::uint8_t>(cycle);
    f.t_s = cycle * 0.01;
    f.sequence = static_cast<std::uint64_t>(cycle);
    ASSERT_TRUE(pool.publish(h));
    FramePool::Handle r = 99;
    ASSERT_TRUE(pool.next_ready(r));
    EXPECT_EQ(r, h);
    EXPECT_EQ(pool.frame(r).image.data(), buffers[r]);  // same buffer, no copy
    EXPECT_EQ(pool.frame(r).image.at(3, 2), cycle);
    EXPECT_EQ(pool.frame(r).sequence, static_cast<std::uint64_t>(cycle));
    ASSERT_TRUE(pool.release(r));
  }
  FramePool::Handle r = 0;
  EXPECT_FALSE(pool.next_ready(r));
  EXPECT_EQ(pool.free_approx(), 2u);
  EXPECT_EQ(pool.exhausted(), 0u);
}

TEST(RtFramePool, RefusesAndCountsMisuse) {
  FramePool pool(2, 4, 4);
  FramePool::Handle h = 0;
  ASSERT_TRUE(pool.acquire(h));
  EXPECT_FALSE(pool.release(h));   // capture owns it, not extraction
  EXPECT_FALSE(pool.publish(7));   // no such handle
  ASSERT_TRUE(pool.publish(h));
  EXPECT_FALSE(pool.publish(h));   // already published
  FramePool::Handle r = 0;
  ASSERT_TRUE(pool.next_ready(r));
  ASSERT_TRUE(pool.release(r));
  EXPECT_FALSE(pool.release(r));   // double release
  EXPECT_EQ(pool.misuse(), 4u);
  EXPECT_EQ(pool.free_approx(), 2u);  // the pool is intact
}

TEST(RtFramePool, RejectsBadSizesAtStartUp) {
  EXPECT_THROW(FramePool(0, 4, 4), std::invalid_argument);
  EXPECT_THROW(FramePool(2, 0, 4), std::invalid_argument);
}

// Capture and extraction on their own threads: every published frame arrives once, in
// order, with the pixels capture wrote; frames capture could not get are counted.
TEST(RtFramePool, CaptureAndExtractionThreads) {
  FramePool pool(4, 32, 8);
  constexpr std::uint64_t kFrames = 20000;
  std::atomic<bool> capture_done{false}, extraction_up{false};
  std::uint64_t published = 0;
  std::thread capture([&] {
    while (!extraction_up.load()) std::this_thread::yield();
    for (std::uint64_t seq = 0; seq < kFrames; ++seq) {
      FramePool::Handle h = 0;
      if (!pool.acquire(h)) continue;
      auto& f = pool.frame(h);
      for (int x = 0; x < f.image.width; ++x) f.image.at(x, 5) = static_cast<std::uint8_t>(seq & 0xff);
      f.sequence = seq;
      if (pool.publish(h)) ++published;
    }
    capture_done.store(true, std::memory_order_release);
  });
  std::uint64_t received = 0, bad = 0, last = 0;
  std::thread extraction([&] {
    extraction_up.store(true);
    for (;;) {
      const bool finished = capture_done.load(std::memory_order_acquire);
      FramePool::Handle h = 0;
      if (!pool.next_ready(h)) {
        if (finished) break;
        continue;
      }
      const auto& f = pool.frame(h);
      for (int x = 0; x < f.image.width; ++x) bad += f.image.at(x, 5) != (f.sequence & 0xffU) ? 1U : 0U;
      if (received > 0 && f.sequence <= last) ++bad;
      last = f.sequence;
      ++received;
      pool.release(h);
    }
  });
  capture.join();
  extraction.join();
  EXPECT_EQ(bad, 0u);
  EXPECT_EQ(received, published);
  EXPECT_EQ(published + pool.exhausted(), kFrames);
  EXPECT_EQ(pool.misuse(), 0u);
}
