// Full per-frame extraction (include/seamtrack/extract/extractor.hpp: centre line, joint
// features, Kalman gate, pixel -> camera-frame point) on rendered V-groove frames with
// moderate spatter, against a straightforward full-frame OpenCV pipeline and the memory floor
// (BM_MemoryFloor, bench_centerline.cpp), all on one thread, in one run:
//
//   build/bin/seamtrack-bench --benchmark_filter='BM_Extract|BM_BaselineOpenCV|BM_MemoryFloor' --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
// BM_Extract: steady state, the ROI tracked from the previous frame (the same frame again).
// BM_ExtractCold: every frame a first frame (reset(): whole-frame search, no prior).
// BM_BaselineOpenCV: median 3x3, Otsu threshold, morphological open, per-column gray
// barycentre of the kept pixels, one line fitted to each half of the stripe (cv::fitLine),
// and their intersection: what a first implementation on OpenCV would do.
#include "bench_frames.hpp"
#include "seamtrack/extract/extractor.hpp"

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#if SEAMTRACK_HAVE_KCF
#include <opencv2/tracking.hpp>
#endif

#include <string>
#include <vector>

using namespace seamtrack;

namespace {

void extract_run(benchmark::State& state, bool large, bool cold) {
  const bench::Frame& f = bench::frame(large);
  extract::ExtractorParams p;
  p.line.expected_fwhm_px = 5;
  extract::Extractor x(extract::Joint::v_groove, f.width, f.height, p, f.sensor);
  const extract::ExtractResult* r = &x.process(f.view());  // warm-up: the ROI is found
  for (auto _ : state) {
    if (cold) x.reset();
    r = &x.process(f.view());
    benchmark::DoNotOptimize(r->seam_px);
    benchmark::ClobberMemory();
  }
  state.counters["valid"] = r->valid ? 1 : 0;
  state.counters["tracked"] = r->tracked ? 1 : 0;
  state.counters["columns"] = r->line != nullptr ? r->line->valid_count : 0;
}

struct Baseline {
  cv::Mat med, bin, opened, kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
  std::vector<cv::Point2f> left, right;
  cv::Point2f seam;
  int columns = 0;

  void run(const cv::Mat& img) {
    cv::medianBlur(img, med, 3);
    cv::threshold(med, bin, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
    cv::morphologyEx(bin, opened, cv::MORPH_OPEN, kernel);
    left.clear();
    right.clear();
    columns = 0;
    // Per-column gray barycentre of the pixels the mask keeps (RTTW eq. 12).
    std::vector<double> sw(static_cast<std::size_t>(img.cols), 0.0), swv(static_cast<std::size_t>(img.cols), 0.0);
    for (int v = 0; v < img.rows; ++v) {
      const std::uint8_t* g = med.ptr<std::uint8_t>(v);
      const std::uint8_t* m = opened.ptr<std::uint8_t>(v);
      for (int u = 0; u < img.cols; ++u) {
        if (m[u] != 0) {
          sw[static_cast<std::size_t>(u)] += g[u];
          swv[static_cast<std::size_t>(u)] += static_cast<double>(g[u]) * v;
        }
      }
    }
    for (int u = 0; u < img.cols; ++u) {
      const double w = sw[static_cast<std::size_t>(u)];
      if (w <= 0) continue;
      ++columns;
      const cv::Point2f p(static_cast<float>(u), static_cast<float>(swv[static_cast<std::size_t>(u)] / w));
      (u < img.cols / 2 ? left : right).push_back(p);
    }
    if (left.size() < 2 || right.size() < 2) return;
    cv::Vec4f a, b;
    cv::fitLine(left, a, cv::DIST_HUBER, 0, 0.01, 0.01);
    cv::fitLine(right, b, cv::DIST_HUBER, 0, 0.01, 0.01);
    // Intersection of the two lines (the seam point of a two-line joint model).
    const double det = static_cast<double>(a[0]) * b[1] - static_cast<double>(a[1]) * b[0];
    if (std::abs(det) < 1e-12) return;
    const double t = ((static_cast<double>(b[2]) - a[2]) * b[1] - (static_cast<double>(b[3]) - a[3]) * b[0]) / det;
    seam = cv::Point2f(static_cast<float>(a[2] + t * a[0]), static_cast<float>(a[3] + t * a[1]));
  }
};

void baseline_run(benchmark::State& state, bool large) {
  const bench::Frame& f = bench::frame(large);
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);  // one thread, like the extractor
  const cv::Mat img(f.height, f.width, CV_8UC1, const_cast<std::uint8_t*>(f.img.data()),
                    static_cast<std::size_t>(f.img.stride));
  Baseline b;
  for (auto _ : state) {
    b.run(img);
    benchmark::DoNotOptimize(b.seam);
    benchmark::ClobberMemory();
  }
  cv::setNumThreads(threads);
  state.counters["columns"] = b.columns;
}

#if SEAMTRACK_HAVE_KCF
// OpenCV contrib's KCF tracker (MULTI §3.1.1 tracks the joint's ROI with it) updating a
// 256x128 box around the groove, one thread: the cost of the ROI tracking alone, to set
// against BM_Extract (which tracks the stripe itself and finds the joint in the same time).
void kcf_run(benchmark::State& state, bool large) {
  const bench::Frame& f = bench::frame(large);
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const cv::Mat gray(f.height, f.width, CV_8UC1, const_cast<std::uint8_t*>(f.img.data()),
                     static_cast<std::size_t>(f.img.stride));
  cv::Mat bgr;
  cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
  extract::Extractor x(extract::Joint::v_groove, f.width, f.height, {}, f.sensor);
  const extract::ExtractResult& r = x.process(f.view());
  const cv::Point c = r.valid ? cv::Point(static_cast<int>(r.seam_px.x()), static_cast<int>(r.seam_px.y()))
                              : cv::Point(f.width / 2, f.height / 2);
  cv::Rect box(c.x - 128, c.y - 64, 256, 128);
  cv::Ptr<cv::TrackerKCF> kcf = cv::TrackerKCF::create();
  kcf->init(bgr, box);
  bool ok = true;
  for (auto _ : state) {
    ok = kcf->update(bgr, box);
    benchmark::DoNotOptimize(box);
  }
  cv::setNumThreads(threads);
  state.counters["found"] = ok ? 1 : 0;
}
#endif

const bool registered = [] {
  for (bool large : {false, true}) {
    const std::string size = large ? "/2592x2048" : "/1536x1024";
    benchmark::RegisterBenchmark(("BM_Extract" + size).c_str(), [large](benchmark::State& s) { extract_run(s, large, false); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_ExtractCold" + size).c_str(), [large](benchmark::State& s) { extract_run(s, large, true); })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_BaselineOpenCV" + size).c_str(), [large](benchmark::State& s) { baseline_run(s, large); })
        ->Unit(benchmark::kMillisecond);
#if SEAMTRACK_HAVE_KCF
    benchmark::RegisterBenchmark(("BM_KcfRoiUpdate" + size).c_str(), [large](benchmark::State& s) { kcf_run(s, large); })
        ->Unit(benchmark::kMillisecond);
#endif
  }
  return true;
}();

}  // namespace
