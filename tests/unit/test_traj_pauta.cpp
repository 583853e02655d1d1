// Causal embedded Pauta criterion (RTTW §5, eq. 17): outliers out, good points kept,
// causality and latency.
#include "seamtrack/core/pauta.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <random>
#include <set>
#include <vector>

using namespace seamtrack;

namespace {

using Curve = std::function<Vec3(double)>;  // position at time t (s)

// The seams of the tests, 8 mm/s as in config/sim-cell.yaml.
Vec3 line_x(double t) { return {100 + 8 * t, 50, 20}; }
Vec3 line_y(double t) { return {-30, 200 - 8 * t, 15}; }
Vec3 spatial(double t) {  // a helix of radius 40, 8 mm/s around, climbing 2 mm/s
  const double w = 8.0 / 40.0;
  return {40 * std::cos(w * t), 40 * std::sin(w * t), 5 + 2 * t};
}

struct Sample {
  SeamPoint p;
  bool outlier = false;
};

// n points at 10 fps, isotropic Gaussian noise, a fraction of outliers displaced 1..5 mm in a
// uniformly random direction.
std::vector<Sample> make_stream(const Curve& c, int n, double noise_mm, double outlier_frac, unsigned seed,
                                double fps = 10.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<Sample> out;
  out.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    Sample s;
    s.p.t_s = i / fps;
    s.p.p_mm = c(s.p.t_s) + noise_mm * Vec3(g(rng), g(rng), g(rng));
    if (u01(rng) < outlier_frac) {
      Vec3 dir(g(rng), g(rng), g(rng));
      dir.normalize();
      s.p.p_mm += (1.0 + 4.0 * u01(rng)) * dir;
      s.outlier = true;
    }
    out.push_back(s);
  }
  return out;
}

struct Outcome {
  int outliers = 0, good = 0;
  int outliers_kept = 0, good_removed = 0;
  int released = 0;
};

// Runs a stream through a filter; released points are identified by their time stamp.
Outcome run(const std::vector<Sample>& s, const PautaConfig& cfg = {}) {
  PautaFilter f(cfg);
  std::set<double> kept;
  SeamPoint out;
  for (const Sample& x : s) {
    EXPECT_EQ(f.push(x.p), PautaPush::ok);
    while (f.pop(out)) kept.insert(out.t_s);
  }
  f.flush();
  while (f.pop(out)) kept.insert(out.t_s);
  Outcome o;
  for (const Sample& x : s) {
    const bool k = kept.count(x.p.t_s) > 0;
    if (x.outlier) {
      ++o.outliers;
      if (k) ++o.outliers_kept;
    } else {
      ++o.good;
      if (!k) ++o.good_removed;
    }
  }
  o.released = static_cast<int>(kept.size());
  EXPECT_EQ(f.stats().accepted + f.stats().rejected, s.size());
  EXPECT_EQ(f.stats().accepted, static_cast<std::uint64_t>(o.released));
  EXPECT_EQ(f.pending(), 0);
  return o;
}

}  // namespace

TEST(TrajPauta, RemovesAllOutliersAndFewGoodPointsOnStraightAndSpatialSeams) {
  const struct {
    const char* name;
    Curve c;
  } curves[] = {{"line along X", line_x}, {"line along Y", line_y}, {"spatial helix", spatial}};
  int total_good = 0, total_removed = 0, total_outliers = 0;
  unsigned curve_index = 0;
  for (const auto& cv : curves) {
    ++curve_index;
    for (unsigned seed = 1; seed <= 10; ++seed) {
      const auto s = make_stream(cv.c, 2000, 0.05, 0.05, seed * 7919u + 101u * curve_index);
      const Outcome o = run(s);
      EXPECT_EQ(o.outliers_kept, 0) << cv.name << " seed " << seed;
      EXPECT_LT(o.good_removed, 0.02 * o.good) << cv.name << " seed " << seed;
      total_good += o.good;
      total_removed += o.good_removed;
      total_outliers += o.outliers;
    }
  }
  std::printf("[ figures  ] Pauta: %d outliers all removed; %d of %d good points removed (%.2f %%)\n",
              total_outliers, total_removed, total_good, 100.0 * total_removed / total_good);
}

TEST(TrajPauta, AnisotropicNoiseIsLearntSoFewGoodPointsGo) {
  // Triangulation noise is larger along the viewing ray: 0.02 / 0.03 / 0.08 mm on rotated
  // axes. Measured against the plain 3D RMS, 2 sigma cuts ~4 % of the good points; whitened
  // by the learnt shape, < 1 %, and the outliers still all go.
  auto stream = [](unsigned seed) {
    auto s = make_stream(spatial, 2000, 0.0, 0.05, seed);
    std::mt19937 rng(seed + 1);
    std::normal_distribution<double> g(0.0, 1.0);
    const Mat3 rot = Eigen::AngleAxisd(0.6, Vec3(1, 2, 0.5).normalized()).toRotationMatrix();
    for (Sample& x : s) x.p.p_mm += rot * Vec3(0.02 * g(rng), 0.03 * g(rng), 0.08 * g(rng));
    return s;
  };
  PautaConfig euclid;
  euclid.metric = PautaMetric::euclidean;
  int good = 0, removed_a = 0, removed_e = 0;
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const auto s = stream(seed * 31u);
    const Outcome a = run(s), e = run(s, euclid);
    EXPECT_EQ(a.outliers_kept, 0);
    EXPECT_EQ(e.outliers_kept, 0);
    good += a.good;
    removed_a += a.good_removed;
    removed_e += e.good_removed;
  }
  std::printf("[ figures  ] Pauta, anisotropic noise: good points removed %.2f %% (adaptive), %.2f %% (euclidean)\n",
              100.0 * removed_a / good, 100.0 * removed_e / good);
  EXPECT_LT(removed_a, 0.01 * good);
  EXPECT_GT(removed_e, 0.02 * good);
}

TEST(TrajPauta, CleanSeamKeepsEveryPoint) {
  for (const Curve& c : {Curve(line_x), Curve(line_y), Curve(spatial)}) {
    const auto s = make_stream(c, 500, 0.0, 0.0, 3);
    const Outcome o = run(s);
    EXPECT_EQ(o.good_removed, 0);
    EXPECT_EQ(o.released, 500);
  }
}

TEST(TrajPauta, MeanModelOfThePaperFailsOnAMovingSeamPolynomialDoesNot) {
  // Why the local model is a polynomial in time: over a 20-point window the seam moves
  // ~16 mm, so the deviation from the mean is dominated by the travel and 1-5 mm outliers
  // hide inside 2 sigma.
  const auto s = make_stream(line_x, 2000, 0.05, 0.05, 11);
  PautaConfig mean;
  mean.degree = 0;
  const Outcome o0 = run(s, mean);
  const Outcome o2 = run(s);
  std::printf("[ figures  ] Pauta on a moving seam: mean model keeps %d of %d outliers, quadratic keeps %d\n",
              o0.outliers_kept, o0.outliers, o2.outliers_kept);
  EXPECT_GT(o0.outliers_kept, o0.outliers / 2);
  EXPECT_EQ(o2.outliers_kept, 0);
  // On a stationary point (the paper's image coordinate around a fixed centre) the mean
  // model works.
  const auto still = make_stream([](double) { return Vec3(10, 20, 30); }, 2000, 0.05, 0.05, 12);
  const Outcome os = run(still, mean);
  EXPECT_EQ(os.outliers_kept, 0);
  EXPECT_LT(os.good_removed, 0.02 * os.good);
}

TEST(TrajPauta, ReleasesAPointOnlyAfterHalfAWindowOfLaterPoints) {
  PautaConfig cfg;
  cfg.window = 20;
  PautaFilter f(cfg);
  EXPECT_EQ(f.latency_points(), 10);
  const auto s = make_stream(spatial, 200, 0.05, 0.05, 5);
  SeamPoint out;
  std::uint64_t popped = 0;
  for (std::size_t j = 0; j < s.size(); ++j) {
    f.push(s[j].p);
    const std::uint64_t judged = f.stats().accepted + f.stats().rejected;
    const std::uint64_t expect = j + 1 < 20 ? 0 : j + 1 - 10;
    ASSERT_EQ(judged, expect) << "after point " << j;
    while (f.pop(out)) {
      // Every released point has at least window/2 later points behind it.
      EXPECT_LE(out.t_s, s[j].p.t_s - 10 * 0.1 + 1e-9);
      ++popped;
    }
    EXPECT_EQ(popped, f.stats().accepted);
    if (j >= 19) {
      EXPECT_EQ(f.pending(), 10);
      EXPECT_NEAR(f.latency_s(), 1.0, 1e-9);
    }
  }
}

TEST(TrajPauta, VerdictDoesNotDependOnPointsBeyondHalfAWindow) {
  // Two streams equal up to point K, different after it: the verdicts on points up to
  // K - window/2 must be identical (nothing later could have been seen).
  const int K = 120;
  auto a = make_stream(spatial, 300, 0.05, 0.05, 21);
  auto b = a;
  std::mt19937 rng(99);
  std::normal_distribution<double> g(0.0, 2.0);
  for (std::size_t j = K + 1; j < b.size(); ++j) b[j].p.p_mm += Vec3(g(rng), g(rng), g(rng));
  auto verdicts = [](const std::vector<Sample>& s) {
    PautaFilter f;
    std::set<double> kept;
    SeamPoint out;
    for (const Sample& x : s) {
      f.push(x.p);
      while (f.pop(out)) kept.insert(out.t_s);
    }
    return kept;
  };
  const auto ka = verdicts(a), kb = verdicts(b);
  for (int j = 0; j <= K - 10; ++j) {
    const double t = a[static_cast<std::size_t>(j)].p.t_s;
    EXPECT_EQ(ka.count(t), kb.count(t)) << "point " << j;
  }
}

TEST(TrajPauta, CountsAndRefusesBadInput) {
  PautaFilter f;
  SeamPoint p;
  p.t_s = 1.0;
  p.p_mm = Vec3(1, 2, 3);
  EXPECT_EQ(f.push(p), PautaPush::ok);
  EXPECT_EQ(f.push(p), PautaPush::out_of_order);  // same time
  p.t_s = 0.5;
  EXPECT_EQ(f.push(p), PautaPush::out_of_order);
  p.t_s = 2.0;
  p.p_mm.x() = std::nan("");
  EXPECT_EQ(f.push(p), PautaPush::invalid);
  p.p_mm = Vec3(1, 2, 3);
  p.t_s = std::numeric_limits<double>::infinity();
  EXPECT_EQ(f.push(p), PautaPush::invalid);
  EXPECT_EQ(f.stats().pushed, 1u);
  EXPECT_EQ(f.stats().invalid, 4u);
  // Non-finite side directions and camera are sanitised, not refused.
  p.t_s = 3.0;
  p.side_l = Vec3::Constant(std::nan(""));
  p.camera_mm = Vec3::Constant(std::nan(""));
  p.has_camera = true;
  EXPECT_EQ(f.push(p), PautaPush::ok);
  f.flush();
  SeamPoint out;
  ASSERT_TRUE(f.pop(out));
  ASSERT_TRUE(f.pop(out));
  EXPECT_TRUE(out.side_l.isZero());
  EXPECT_FALSE(out.has_camera);
  EXPECT_FALSE(f.pop(out));
  PautaConfig bad;
  bad.window = 4;
  EXPECT_THROW(PautaFilter{bad}, std::invalid_argument);
  bad = {};
  bad.k_sigma = 0;
  EXPECT_THROW(PautaFilter{bad}, std::invalid_argument);
  bad = {};
  bad.degree = 4;
  EXPECT_THROW(PautaFilter{bad}, std::invalid_argument);
}

TEST(TrajPauta, OverflowWhenNotPoppedIsCounted) {
  PautaConfig cfg;
  cfg.window = 10;
  PautaFilter f(cfg);
  const auto s = make_stream(line_x, 100, 0.0, 0.0, 1);
  for (const Sample& x : s) f.push(x.p);  // never popped: output ring holds 2 * window
  EXPECT_EQ(f.stats().accepted, 95u);
  EXPECT_EQ(f.stats().overflowed, 95u - 20u);
  f.reset();
  EXPECT_EQ(f.stats().accepted, 0u);
  EXPECT_EQ(f.pending(), 0);
}
