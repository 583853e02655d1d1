// Real-time building blocks: our SpscQueue against moodycamel::ReaderWriterQueue side by
// side (the choice is explained in docs/realtime.md), the latest-value slot, the pose
// history and the lockstep clock's hand-over cost.
//
//   build/bin/seamtrack-bench --benchmark_filter='BM_Spsc|BM_Latest|BM_Pose|BM_Lockstep'
//
// The two-thread benchmarks pin producer and consumer to different CPUs when the machine
// has two (and restore the benchmark thread's affinity afterwards).
#include "seamtrack/runtime/latest_slot.hpp"
#include "seamtrack/runtime/lockstep_clock.hpp"
#include "seamtrack/runtime/periodic.hpp"
#include "seamtrack/runtime/pose_history.hpp"
#include "seamtrack/runtime/rt_thread.hpp"
#include "seamtrack/runtime/spsc_queue.hpp"

#include <benchmark/benchmark.h>
#include <readerwriterqueue/readerwriterqueue.h>

#include <pthread.h>
#include <sched.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

using namespace seamtrack;
using namespace seamtrack::runtime;

namespace {

// About the size of a seam point or a frame reference with its stamp.
struct Item {
  std::uint64_t seq = 0;
  double t_s = 0;
  double x = 0, y = 0;
};

struct OwnQueue {
  explicit OwnQueue(std::size_t n) : q(n) {}
  bool push(const Item& i) noexcept { return q.try_push(i); }
  bool pop(Item& i) noexcept { return q.try_pop(i); }
  SpscQueue<Item> q;
};

struct MoodycamelQueue {
  explicit MoodycamelQueue(std::size_t n) : q(n) {}
  bool push(const Item& i) noexcept { return q.try_enqueue(i); }  // CannotAlloc path
  bool pop(Item& i) noexcept { return q.try_dequeue(i); }
  moodycamel::ReaderWriterQueue<Item> q;
};

// The CPUs this process may use, to pin the two sides apart; restored on destruction.
class Pinning {
 public:
  Pinning() {
    CPU_ZERO(&saved_);
    pthread_getaffinity_np(pthread_self(), sizeof saved_, &saved_);
    for (int c = 0; c < CPU_SETSIZE && cpus_.size() < 2; ++c) {
      if (CPU_ISSET(static_cast<std::size_t>(c), &saved_)) cpus_.push_back(c);
    }
  }
  ~Pinning() { pthread_setaffinity_np(pthread_self(), sizeof saved_, &saved_); }
  int producer() const { return cpus_.size() == 2 ? cpus_[0] : -1; }
  int consumer() const { return cpus_.size() == 2 ? cpus_[1] : -1; }

 private:
  cpu_set_t saved_;
  std::vector<int> cpus_;
};

// One thread: push then pop. The cost of the two operations, uncontended.
template <typename Q>
void push_pop(benchmark::State& state) {
  Q q(1024);
  Item in{}, out{};
  for (auto _ : state) {
    in.seq++;
    benchmark::DoNotOptimize(q.push(in));
    benchmark::DoNotOptimize(q.pop(out));
  }
  benchmark::DoNotOptimize(out);
  state.SetItemsProcessed(state.iterations());
}

// Two threads streaming through a 1024-slot queue: the producer retries when full.
template <typename Q>
void throughput(benchmark::State& state) {
  Pinning pin;
  Q q(static_cast<std::size_t>(state.range(0)));
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> consumed{0};
  std::thread consumer([&] {
    set_current_thread_cpu(pin.consumer());
    Item it{};
    std::uint64_t n = 0;
    while (!stop.load(std::memory_order_relaxed)) {
      while (q.pop(it)) ++n;
    }
    while (q.pop(it)) ++n;
    consumed.store(n);
  });
  set_current_thread_cpu(pin.producer());
  std::uint64_t full = 0;
  Item it{};
  for (auto _ : state) {
    it.seq++;
    while (!q.push(it)) ++full;
  }
  stop.store(true);
  consumer.join();
  state.SetItemsProcessed(static_cast<std::int64_t>(consumed.load()));
  state.counters["full_retries"] = benchmark::Counter(static_cast<double>(full), benchmark::Counter::kAvgIterations);
}

// Round trip: main -> echo thread -> main, one item in flight. Latency of a hand-over.
template <typename Q>
void ping_pong(benchmark::State& state) {
  Pinning pin;
  Q there(64), back(64);
  std::atomic<bool> stop{false};
  std::thread echo([&] {
    set_current_thread_cpu(pin.consumer());
    Item it{};
    while (!stop.load(std::memory_order_relaxed)) {
      if (there.pop(it)) {
        while (!back.push(it)) {
        }
      }
    }
  });
  set_current_thread_cpu(pin.producer());
  Item it{}, got{};
  for (auto _ : state) {
    it.seq++;
    while (!there.push(it)) {
    }
    while (!back.pop(got)) {
    }
  }
  stop.store(true);
  echo.join();
  state.SetItemsProcessed(state.iterations());
}

void BM_SpscOwn_PushPop(benchmark::State& s) { push_pop<OwnQueue>(s); }
void BM_SpscMoodycamel_PushPop(benchmark::State& s) { push_pop<MoodycamelQueue>(s); }
void BM_SpscOwn_Throughput(benchmark::State& s) { throughput<OwnQueue>(s); }
void BM_SpscMoodycamel_Throughput(benchmark::State& s) { throughput<MoodycamelQueue>(s); }
void BM_SpscOwn_PingPong(benchmark::State& s) { ping_pong<OwnQueue>(s); }
void BM_SpscMoodycamel_PingPong(benchmark::State& s) { ping_pong<MoodycamelQueue>(s); }

BENCHMARK(BM_SpscOwn_PushPop);
BENCHMARK(BM_SpscMoodycamel_PushPop);
BENCHMARK(BM_SpscOwn_Throughput)->Arg(64)->Arg(1024)->UseRealTime();
BENCHMARK(BM_SpscMoodycamel_Throughput)->Arg(64)->Arg(1024)->UseRealTime();
BENCHMARK(BM_SpscOwn_PingPong)->UseRealTime();
BENCHMARK(BM_SpscMoodycamel_PingPong)->UseRealTime();

hal::RobotState robot_state(std::uint64_t i) {
  hal::RobotState s;
  s.sequence = i;
  s.t_s = static_cast<double>(i) * 0.004;
  s.base_T_tool = make_transform(rot_z(0.1), Vec3(1, 2, 3));
  return s;
}

void BM_LatestSlot_Write(benchmark::State& state) {
  LatestSlot<hal::RobotState> slot;
  std::uint64_t i = 0;
  for (auto _ : state) slot.write(robot_state(++i));
  benchmark::DoNotOptimize(slot.generation());
}
BENCHMARK(BM_LatestSlot_Write);

void BM_LatestSlot_Read(benchmark::State& state) {
  LatestSlot<hal::RobotState> slot;
  slot.write(robot_state(1));
  hal::RobotState out;
  std::uint64_t gen = 0;
  for (auto _ : state) benchmark::DoNotOptimize(slot.read(out, gen));
  benchmark::DoNotOptimize(out);
}
BENCHMARK(BM_LatestSlot_Read);

// Snapshot + interpolation at a frame time, history of 64 poses (256 ms at 250 Hz).
void BM_PoseHistory_PoseAt(benchmark::State& state) {
  PoseHistory h(static_cast<std::size_t>(state.range(0)));
  for (int i = 0; i < 1000; ++i) {
    StampedPose p;
    p.t_s = 0.004 * i;
    p.pose = make_transform(rot_z(0.001 * i), Vec3(i, 0, 0));
    h.push(p);
  }
  double t = 3.9;
  for (auto _ : state) {
    benchmark::DoNotOptimize(h.pose_at(t));
    t = t > 3.99 ? 3.9 : t + 0.0001;
  }
}
BENCHMARK(BM_PoseHistory_PoseAt)->Arg(16)->Arg(64);

// Two periodic participants (1 ms and 3 ms) for 1 simulated second: cost per wake-up.
void BM_Lockstep_TwoLoops(benchmark::State& state) {
  std::uint64_t wakes = 0;
  for (auto _ : state) {
    LockstepClock clock(0.0);
    std::atomic<std::uint64_t> n{0};
    auto body = [&](LockstepClock::Reservation r, double period) {
      ScopedParticipant p(std::move(r));
      PeriodicLoop loop(clock, period);
      loop.start(0.0);
      while (loop.deadline(loop.cycle() + 1) <= 1.0) {
        loop.wait_next();
        n.fetch_add(1, std::memory_order_relaxed);
      }
    };
    std::thread a(body, clock.reserve("a"), 0.001);
    std::thread b(body, clock.reserve("b"), 0.003);
    a.join();
    b.join();
    wakes += n.load();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(wakes));
}
BENCHMARK(BM_Lockstep_TwoLoops)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
