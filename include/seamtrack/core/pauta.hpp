#pragma once
// Causal embedded Pauta criterion (RTTW §5, eq. 17) for the stream of seam points.
//
// Every point is judged once, in a window of `window` consecutive points centred on it
// (window/2 later points, the rest earlier; at the start of a seam the first full window
// judges all of its first half, flush() judges the last half window at the end). In the
// window a local polynomial in time is fitted per coordinate (degree 0 = the paper's mean;
// default 2, because the seam moves through the window), and the point with the largest
// residual |v| / sigma is rejected while |v| > k * sigma, refitting after each rejection
// until none is left (or too few points remain). sigma is the RMS 3D residual of the OTHER
// active points of the window (externally studentised, so outliers cannot mask each other),
// measured after whitening by the noise's learnt shape (PautaMetric::adaptive) or not
// (euclidean). Points already rejected stay out of the later windows. A point is released
// (pop()) only after window/2 later points have arrived: latency_points().
//
// No allocation after construction, no exceptions after construction.
#include "seamtrack/core/trajectory.hpp"

#include <cstdint>
#include <vector>

namespace seamtrack {

enum class PautaMetric : std::uint8_t {
  euclidean,  // |v| > k * sigma, sigma = RMS of the 3D residuals (eq. 17 in 3D)
  adaptive,   // the same after whitening by the noise's shape (the covariance of the
              // residuals of the last ~200 inliers, trace-normalised; identity for the
              // first 2 * window): equal to euclidean for isotropic noise, and about the
              // isotropic false-rejection rate for anisotropic (full-rank) noise
};

struct PautaConfig {
  int window = 20;              // points per window, >= 5 (RTTW: 20)
  double k_sigma = 2.0;         // reject |residual| > k * sigma (RTTW eq. 17: 2), > 0
  int degree = 2;               // local polynomial in time, 0..3 (0 = deviation from the mean)
  double sigma_floor_mm = 0.01; // sigma never below this: clean data keeps its points
  PautaMetric metric = PautaMetric::adaptive;
};

enum class PautaPush : std::uint8_t {
  ok,
  invalid,       // p_mm or t_s not finite: dropped (counted in stats().invalid)
  out_of_order,  // t_s not after the previous point's: dropped (counted in stats().invalid)
};
const char* to_string(PautaPush s);

struct PautaStats {
  std::uint64_t pushed = 0;      // accepted by push() (finite, in order)
  std::uint64_t accepted = 0;    // judged inliers (released to pop())
  std::uint64_t rejected = 0;    // judged outliers
  std::uint64_t invalid = 0;     // refused by push()
  std::uint64_t overflowed = 0;  // released but lost because pop() was not called
};

class PautaFilter {
 public:
  /// Throws std::invalid_argument on a bad configuration (construction only).
  explicit PautaFilter(const PautaConfig& cfg = {});

  /// Adds the next point. May release points (pop them after every push).
  PautaPush push(const SeamPoint& p) noexcept;
  /// Next released inlier, oldest first; false when none is waiting.
  bool pop(SeamPoint& out) noexcept;
  /// End of the seam: judges the points still waiting with the last (partial) window.
  void flush() noexcept;
  /// Forgets everything (statistics too).
  void reset() noexcept;

  /// Points a released point has seen after it: the latency the filter adds, in points.
  int latency_points() const noexcept { return cfg_.window / 2; }
  /// Capture time of the newest point pushed minus that of the last point judged (s); the
  /// latency the filter adds right now, 0 before the first judgement.
  double latency_s() const noexcept { return latency_s_; }
  /// Points pushed but not judged yet.
  int pending() const noexcept;
  const PautaStats& stats() const noexcept { return stats_; }
  const PautaConfig& config() const noexcept { return cfg_; }

 private:
  enum : std::uint8_t { kUnjudged = 0, kAccepted = 1, kRejected = 2 };
  void judge_up_to(std::uint64_t last_seq) noexcept;  // judges next_judge_..last_seq
  void release(const SeamPoint& p) noexcept;
  std::size_t slot(std::uint64_t seq) const noexcept { return static_cast<std::size_t>(seq % w_); }

  PautaConfig cfg_;
  std::uint64_t w_;
  // Input ring: the last `window` points and their verdicts.
  std::vector<SeamPoint> ring_;
  std::vector<std::uint8_t> state_;
  std::uint64_t next_seq_ = 0;    // sequence number of the next point pushed
  std::uint64_t next_judge_ = 0;  // sequence number of the next point to judge
  double last_t_ = 0;
  bool have_last_ = false;
  double latency_s_ = 0;
  // Scratch for the fits (window entries each).
  std::vector<double> u_;
  std::vector<Vec3> p_;
  std::vector<Vec3> r_;
  std::vector<double> q_;
  std::vector<std::uint8_t> use_;
  std::vector<std::uint64_t> seq_;
  // Output ring of released inliers.
  std::vector<SeamPoint> out_;
  std::size_t out_head_ = 0, out_count_ = 0;
  PautaStats stats_;
  // Noise shape for PautaMetric::adaptive: covariance of inlier residuals.
  static constexpr double kShapeMemory = 200;
  Mat3 shape_ = Mat3::Zero();
  std::uint64_t shape_count_ = 0;
};

}  // namespace seamtrack
