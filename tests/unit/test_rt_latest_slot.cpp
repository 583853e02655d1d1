#include "seamtrack/runtime/latest_slot.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

using seamtrack::runtime::LatestSlot;

namespace {

// Every field carries the same number, so a torn copy is visible.
struct Wide {
  std::uint64_t a[24] = {};
};

}  // namespace

TEST(RtLatestSlot, FalseUntilWrittenThenLatestWithGeneration) {
  LatestSlot<Wide> slot;
  Wide w;
  std::uint64_t gen = 99;
  EXPECT_FALSE(slot.written());
  EXPECT_EQ(slot.generation(), 0u);
  EXPECT_FALSE(slot.read(w, gen));
  EXPECT_EQ(gen, 99u);  // untouched
  for (std::uint64_t i = 1; i <= 3; ++i) {
    Wide v;
    for (auto& x : v.a) x = i * 10;
    slot.write(v);
  }
  ASSERT_TRUE(slot.read(w, gen));
  EXPECT_EQ(gen, 3u);
  EXPECT_EQ(slot.generation(), 3u);
  for (auto x : w.a) EXPECT_EQ(x, 30u);
}

TEST(RtLatestSlot, HoldsRobotStateWithEigenTransform) {
  LatestSlot<seamtrack::hal::RobotState> slot;
  seamtrack::hal::RobotState s;
  s.sequence = 7;
  s.t_s = 1.25;
  s.base_T_tool = seamtrack::Transform::Identity();
  s.base_T_tool.translation() = seamtrack::Vec3(1, 2, 3);
  s.link = seamtrack::hal::RobotLink::connected;
  slot.write(s);
  seamtrack::hal::RobotState out;
  std::uint64_t gen = 0;
  ASSERT_TRUE(slot.read(out, gen));
  EXPECT_EQ(gen, 1u);
  EXPECT_EQ(out.sequence, 7u);
  EXPECT_EQ(out.t_s, 1.25);
  EXPECT_EQ(out.base_T_tool.translation(), seamtrack::Vec3(1, 2, 3));
  EXPECT_EQ(out.link, seamtrack::hal::RobotLink::connected);
}

// One writer as fast as it can, three readers: every copy is consistent (never torn),
// generations never go backwards, and the value matches its generation.
TEST(RtLatestSlot, ConcurrentReadersNeverSeeTornValues) {
  LatestSlot<Wide> slot;
  constexpr std::uint64_t kWrites = 50000;
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> bad{0}, reads{0}, busy{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 3; ++r) {
    readers.emplace_back([&] {
      std::uint64_t last = 0;
      Wide w;
      while (!done.load(std::memory_order_acquire)) {
        std::uint64_t gen = 0;
        if (!slot.read(w, gen)) {
          if (slot.written()) busy.fetch_add(1, std::memory_order_relaxed);
          continue;
        }
        reads.fetch_add(1, std::memory_order_relaxed);
        bool ok = gen >= last && w.a[0] == gen;
        for (auto x : w.a) ok = ok && x == w.a[0];
        if (!ok) bad.fetch_add(1, std::memory_order_relaxed);
        last = gen;
      }
    });
  }
  std::uint64_t i = 1;
  Wide v;
  for (auto& x : v.a) x = i;
  slot.write(v);
  while (reads.load() == 0) std::this_thread::yield();  // overlap for sure
  // Keep writing until the readers have done plenty of reads while the writer was busy.
  for (++i; i <= kWrites || reads.load(std::memory_order_relaxed) < 5000; ++i) {
    for (auto& x : v.a) x = i;
    slot.write(v);
  }
  done.store(true, std::memory_order_release);
  for (auto& t : readers) t.join();
  EXPECT_EQ(bad.load(), 0u);
  EXPECT_GE(reads.load(), 5000u);
  EXPECT_EQ(slot.generation(), i - 1);
  RecordProperty("reads", static_cast<int>(reads.load()));
  RecordProperty("gave_up", static_cast<int>(busy.load()));
}
