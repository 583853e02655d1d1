// Reconstruction curves and the model: smoothing spline (eq. 7-10), B-spline (eq. 3-6), edge
// lines and their intersections with the seam (§3.3), the gap (Fig. 12), the whole chain and the
// comparison with a truth.
#include "seamtrack/recon/recon.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

namespace seamtrack::recon {

// ---------------------------------------------------------------------------------------
// Smoothing spline

std::optional<SmoothingSpline> SmoothingSpline::fit(const std::vector<double>& t, const std::vector<Vec3>& y,
                                                    double p, std::string* error) {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return std::optional<SmoothingSpline>{};
  };
  const std::size_t n = t.size();
  if (n != y.size()) return fail("smoothing spline: sites and values differ in number");
  if (n < 3) return fail("smoothing spline: needs at least 3 points (got " + std::to_string(n) + ")");
  if (!(p > 0 && p <= 1)) return fail("smoothing spline: p must be in (0, 1]");
  for (std::size_t i = 0; i + 1 < n; ++i) {
    if (!(t[i + 1] - t[i] > 1e-9)) return fail("smoothing spline: sites must increase strictly");
  }
  const double lambda = (1 - p) / p;
  const Eigen::Index m = static_cast<Eigen::Index>(n) - 2;
  std::vector<double> h(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) h[i] = t[i + 1] - t[i];
  // Q: n x m, R: m x m (three-moment equations).
  std::vector<Eigen::Triplet<double>> qt, rt;
  for (Eigen::Index k = 0; k < m; ++k) {
    const std::size_t i = static_cast<std::size_t>(k) + 1;
    qt.emplace_back(k, k, 1 / h[i - 1]);
    qt.emplace_back(k + 1, k, -1 / h[i - 1] - 1 / h[i]);
    qt.emplace_back(k + 2, k, 1 / h[i]);
    rt.emplace_back(k, k, (h[i - 1] + h[i]) / 3);
    if (k + 1 < m) {
      rt.emplace_back(k, k + 1, h[i] / 6);
      rt.emplace_back(k + 1, k, h[i] / 6);
    }
  }
  Eigen::SparseMatrix<double> Q(static_cast<Eigen::Index>(n), m), R(m, m);
  Q.setFromTriplets(qt.begin(), qt.end());
  R.setFromTriplets(rt.begin(), rt.end());
  Eigen::MatrixX3d Y(static_cast<Eigen::Index>(n), 3);
  for (std::size_t i = 0; i < n; ++i) Y.row(static_cast<Eigen::Index>(i)) = y[i].transpose();
  const Eigen::SparseMatrix<double> Qt = Q.transpose();
  Eigen::SparseMatrix<double> A = R + lambda * (Qt * Q);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
  if (solver.info() != Eigen::Success) return fail("smoothing spline: the system is singular");
  const Eigen::MatrixX3d rhs = Qt * Y;
  const Eigen::MatrixX3d M = solver.solve(rhs);
  if (solver.info() != Eigen::Success || !M.allFinite()) return fail("smoothing spline: solving failed");
  const Eigen::MatrixX3d F = Y - lambda * (Q * M);
  SmoothingSpline s;
  s.t_ = t;
  s.f_.resize(n);
  s.m_.assign(n, Vec3::Zero());
  for (std::size_t i = 0; i < n; ++i) s.f_[i] = F.row(static_cast<Eigen::Index>(i)).transpose();
  for (Eigen::Index k = 0; k < m; ++k) s.m_[static_cast<std::size_t>(k) + 1] = M.row(k).transpose();
  return s;
}

std::size_t SmoothingSpline::span(double t) const {
  const auto it = std::upper_bound(t_.begin(), t_.end(), t);
  const std::size_t i = static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, (it - t_.begin()) - 1));
  return std::min(i, t_.size() - 2);
}

Vec3 SmoothingSpline::point(double t) const {
  if (t < t_.front()) return f_.front() + d1(t_.front()) * (t - t_.front());
  if (t > t_.back()) return f_.back() + d1(t_.back()) * (t - t_.back());
  const std::size_t i = span(t);
  const double h = t_[i + 1] - t_[i], a = t_[i + 1] - t, b = t - t_[i];
  return m_[i] * (a * a * a / (6 * h)) + m_[i + 1] * (b * b * b / (6 * h)) + (f_[i] - m_[i] * (h * h / 6)) * (a / h) +
         (f_[i + 1] - m_[i + 1] * (h * h / 6)) * (b / h);
}

Vec3 SmoothingSpline::d1(double t) const {
  const double tc = std::clamp(t, t_.front(), t_.back());
  const std::size_t i = span(tc);
  const double h = t_[i + 1] - t_[i], a = t_[i + 1] - tc, b = tc - t_[i];
  return -m_[i] * (a * a / (2 * h)) + m_[i + 1] * (b * b / (2 * h)) + (f_[i + 1] - f_[i]) / h -
         (m_[i + 1] - m_[i]) * (h / 6);
}

Vec3 SmoothingSpline::d2(double t) const {
  if (t < t_.front() || t > t_.back()) return Vec3::Zero();
  const std::size_t i = span(t);
  const double h = t_[i + 1] - t_[i], a = t_[i + 1] - t, b = t - t_[i];
  return m_[i] * (a / h) + m_[i + 1] * (b / h);
}

// ---------------------------------------------------------------------------------------
// B-spline

namespace {
void basis(double u, int deriv, double b[4]) {
  const double v = 1 - u;
  if (deriv == 0) {
    b[0] = v * v * v / 6;
    b[1] = (3 * u * u * u - 6 * u * u + 4) / 6;
    b[2] = (-3 * u * u * u + 3 * u * u + 3 * u + 1) / 6;
    b[3] = u * u * u / 6;
  } else if (deriv == 1) {
    b[0] = -v * v / 2;
    b[1] = (3 * u * u - 4 * u) / 2;
    b[2] = (-3 * u * u + 2 * u + 1) / 2;
    b[3] = u * u / 2;
  } else {
    b[0] = v;
    b[1] = 3 * u - 2;
    b[2] = -3 * u + 1;
    b[3] = u;
  }
}
}  // namespace

std::optional<BSpline> BSpline::fit(const std::vector<double>& t, const std::vector<Vec3>& y, int m,
                                    std::string* error) {
  auto fail = [&](const std::string& msg) {
    if (error) *error = msg;
    return std::optional<BSpline>{};
  };
  const std::size_t n = t.size();
  if (n != y.size()) return fail("B-spline: sites and values differ in number");
  if (m < 1) return fail("B-spline: m (data points per control point) must be >= 1");
  if (n < 4) return fail("B-spline: needs at least 4 points (got " + std::to_string(n) + ")");
  if (!(t.back() > t.front())) return fail("B-spline: the sites span nothing");
  BSpline s;
  const int K = std::max(4, static_cast<int>(std::lround(static_cast<double>(n) / m)));
  s.t0_ = t.front();
  s.t1_ = t.back();
  s.h_ = (s.t1_ - s.t0_) / (K - 3);
  std::vector<Eigen::Triplet<double>> at;
  at.reserve(n * 4);
  for (std::size_t i = 0; i < n; ++i) {
    const double x = (t[i] - s.t0_) / s.h_;
    const int k = std::clamp(static_cast<int>(std::floor(x)), 0, K - 4);
    double b[4];
    basis(x - k, 0, b);
    for (int r = 0; r < 4; ++r) at.emplace_back(static_cast<Eigen::Index>(i), k + r, b[r]);
  }
  Eigen::SparseMatrix<double> A(static_cast<Eigen::Index>(n), K), D(K - 2, K);
  A.setFromTriplets(at.begin(), at.end());
  std::vector<Eigen::Triplet<double>> dt;
  for (int k = 0; k + 2 < K; ++k) {
    dt.emplace_back(k, k, 1.0);
    dt.emplace_back(k, k + 1, -2.0);
    dt.emplace_back(k, k + 2, 1.0);
  }
  D.setFromTriplets(dt.begin(), dt.end());
  Eigen::MatrixX3d Y(static_cast<Eigen::Index>(n), 3);
  for (std::size_t i = 0; i < n; ++i) Y.row(static_cast<Eigen::Index>(i)) = y[i].transpose();
  const Eigen::SparseMatrix<double> At = A.transpose();
  Eigen::SparseMatrix<double> AtA = At * A;
  double trace = 0;
  for (int k = 0; k < K; ++k) trace += AtA.coeff(k, k);
  // A light second-difference ridge: a span without data becomes straight instead of singular.
  Eigen::SparseMatrix<double> N = AtA + (1e-4 * trace / K) * (Eigen::SparseMatrix<double>(D.transpose()) * D);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(N);
  if (solver.info() != Eigen::Success) return fail("B-spline: the normal equations are singular");
  const Eigen::MatrixX3d C = solver.solve(At * Y);
  if (solver.info() != Eigen::Success || !C.allFinite()) return fail("B-spline: solving failed");
  s.c_.resize(static_cast<std::size_t>(K));
  for (int k = 0; k < K; ++k) s.c_[static_cast<std::size_t>(k)] = C.row(k).transpose();
  return s;
}

Vec3 BSpline::eval(double t, int deriv) const {
  const int K = static_cast<int>(c_.size());
  const double x = (t - t0_) / h_;
  const int k = std::clamp(static_cast<int>(std::floor(x)), 0, K - 4);
  double b[4];
  basis(std::clamp(x - k, 0.0, 1.0), deriv, b);
  Vec3 r = Vec3::Zero();
  for (int i = 0; i < 4; ++i) r += b[i] * c_[static_cast<std::size_t>(k + i)];
  return r / std::pow(h_, deriv);
}

Vec3 BSpline::point(double t) const {
  // Outside: along the chord of the last 2 mm (the end derivative of a least-squares B-spline
  // with a control point every few data points follows the noise).
  const double d = std::min(2.0, 0.25 * (t1_ - t0_));
  if (t < t0_) return eval(t0_, 0) + (eval(t0_ + d, 0) - eval(t0_, 0)) / d * (t - t0_);
  if (t > t1_) return eval(t1_, 0) + (eval(t1_, 0) - eval(t1_ - d, 0)) / d * (t - t1_);
  return eval(t, 0);
}
Vec3 BSpline::d1(double t) const { return eval(std::clamp(t, t0_, t1_), 1); }
Vec3 BSpline::d2(double t) const { return (t < t0_ || t > t1_) ? Vec3::Zero() : eval(t, 2); }

// ---------------------------------------------------------------------------------------
// Curves

const char* to_string(CurveKind k) { return k == CurveKind::smoothing_spline ? "smoothing_spline" : "bspline"; }

std::optional<CurveKind> curve_kind_from(const std::string& s) {
  if (s == "smoothing_spline" || s == "smoothing") return CurveKind::smoothing_spline;
  if (s == "bspline" || s == "b_spline") return CurveKind::bspline;
  return std::nullopt;
}

double Curve::curvature(double t) const {
  const Vec3 a = d1(t), b = d2(t);
  const double n = a.norm();
  return n > 1e-12 ? a.cross(b).norm() / (n * n * n) : 0.0;
}

namespace {
std::optional<Curve> fit_once(const std::vector<double>& t, const std::vector<Vec3>& y, const CurveParams& prm,
                              std::string* error) {
  if (prm.kind == CurveKind::smoothing_spline) {
    auto s = SmoothingSpline::fit(t, y, prm.p, error);
    if (!s) return std::nullopt;
    return Curve(std::move(*s));
  }
  auto b = BSpline::fit(t, y, prm.bspline_m, error);
  if (!b) return std::nullopt;
  return Curve(std::move(*b));
}
}  // namespace

std::optional<Curve> fit_curve(const std::vector<Vec3>& points, const CurveParams& prm, std::vector<double>* sites,
                               std::string* error) {
  std::vector<Vec3> y;
  std::vector<std::size_t> idx;  // point -> index in y
  for (const Vec3& p : points) {
    if (!y.empty() && (p - y.back()).norm() < 1e-6) {
      idx.push_back(y.size() - 1);
      continue;
    }
    idx.push_back(y.size());
    y.push_back(p);
  }
  std::vector<double> t(y.size(), 0.0);
  for (std::size_t i = 1; i < y.size(); ++i) t[i] = t[i - 1] + (y[i] - y[i - 1]).norm();
  auto c = fit_once(t, y, prm, error);
  if (!c) return std::nullopt;
  // Refit with the sites at the chord length of the first fit.
  std::vector<double> t2(y.size(), 0.0);
  Vec3 prev = c->point(t[0]);
  bool increasing = true;
  for (std::size_t i = 1; i < y.size(); ++i) {
    const Vec3 q = c->point(t[i]);
    t2[i] = t2[i - 1] + (q - prev).norm();
    increasing = increasing && t2[i] - t2[i - 1] > 1e-9;
    prev = q;
  }
  if (increasing) {
    auto c2 = fit_once(t2, y, prm, error);
    if (c2) {
      c = std::move(c2);
      t = std::move(t2);
    }
  }
  if (sites) {
    sites->clear();
    for (std::size_t k : idx) sites->push_back(t[k]);
  }
  return c;
}

Stats stats_of(const std::vector<double>& v) {
  Stats s;
  s.n = static_cast<int>(v.size());
  if (v.empty()) return s;
  double sum = 0, sq = 0;
  for (double x : v) {
    sum += x;
    sq += x * x;
    s.max = std::max(s.max, x);
  }
  s.mean = sum / static_cast<double>(v.size());
  s.rms = std::sqrt(sq / static_cast<double>(v.size()));
  return s;
}

double nearest_parameter(const Curve& c, const Vec3& p, double t0) {
  // Damped Newton on (C(t) - p) . C'(t) = 0: a step is halved until the distance does not grow.
  double t = t0;
  double dist = (c.point(t) - p).squaredNorm();
  for (int it = 0; it < 30; ++it) {
    const Vec3 r = c.point(t) - p, d1 = c.d1(t), d2 = c.d2(t);
    const double g = r.dot(d1), gp = d1.squaredNorm() + r.dot(d2);
    double step = std::clamp(gp > 1e-9 ? g / gp : g / std::max(d1.squaredNorm(), 1e-9), -5.0, 5.0);
    double tn = t, dn = dist;
    for (int h = 0; h < 12; ++h, step *= 0.5) {
      tn = std::clamp(t - step, t0 - 50, t0 + 50);
      dn = (c.point(tn) - p).squaredNorm();
      if (dn <= dist) break;
    }
    if (dn > dist) break;
    const bool done = std::abs(tn - t) < 1e-10;
    t = tn;
    dist = dn;
    if (done) break;
  }
  return t;
}

std::vector<double> fit_deviation(const Curve& c, const std::vector<Vec3>& points, const std::vector<double>& sites) {
  std::vector<double> d(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double t = nearest_parameter(c, points[i], i < sites.size() ? sites[i] : c.t_min());
    d[i] = (c.point(t) - points[i]).norm();
  }
  return d;
}

// ---------------------------------------------------------------------------------------
// Lines

namespace {
std::optional<Line3> pca_line(const std::vector<Vec3>& pts) {
  if (pts.size() < 2) return std::nullopt;
  Vec3 c = Vec3::Zero();
  for (const Vec3& p : pts) c += p;
  c /= static_cast<double>(pts.size());
  Mat3 cov = Mat3::Zero();
  for (const Vec3& p : pts) cov += (p - c) * (p - c).transpose();
  Eigen::SelfAdjointEigenSolver<Mat3> es(cov);
  Line3 l;
  l.point = c;
  l.dir = es.eigenvectors().col(2).normalized();
  double sq = 0;
  for (const Vec3& p : pts) sq += ((p - c) - l.dir * (p - c).dot(l.dir)).squaredNorm();
  l.rms_mm = std::sqrt(sq / static_cast<double>(pts.size()));
  l.n = static_cast<int>(pts.size());
  return l;
}
}  // namespace

std::optional<Line3> fit_line(const std::vector<Vec3>& pts) {
  auto l = pca_line(pts);
  for (int pass = 0; l && pass < 3; ++pass) {
    const double lim = std::max(3 * l->rms_mm, 0.05);
    std::vector<Vec3> in;
    for (const Vec3& p : pts) {
      if (((p - l->point) - l->dir * (p - l->point).dot(l->dir)).norm() <= lim) in.push_back(p);
    }
    if (in.size() < 2 || static_cast<int>(in.size()) == l->n) break;
    l = pca_line(in);
  }
  return l;
}

std::optional<double> intersect_xy(const Curve& c, const Line3& l, double t_from, double t_to) {
  const Eigen::Vector2d d(l.dir.x(), l.dir.y());
  if (d.norm() < 1e-6) return std::nullopt;
  const Eigen::Vector2d dn = d.normalized();
  auto f = [&](double t) {
    const Vec3 q = c.point(t) - l.point;
    return dn.x() * q.y() - dn.y() * q.x();
  };
  const double mid = 0.5 * (t_from + t_to);
  std::optional<double> best;
  constexpr double kStep = 0.25;
  double a = t_from, fa = f(a);
  for (double b = t_from + kStep; b <= t_to + 1e-12; b += kStep) {
    const double fb = f(b);
    if ((fa <= 0) != (fb <= 0)) {
      double lo = a, hi = b, flo = fa;
      for (int it = 0; it < 60; ++it) {
        const double m = 0.5 * (lo + hi), fm = f(m);
        if ((fm <= 0) == (flo <= 0)) {
          lo = m;
          flo = fm;
        } else {
          hi = m;
        }
      }
      const double r = 0.5 * (lo + hi);
      if (!best || std::abs(r - mid) < std::abs(*best - mid)) best = r;
    }
    a = b;
    fa = fb;
  }
  return best;
}

// ---------------------------------------------------------------------------------------
// The model

namespace {

/// Path points every `step` of arc length between parameters ta < tb.
std::vector<PathPoint> sample_path(const Curve& c, double ta, double tb, double step) {
  std::vector<PathPoint> out;
  if (!(tb > ta)) return out;
  const int n = std::max(2, static_cast<int>(std::ceil((tb - ta) / 0.02)));
  std::vector<double> ts(static_cast<std::size_t>(n) + 1), ss(static_cast<std::size_t>(n) + 1, 0.0);
  Vec3 prev = c.point(ta);
  for (int k = 0; k <= n; ++k) {
    const double t = ta + (tb - ta) * k / n;
    ts[static_cast<std::size_t>(k)] = t;
    const Vec3 q = c.point(t);
    if (k > 0) ss[static_cast<std::size_t>(k)] = ss[static_cast<std::size_t>(k) - 1] + (q - prev).norm();
    prev = q;
  }
  const double len = ss.back();
  const int m = std::max(1, static_cast<int>(std::ceil(len / step - 1e-9)));
  std::size_t j = 0;
  for (int k = 0; k <= m; ++k) {
    const double s = std::min(len, k * step);
    while (j + 1 < ss.size() && ss[j + 1] < s) ++j;
    const std::size_t j1 = std::min(j + 1, ss.size() - 1);
    const double w = ss[j1] > ss[j] ? (s - ss[j]) / (ss[j1] - ss[j]) : 0.0;
    const double t = ts[j] + w * (ts[j1] - ts[j]);
    PathPoint pp;
    pp.s_mm = s;
    pp.p = c.point(t);
    const Vec3 d = c.d1(t);
    pp.tangent = d.norm() > 1e-12 ? Vec3(d.normalized()) : Vec3::UnitX();
    pp.curvature_per_mm = c.curvature(t);
    out.push_back(pp);
  }
  return out;
}

/// Parameter of the curve point nearest p: a coarse scan of [t_min - 20, t_max + 20], then Newton.
double nearest_global(const Curve& c, const Vec3& p) {
  double best = c.t_min(), bd = std::numeric_limits<double>::infinity();
  for (double t = c.t_min() - 20; t <= c.t_max() + 20; t += 1.0) {
    const double d = (c.point(t) - p).squaredNorm();
    if (d < bd) {
      bd = d;
      best = t;
    }
  }
  return nearest_parameter(c, p, best);
}

CurveSummary summarise(const Curve& c, const std::vector<Vec3>& pts, const std::vector<double>& sites,
                       const std::vector<PathPoint>& path) {
  CurveSummary s;
  s.kind = c.kind();
  s.deviation_mm = stats_of(fit_deviation(c, pts, sites));
  std::vector<double> k;
  double var = 0;
  for (std::size_t i = 0; i < path.size(); ++i) {
    k.push_back(path[i].curvature_per_mm);
    if (i > 0 && path[i].s_mm > path[i - 1].s_mm) {
      var += std::abs(path[i].curvature_per_mm - path[i - 1].curvature_per_mm) / (path[i].s_mm - path[i - 1].s_mm);
    }
  }
  s.curvature = stats_of(k);
  s.curvature_variation = path.size() > 1 ? var / static_cast<double>(path.size() - 1) : 0.0;
  return s;
}

}  // namespace

bool reconstruct(const Cloud& cloud, const ReconParams& prm, SeamModel& out, std::string& error) {
  out = SeamModel{};
  out.joint = prm.joint;
  out.kind = prm.curve.kind;
  out.rows = cloud.rows;
  out.cols = cloud.cols;
  out.cloud_points = cloud.valid_count();
  if (prm.joint != config::JointType::lap && prm.joint != config::JointType::v_groove) {
    error = "reconstruction handles lap and v_groove joints only";
    return false;
  }
  if (cloud.rows < 10 || cloud.cols < 20 || out.cloud_points < 100) {
    error = "the scan holds too few points (" + std::to_string(cloud.rows) + " profiles, " +
            std::to_string(out.cloud_points) + " points)";
    return false;
  }
  const cv::Mat gray = height_difference_image(cloud, prm.up, prm.image.difference_px, &out.dz_max_mm);
  const ImageStages st = process_image(gray, prm.image);
  out.otsu_threshold = st.otsu_threshold;
  out.components_found = st.components_found;
  out.components_kept = st.components_kept;
  EdgeParams eprm = prm.edge;
  if (prm.joint == config::JointType::lap && prm.thickness_mm > 0) {
    eprm.min_step_mm = std::min(eprm.min_step_mm, 0.5 * prm.thickness_mm);
  }
  EdgePoints ep = edge_points(cloud, st.thin, prm.joint, prm.up, eprm);
  if (ep.size() < 20) {
    error = "the image processing found the seam in " + std::to_string(ep.size()) +
            " profiles (at least 20 needed): not a " + std::string(prm.joint == config::JointType::lap ? "lap" : "v_groove") +
            " joint, or the profiles do not cross it";
    return false;
  }
  // Outliers: rows whose seam, a or b point lies far from a first fit of its curve (always the
  // smoothing spline: a B-spline with a control point every few points would follow a wild
  // point), twice.
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<char> bad(ep.size(), 0);
    for (const std::vector<Vec3>* pts : {&ep.seam, &ep.a, &ep.b}) {
      std::vector<double> sites;
      std::string e;
      CurveParams stiff = prm.curve;
      stiff.kind = CurveKind::smoothing_spline;
      auto c0 = fit_curve(*pts, stiff, &sites, &e);
      if (!c0) {
        error = e;
        return false;
      }
      const std::vector<double> dev = fit_deviation(*c0, *pts, sites);
      std::vector<double> sorted = dev;
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
      const double lim = std::max(prm.outlier_mm, 5 * sorted[sorted.size() / 2]);
      for (std::size_t i = 0; i < dev.size(); ++i) bad[i] = static_cast<char>(bad[i] || dev[i] > lim);
    }
    EdgePoints kept;
    for (std::size_t i = 0; i < ep.size(); ++i) {
      if (bad[i]) {
        ++out.edge_outliers;
        continue;
      }
      kept.rows.push_back(ep.rows[i]);
      kept.seam.push_back(ep.seam[i]);
      kept.a.push_back(ep.a[i]);
      kept.b.push_back(ep.b[i]);
      kept.seam_column.push_back(ep.seam_column[i]);
      kept.a_column.push_back(ep.a_column[i]);
      kept.b_column.push_back(ep.b_column[i]);
    }
    ep = std::move(kept);
  }
  if (ep.size() < 20) {
    error = "too few seam edge points left after removing outliers (" + std::to_string(ep.size()) + ")";
    return false;
  }
  std::vector<double> sites, sites_a, sites_b;
  std::string e;
  auto seam = fit_curve(ep.seam, prm.curve, &sites, &e);
  auto ca = seam ? fit_curve(ep.a, prm.curve, &sites_a, &e) : std::nullopt;
  auto cb = ca ? fit_curve(ep.b, prm.curve, &sites_b, &e) : std::nullopt;
  if (!seam || !ca || !cb) {
    error = e;
    return false;
  }
  const bool lap = prm.joint == config::JointType::lap;

  // Workpiece edge lines at both ends and their intersections with the seam curves (§3.3).
  auto end_point = [&](bool at_start, double& t_seam, std::optional<double>& t_top) -> bool {
    const std::size_t r = at_start ? 0 : ep.size() - 1;
    const int m = static_cast<int>(prm.edge_margin_px);
    const int lat = prm.edge_lateral_px;
    const int ja = ep.a_column[r], jb = ep.b_column[r];
    const int r0 = ep.rows[r] - prm.edge_row_window, r1 = ep.rows[r] + prm.edge_row_window;
    std::vector<Vec3>& pts_out = at_start ? out.start_edge_points : out.end_edge_points;
    std::vector<Line3>& lines_out = at_start ? out.start_lines : out.end_lines;
    const double t_near = at_start ? seam->t_min() : seam->t_max();
    if (lap) {
      // a (the sheet) lies on one side of b (the plate).
      const bool sheet_right = ja > jb;
      const std::vector<Vec3> top = sheet_right ? workpiece_edge_points(cloud, at_start, ja + m, ja + m + lat, r0, r1)
                                                : workpiece_edge_points(cloud, at_start, ja - m - lat, ja - m, r0, r1);
      const std::vector<Vec3> bottom = sheet_right ? workpiece_edge_points(cloud, at_start, jb - m - lat, jb - m, r0, r1)
                                                   : workpiece_edge_points(cloud, at_start, jb + m, jb + m + lat, r0, r1);
      pts_out.insert(pts_out.end(), top.begin(), top.end());
      pts_out.insert(pts_out.end(), bottom.begin(), bottom.end());
      auto l1 = fit_line(top), l2 = fit_line(bottom);
      if (!l1 || !l2 || l1->n < 10 || l2->n < 10) {
        error = std::string("cannot fit the workpiece edge lines at the ") + (at_start ? "start" : "end") +
                " (the scan must run past the workpiece's " + (at_start ? "start" : "end") + ")";
        return false;
      }
      lines_out = {*l1, *l2};
      const auto ts = intersect_xy(*seam, *l2, t_near - 20, t_near + 20);
      const double ta_near = at_start ? ca->t_min() : ca->t_max();
      const auto tt = intersect_xy(*ca, *l1, ta_near - 20, ta_near + 20);
      if (!ts || !tt) {
        std::ostringstream msg;
        auto v = [&msg](const Vec3& p) { msg << '(' << p.x() << ", " << p.y() << ", " << p.z() << ')'; };
        msg.precision(6);
        msg << "the workpiece edge lines at the " << (at_start ? "start" : "end")
          << " do not cross the seam curves in the x-y projection (" << (ts ? "" : "seam ") << (tt ? "" : "top edge ")
          << "missing; seam end ";
        v(seam->point(t_near));
        msg << ", sheet edge line through ";
        v(l1->point);
        msg << " along ";
        v(l1->dir);
        msg << " from " << l1->n << " points, plate edge line through ";
        v(l2->point);
        msg << " along ";
        v(l2->dir);
        msg << " from " << l2->n << " points)";
        error = msg.str();
        return false;
      }
      t_seam = *ts;
      t_top = *tt;
    } else {
      std::vector<Vec3> pts = workpiece_edge_points(cloud, at_start, ja - m - lat, ja - m, r0, r1);
      const std::vector<Vec3> right = workpiece_edge_points(cloud, at_start, jb + m, jb + m + lat, r0, r1);
      pts.insert(pts.end(), right.begin(), right.end());
      pts_out = pts;
      auto l = fit_line(pts);
      if (!l || l->n < 10) {
        error = std::string("cannot fit the workpiece edge line at the ") + (at_start ? "start" : "end") +
                " (the scan must run past the workpiece's " + (at_start ? "start" : "end") + ")";
        return false;
      }
      lines_out = {*l};
      const auto ts = intersect_xy(*seam, *l, t_near - 20, t_near + 20);
      if (!ts) {
        error = std::string("the workpiece edge line at the ") + (at_start ? "start" : "end") + " does not cross the seam curve";
        return false;
      }
      t_seam = *ts;
    }
    return true;
  };
  double t0 = 0, t1 = 0;
  std::optional<double> ta0, ta1;
  if (!end_point(true, t0, ta0) || !end_point(false, t1, ta1)) return false;
  if (!(t1 > t0)) {
    error = "the start point does not come before the end point along the seam";
    return false;
  }
  out.start = seam->point(t0);
  out.end = seam->point(t1);
  out.path = sample_path(*seam, t0, t1, prm.path_step_mm);
  out.length_mm = out.path.empty() ? 0.0 : out.path.back().s_mm;
  if (lap) {
    out.top_start = ca->point(*ta0);
    out.top_end = ca->point(*ta1);
    out.edge_a_path = sample_path(*ca, *ta0, *ta1, prm.path_step_mm);
    out.edge_b_path = out.path;
  } else {
    out.edge_a_path = sample_path(*ca, nearest_global(*ca, out.start), nearest_global(*ca, out.end), prm.path_step_mm);
    out.edge_b_path = sample_path(*cb, nearest_global(*cb, out.start), nearest_global(*cb, out.end), prm.path_step_mm);
  }
  // Gap along the seam (Fig. 12).
  const double offset = lap ? prm.thickness_mm : 2 * prm.thickness_mm * std::tan(prm.groove_angle_rad / 2);
  std::vector<double> gaps;
  double ha = nearest_global(*ca, out.start), hb = nearest_global(*cb, out.start);
  for (const PathPoint& pp : out.path) {
    ha = nearest_parameter(*ca, pp.p, ha);
    GapSample g;
    g.s_mm = pp.s_mm;
    g.seam = pp.p;
    if (lap) {
      g.gap_mm = (ca->point(ha) - pp.p).norm() - offset;
    } else {
      hb = nearest_parameter(*cb, pp.p, hb);
      g.gap_mm = (ca->point(ha) - cb->point(hb)).norm() - offset;
    }
    out.gap.push_back(g);
    gaps.push_back(g.gap_mm);
  }
  out.gap_stats = stats_of(gaps);
  if (!gaps.empty()) out.gap_stats.max = *std::max_element(gaps.begin(), gaps.end());
  out.summary = summarise(*seam, ep.seam, sites, out.path);
  // Both curve kinds, for the comparison of Fig. 8-9.
  for (CurveKind k : {CurveKind::smoothing_spline, CurveKind::bspline}) {
    if (k == prm.curve.kind) {
      out.compared.push_back(out.summary);
      continue;
    }
    CurveParams cp = prm.curve;
    cp.kind = k;
    std::vector<double> s2;
    auto c2 = fit_curve(ep.seam, cp, &s2, nullptr);
    if (!c2) continue;
    const double a = nearest_global(*c2, out.start), b = nearest_global(*c2, out.end);
    out.compared.push_back(summarise(*c2, ep.seam, s2, sample_path(*c2, a, b, prm.path_step_mm)));
  }
  out.edges = std::move(ep);
  return true;
}

// ---------------------------------------------------------------------------------------
// Truth

double distance_to_polyline(const std::vector<Vec3>& poly, const Vec3& p) {
  double best = std::numeric_limits<double>::infinity();
  if (poly.size() == 1) return (poly[0] - p).norm();
  for (std::size_t i = 0; i + 1 < poly.size(); ++i) {
    const Vec3 a = poly[i], d = poly[i + 1] - poly[i];
    const double l2 = d.squaredNorm();
    const double u = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
    best = std::min(best, (a + u * d - p).squaredNorm());
  }
  return std::sqrt(best);
}

Accuracy evaluate(const SeamModel& m, const Truth& t) {
  Accuracy a;
  std::vector<double> d;
  for (const PathPoint& pp : m.path) d.push_back(distance_to_polyline(t.seam, pp.p));
  a.seam_mm = stats_of(d);
  if (!t.edge_a.empty() && m.joint == config::JointType::lap) {
    d.clear();
    for (const PathPoint& pp : m.edge_a_path) d.push_back(distance_to_polyline(t.edge_a, pp.p));
    a.edge_a_mm = stats_of(d);
  }
  a.start_mm = (m.start - t.start).norm();
  a.end_mm = (m.end - t.end).norm();
  if (m.top_start && t.top_start) a.top_start_mm = (*m.top_start - *t.top_start).norm();
  if (m.top_end && t.top_end) a.top_end_mm = (*m.top_end - *t.top_end).norm();
  if (t.gap_mm.size() == t.seam.size() && !t.seam.empty()) {
    d.clear();
    for (const GapSample& g : m.gap) {
      std::size_t bi = 0;
      double bd = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < t.seam.size(); ++i) {
        const double q = (t.seam[i] - g.seam).squaredNorm();
        if (q < bd) {
          bd = q;
          bi = i;
        }
      }
      d.push_back(std::abs(g.gap_mm - t.gap_mm[bi]));
    }
    a.gap_error_mm = stats_of(d);
  }
  return a;
}

}  // namespace seamtrack::recon
