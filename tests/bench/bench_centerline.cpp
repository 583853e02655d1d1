// Stripe centre line speed (include/seamtrack/extract/centerline.hpp): tracked (steady
// state: the previous frame's line as the prior) and cold (whole-frame search), barycentre
// and Steger, at 1536x1024 and 2592x2048, against the memory floor (one pass summing every
// pixel of the same frame) in the same run.
//
//   build/bin/seamtrack-bench --benchmark_filter='CenterLine|MemoryFloor' --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include "bench_frames.hpp"
#include "seamtrack/extract/centerline.hpp"

#include <benchmark/benchmark.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

using namespace seamtrack;
using namespace seamtrack::extract;

namespace {

using bench::Frame;
using bench::frame;

CenterLineParams params(CenterMethod m) {
  CenterLineParams p;
  p.method = m;
  p.expected_fwhm_px = 5;
  return p;
}

void run(benchmark::State& state, bool large, bool tracked, CenterMethod m) {
  const Frame& f = frame(large);
  CenterLineExtractor x(f.width, f.height, params(m));
  CenterLine prior, out;
  prior.allocate(f.width);
  out.allocate(f.width);
  x.extract(f.view(), nullptr, prior);
  for (auto _ : state) {
    const int n = x.extract(f.view(), tracked ? &prior : nullptr, out);
    benchmark::DoNotOptimize(n);
    benchmark::ClobberMemory();
  }
  state.counters["valid"] = out.valid_count;
  state.counters["roi_rows"] = out.roi_v1 - out.roi_v0 + 1;
}

// The memory floor: one pass summing every pixel of the frame.
void memory_floor(benchmark::State& state, bool large) {
  const Frame& f = frame(large);
  for (auto _ : state) {
    std::uint32_t s = 0;
    for (int y = 0; y < f.height; ++y) {
      const std::uint8_t* r = f.img.row(y);
      for (int x = 0; x < f.width; ++x) s += r[x];
    }
    benchmark::DoNotOptimize(s);
    benchmark::ClobberMemory();
  }
}

const bool registered = [] {
  for (bool large : {false, true}) {
    const std::string size = large ? "/2592x2048" : "/1536x1024";
    benchmark::RegisterBenchmark(("BM_MemoryFloor" + size).c_str(), [large](benchmark::State& s) { memory_floor(s, large); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_CenterLineTracked" + size).c_str(),
                                 [large](benchmark::State& s) { run(s, large, true, CenterMethod::barycentre); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_CenterLineCold" + size).c_str(),
                                 [large](benchmark::State& s) { run(s, large, false, CenterMethod::barycentre); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_CenterLineTrackedSteger" + size).c_str(),
                                 [large](benchmark::State& s) { run(s, large, true, CenterMethod::steger); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_CenterLineColdSteger" + size).c_str(),
                                 [large](benchmark::State& s) { run(s, large, false, CenterMethod::steger); })
        ->Unit(benchmark::kMillisecond);
  }
  return true;
}();

}  // namespace
