#include "seamtrack/core/pauta.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace seamtrack {

// ---- polynomial helper (shared with the tangent fit) ----

Vec3 Poly3d::value(double u) const noexcept {
  Vec3 v = Vec3::Zero();
  double uk = 1;
  for (int k = 0; k <= degree; ++k) {
    v += uk * c.row(k).transpose();
    uk *= u;
  }
  return v;
}

Vec3 Poly3d::derivative(double u) const noexcept {
  Vec3 v = Vec3::Zero();
  double uk = 1;  // u^(k-1)
  for (int k = 1; k <= degree; ++k) {
    v += static_cast<double>(k) * uk * c.row(k).transpose();
    uk *= u;
  }
  return v;
}

bool fit_polynomial(std::span<const double> u, std::span<const Vec3> p, std::span<const std::uint8_t> use,
                    int degree, Poly3d& out) noexcept {
  out.degree = -1;
  out.c.setZero();
  const std::size_t n = u.size();
  if (p.size() != n || (!use.empty() && use.size() != n)) return false;
  int count = 0;
  for (std::size_t j = 0; j < n; ++j) {
    if (use.empty() || use[j] != 0) ++count;
  }
  if (count == 0) return false;
  degree = std::clamp(degree, 0, 3);
  degree = std::min(degree, count - 1);
  for (int deg = degree; deg >= 0; --deg) {
    const int m = deg + 1;
    Eigen::Matrix4d a = Eigen::Matrix4d::Identity();
    a.topLeftCorner(m, m).setZero();
    Eigen::Matrix<double, 4, 3> b = Eigen::Matrix<double, 4, 3>::Zero();
    for (std::size_t j = 0; j < n; ++j) {
      if (!use.empty() && use[j] == 0) continue;
      const double uj = u[j];
      const double basis[4] = {1.0, uj, uj * uj, uj * uj * uj};
      for (int r = 0; r < m; ++r) {
        const double br = basis[r];
        for (int col = 0; col < m; ++col) a(r, col) += br * basis[col];
        b.row(r) += br * p[j].transpose();
      }
    }
    const Eigen::LDLT<Eigen::Matrix4d> ldlt(a);
    if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-12)) continue;
    const Eigen::Matrix<double, 4, 3> sol = ldlt.solve(b);
    if (!sol.allFinite()) continue;
    out.c = sol;
    out.c.bottomRows(4 - m).setZero();
    out.degree = deg;
    return true;
  }
  return false;
}

// ---- PautaFilter ----

const char* to_string(PautaPush s) {
  switch (s) {
    case PautaPush::ok: return "ok";
    case PautaPush::invalid: return "invalid";
    case PautaPush::out_of_order: return "out_of_order";
  }
  return "?";
}

PautaFilter::PautaFilter(const PautaConfig& cfg) : cfg_(cfg), w_(0) {
  if (cfg.window < 5 || cfg.window > 1000) throw std::invalid_argument("PautaConfig.window must be in 5..1000");
  if (!(cfg.k_sigma > 0) || !std::isfinite(cfg.k_sigma)) throw std::invalid_argument("PautaConfig.k_sigma must be > 0");
  if (cfg.degree < 0 || cfg.degree > 3) throw std::invalid_argument("PautaConfig.degree must be in 0..3");
  if (!(cfg.sigma_floor_mm >= 0) || !std::isfinite(cfg.sigma_floor_mm)) {
    throw std::invalid_argument("PautaConfig.sigma_floor_mm must be >= 0");
  }
  w_ = static_cast<std::uint64_t>(cfg.window);
  const auto w = static_cast<std::size_t>(cfg.window);
  ring_.resize(w);
  state_.assign(w, kUnjudged);
  u_.resize(w);
  p_.resize(w);
  use_.resize(w);
  r_.resize(w);
  q_.resize(w);
  seq_.resize(w);
  out_.resize(2 * w);
}

void PautaFilter::reset() noexcept {
  std::fill(state_.begin(), state_.end(), kUnjudged);
  next_seq_ = next_judge_ = 0;
  last_t_ = 0;
  have_last_ = false;
  latency_s_ = 0;
  out_head_ = out_count_ = 0;
  stats_ = {};
  shape_.setZero();
  shape_count_ = 0;
}

int PautaFilter::pending() const noexcept { return static_cast<int>(next_seq_ - next_judge_); }

PautaPush PautaFilter::push(const SeamPoint& in) noexcept {
  if (!std::isfinite(in.t_s) || !in.p_mm.allFinite()) {
    ++stats_.invalid;
    return PautaPush::invalid;
  }
  if (have_last_ && !(in.t_s > last_t_)) {
    ++stats_.invalid;
    return PautaPush::out_of_order;
  }
  SeamPoint p = in;
  if (!p.side_l.allFinite()) p.side_l.setZero();
  if (!p.side_r.allFinite()) p.side_r.setZero();
  if (!p.camera_mm.allFinite()) {
    p.camera_mm.setZero();
    p.has_camera = false;
  }
  last_t_ = p.t_s;
  have_last_ = true;
  const std::size_t s = slot(next_seq_);
  ring_[s] = p;
  state_[s] = kUnjudged;
  ++next_seq_;
  ++stats_.pushed;
  const std::uint64_t half = w_ / 2;
  if (next_seq_ >= w_) {
    const std::uint64_t centre = next_seq_ - 1 - half;
    if (centre >= next_judge_) judge_up_to(centre);
  }
  return PautaPush::ok;
}

void PautaFilter::flush() noexcept {
  if (next_judge_ < next_seq_) judge_up_to(next_seq_ - 1);
}

void PautaFilter::release(const SeamPoint& p) noexcept {
  const std::size_t cap = out_.size();
  if (out_count_ == cap) {  // nobody popped: drop the oldest
    out_head_ = (out_head_ + 1) % cap;
    --out_count_;
    ++stats_.overflowed;
  }
  out_[(out_head_ + out_count_) % cap] = p;
  ++out_count_;
}

bool PautaFilter::pop(SeamPoint& out) noexcept {
  if (out_count_ == 0) return false;
  out = out_[out_head_];
  out_head_ = (out_head_ + 1) % out_.size();
  --out_count_;
  return true;
}

void PautaFilter::judge_up_to(std::uint64_t last_seq) noexcept {
  // The window: every point still in the ring that is not already known to be an outlier.
  const std::uint64_t first = next_seq_ > w_ ? next_seq_ - w_ : 0;
  std::size_t n = 0;
  double tmin = 0, tmax = 0;
  for (std::uint64_t q = first; q < next_seq_; ++q) {
    const std::size_t s = slot(q);
    if (state_[s] == kRejected) continue;
    const double t = ring_[s].t_s;
    if (n == 0) tmin = tmax = t;
    tmin = std::min(tmin, t);
    tmax = std::max(tmax, t);
    u_[n] = t;
    p_[n] = ring_[s].p_mm;
    use_[n] = 1;
    seq_[n] = q;
    ++n;
  }
  const double mid = 0.5 * (tmin + tmax), half = 0.5 * (tmax - tmin);
  for (std::size_t j = 0; j < n; ++j) u_[j] = half > 0 ? (u_[j] - mid) / half : 0.0;

  const std::span<const double> u(u_.data(), n);
  const std::span<const Vec3> pts(p_.data(), n);
  const std::span<const std::uint8_t> use(use_.data(), n);

  // The metric residuals are measured in: the identity (Euclidean), or the inverse of the
  // noise's shape learnt from the residuals of earlier inliers (adaptive).
  Mat3 a = Mat3::Identity();
  const double floor2 = cfg_.sigma_floor_mm * cfg_.sigma_floor_mm;
  if (cfg_.metric == PautaMetric::adaptive && shape_count_ >= 2 * w_) {
    const Mat3 m = shape_ + floor2 * Mat3::Identity();
    const Eigen::LLT<Mat3> llt(3.0 * m / m.trace());
    if (llt.info() == Eigen::Success) a = llt.solve(Mat3::Identity());
  }

  int active = static_cast<int>(n);
  bool resid_valid = false;
  Poly3d poly;
  while (active > 0) {
    resid_valid = false;
    // Keep at least three degrees of freedom (partial windows get a lower degree).
    const int degree = std::clamp(active - 4, 0, cfg_.degree);
    if (!fit_polynomial(u, pts, use, degree, poly)) break;
    const int dof = active - (poly.degree + 1);
    if (dof < 3) break;
    double total = 0;
    for (std::size_t j = 0; j < n; ++j) {
      if (use_[j] == 0) continue;
      r_[j] = p_[j] - poly.value(u_[j]);
      q_[j] = r_[j].dot(a * r_[j]);
      total += q_[j];
    }
    resid_valid = true;
    // Each candidate against the spread of the OTHER points ("externally studentised"):
    // a few outliers in one window cannot hide each other by inflating sigma (masking).
    const double others = static_cast<double>(dof - 1);
    double worst = -1;
    std::size_t worst_j = 0;
    for (std::size_t j = 0; j < n; ++j) {
      if (use_[j] == 0) continue;
      const double sigma2 = std::max(floor2, (total - q_[j]) / others);
      const double z2 = q_[j] / sigma2;  // (|v| / sigma)^2
      if (z2 > worst) {
        worst = z2;
        worst_j = j;
      }
    }
    if (!(worst > cfg_.k_sigma * cfg_.k_sigma)) break;
    use_[worst_j] = 0;
    --active;
  }

  // Verdicts for next_judge_ .. last_seq (all of them are in the window: they are unjudged).
  for (std::size_t j = 0; j < n; ++j) {
    const std::uint64_t q = seq_[j];
    if (q < next_judge_ || q > last_seq) continue;
    const std::size_t s = slot(q);
    if (use_[j] != 0) {
      state_[s] = kAccepted;
      ++stats_.accepted;
      release(ring_[s]);
      if (resid_valid && cfg_.metric == PautaMetric::adaptive) {
        // Running mean, then an exponential one over ~kShapeMemory inliers.
        ++shape_count_;
        const double beta = std::max(1.0 / static_cast<double>(shape_count_), 1.0 / kShapeMemory);
        shape_ = (1 - beta) * shape_ + beta * (r_[j] * r_[j].transpose());
      }
    } else {
      state_[s] = kRejected;
      ++stats_.rejected;
    }
  }
  next_judge_ = last_seq + 1;
  latency_s_ = last_t_ - ring_[slot(last_seq)].t_s;
}

}  // namespace seamtrack
