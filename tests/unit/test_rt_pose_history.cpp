#include "seamtrack/runtime/pose_history.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>
#include <vector>

using seamtrack::StampedPose;
using seamtrack::Transform;
using seamtrack::Vec3;
using seamtrack::runtime::PoseHistory;

namespace {

// A pose whose translation encodes its time: x = 1000 t, y = -2 t, z = 5; rotation about z by t.
StampedPose pose_for(double t) {
  StampedPose p;
  p.t_s = t;
  p.pose = seamtrack::make_transform(seamtrack::rot_z(t), Vec3(1000 * t, -2 * t, 5));
  return p;
}

}  // namespace

TEST(RtPoseHistory, InterpolatesLikeCorePoseAt) {
  PoseHistory h(8);
  EXPECT_FALSE(h.pose_at(0.0).has_value());
  std::vector<StampedPose> ref;
  for (int i = 0; i < 5; ++i) {
    const auto p = pose_for(0.004 * i);
    ASSERT_TRUE(h.push(p));
    ref.push_back(p);
  }
  for (double t : {0.0, 0.001, 0.0042, 0.0099, 0.016}) {
    const auto got = h.pose_at(t);
    const auto want = seamtrack::pose_at(ref, t);
    ASSERT_TRUE(got.has_value()) << t;
    ASSERT_TRUE(want.has_value()) << t;
    EXPECT_TRUE(got->isApprox(*want, 1e-12)) << t;
    EXPECT_NEAR(got->translation().x(), 1000 * t, 1e-9);
  }
  EXPECT_FALSE(h.pose_at(0.017).has_value());  // after the newest sample
  EXPECT_FALSE(h.pose_at(-0.001).has_value());
  // Within the extrapolation margin, on either side: the same as core on the whole history.
  for (double t : {0.017, -0.001}) {
    const auto got = h.pose_at(t, 0.002);
    const auto want = seamtrack::pose_at(ref, t, 0.002);
    ASSERT_TRUE(got.has_value()) << t;
    ASSERT_TRUE(want.has_value()) << t;
    EXPECT_TRUE(got->isApprox(*want, 1e-12)) << t;
  }
  // Every time across the history, interpolated or extrapolated, matches core.
  for (double t = -0.003; t < 0.02; t += 0.0003) {
    const auto got = h.pose_at(t, 0.0025);
    const auto want = seamtrack::pose_at(ref, t, 0.0025);
    ASSERT_EQ(got.has_value(), want.has_value()) << t;
    if (got) {
      EXPECT_TRUE(got->isApprox(*want, 1e-12)) << t;
    }
  }
}

TEST(RtPoseHistory, KeepsTheNewestCapacityEntriesSorted) {
  PoseHistory h(4);
  for (int i = 0; i < 11; ++i) ASSERT_TRUE(h.push(pose_for(0.01 * i)));
  const auto s = h.snapshot();
  ASSERT_EQ(s.size(), 4u);
  for (std::size_t i = 0; i < s.size(); ++i) EXPECT_DOUBLE_EQ(s[i].t_s, 0.01 * static_cast<double>(7 + i));
  EXPECT_EQ(h.pushed(), 11u);
  EXPECT_FALSE(h.pose_at(0.05).has_value());  // fell out of the history
}

TEST(RtPoseHistory, RejectsTimeGoingBackwardsOrNotFinite) {
  PoseHistory h(4);
  ASSERT_TRUE(h.push(pose_for(1.0)));
  EXPECT_FALSE(h.push(pose_for(1.0)));
  EXPECT_FALSE(h.push(pose_for(0.5)));
  EXPECT_FALSE(h.push(pose_for(std::numeric_limits<double>::quiet_NaN())));
  EXPECT_TRUE(h.push(pose_for(1.5)));
  EXPECT_EQ(h.rejected(), 3u);
  EXPECT_EQ(h.snapshot().size(), 2u);
  EXPECT_THROW(PoseHistory(1), std::invalid_argument);
}

// Writer at full speed, reader interpolating concurrently: every snapshot is sorted and
// each interpolated pose matches the encoding of its time (no torn or mixed entries).
TEST(RtPoseHistory, ConcurrentWriterAndReaderStayConsistent) {
  PoseHistory h(16);
  constexpr int kWrites = 20000;
  constexpr std::uint64_t kInterpolations = 2000;
  constexpr double kDt = 0.001;
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> snapshots{0}, hits{0};
  std::uint64_t bad = 0;
  std::thread reader([&] {
    while (!done.load(std::memory_order_acquire)) {
      const auto s = h.snapshot();
      snapshots.fetch_add(1, std::memory_order_relaxed);
      for (std::size_t i = 0; i < s.size(); ++i) {
        if (i > 0 && !(s[i].t_s > s[i - 1].t_s)) ++bad;
        if (std::abs(s[i].pose.translation().x() - 1000 * s[i].t_s) > 1e-9) ++bad;
      }
      if (s.size() >= 2) {
        const double t = 0.5 * (s.front().t_s + s.back().t_s);
        const auto p = seamtrack::pose_at(s, t);
        if (!p || std::abs(p->translation().x() - 1000 * t) > 1e-6) {
          ++bad;
        } else {
          hits.fetch_add(1, std::memory_order_relaxed);
        }
      }
    }
  });
  while (snapshots.load() == 0) std::this_thread::yield();
  // Keep writing until the reader has interpolated plenty of times while the writer was
  // busy (bounded by wall time). The occasional yield lets the reader in even when both
  // threads share one CPU.
  const auto t_end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  int i = 1;
  for (; (i <= kWrites || hits.load(std::memory_order_relaxed) < kInterpolations) &&
         std::chrono::steady_clock::now() < t_end;
       ++i) {
    h.push(pose_for(kDt * i));
    if (i % 1024 == 0) std::this_thread::yield();
  }
  done.store(true, std::memory_order_release);
  reader.join();
  EXPECT_EQ(bad, 0u);
  EXPECT_GE(hits.load(), kInterpolations);
  RecordProperty("writes", i - 1);
  RecordProperty("snapshots", static_cast<int>(snapshots.load()));
  RecordProperty("interpolations", static_cast<int>(hits.load()));
}
