// Down-sampling (MULTI eq. 11), local cubic tangent (eq. 12), torch posture (eq. 13-15),
// dual-sequence tracking target (eq. 16-17) and the PathBuilder that chains them.
#include "seamtrack/core/posture.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

using namespace seamtrack;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

double angle_between(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

void expect_rotation(const Mat3& r) {
  EXPECT_LT((r.transpose() * r - Mat3::Identity()).cwiseAbs().maxCoeff(), 1e-12) << r;
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
}

// An arc-length parametrised curve with its unit tangent and an "up" for a section frame.
struct Curve {
  virtual ~Curve() = default;
  virtual Vec3 p(double s) const = 0;
  virtual Vec3 t(double s) const = 0;
};

struct Helix : Curve {
  double r = 30, pitch = 40;  // mm, mm per turn
  double c() const { return std::hypot(r, pitch / (2 * kPi)); }
  Vec3 p(double s) const override {
    const double th = s / c();
    return {r * std::cos(th), r * std::sin(th), pitch * th / (2 * kPi)};
  }
  Vec3 t(double s) const override {
    const double th = s / c();
    return Vec3(-r * std::sin(th), r * std::cos(th), pitch / (2 * kPi)) / c();
  }
};

struct TiltedCircle : Curve {
  double r = 50;
  Vec3 centre{200, -100, 50};
  Vec3 u = Vec3(1, 0, 0.3).normalized();
  Vec3 v = (Vec3(0, 1, 0.2) - Vec3(0, 1, 0.2).dot(u) * u).normalized();
  Vec3 p(double s) const override { return centre + r * (std::cos(s / r) * u + std::sin(s / r) * v); }
  Vec3 t(double s) const override { return -std::sin(s / r) * u + std::cos(s / r) * v; }
};

struct Line : Curve {
  Vec3 o, d;
  Line(Vec3 origin, Vec3 dir) : o(origin), d(dir.normalized()) {}
  Vec3 p(double s) const override { return o + s * d; }
  Vec3 t(double) const override { return d; }
};

// Tangent angle errors (deg) at the interior points of a curve sampled every `step` mm.
struct AngleStats {
  double rms = 0, max = 0;
};
AngleStats tangent_errors(const Curve& c, double step, double noise, unsigned seed, int m = 5, int n = 400,
                          int degree = 3) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, noise > 0 ? noise : 1.0);
  std::vector<Vec3> pts;
  for (int i = 0; i < n; ++i) {
    Vec3 p = c.p(i * step);
    if (noise > 0) p += Vec3(g(rng), g(rng), g(rng));
    pts.push_back(p);
  }
  double sum2 = 0, mx = 0;
  int cnt = 0;
  for (int i = m; i + m < n; ++i) {
    const std::span<const Vec3> win(pts.data() + (i - m), static_cast<std::size_t>(2 * m + 1));
    const CurveFit f = fit_local_cubic(win, m, degree);
    EXPECT_TRUE(f.ok);
    EXPECT_EQ(f.degree, degree);
    const double e = angle_between(f.tangent, c.t(i * step)) / kDeg;
    sum2 += e * e;
    mx = std::max(mx, e);
    ++cnt;
  }
  return {std::sqrt(sum2 / cnt), mx};
}

// Section frame of a curve: T, N = up orthogonalised (out of the material), B = N x T.
struct Section {
  Vec3 t, n, b;
};
Section section(const Curve& c, double s, const Vec3& up = Vec3::UnitZ()) {
  Section f;
  f.t = c.t(s);
  f.n = (up - up.dot(f.t) * f.t).normalized();
  f.b = f.n.cross(f.t);
  return f;
}

}  // namespace

// ---- down-sampling ----

TEST(TrajDownsample, KeepsPointsAtLeastThresholdApart) {
  const Helix h;
  DownSampler ds(1.0);
  std::mt19937 rng(4);
  std::normal_distribution<double> g(0.0, 0.02);
  std::vector<Vec3> kept;
  const double length = 300;
  for (double s = 0; s <= length; s += 0.08) {
    const Vec3 p = h.p(s) + Vec3(g(rng), g(rng), g(rng));
    const bool have = !kept.empty();
    const double dist = have ? (p - kept.back()).norm() : 0.0;
    const bool k = ds.accept(p);
    EXPECT_EQ(k, !have || dist >= 1.0) << "s " << s;  // eq. 11 exactly
    if (k) kept.push_back(p);
  }
  double mn = 1e9, mx = 0;
  for (std::size_t i = 1; i < kept.size(); ++i) {
    const double d = (kept[i] - kept[i - 1]).norm();
    mn = std::min(mn, d);
    mx = std::max(mx, d);
  }
  EXPECT_GE(mn, 1.0);
  EXPECT_LT(mx, 1.0 + 0.08 + 0.2);  // one input step plus noise beyond the threshold
  EXPECT_NEAR(static_cast<double>(kept.size()), length / 1.04, 15.0);
  EXPECT_FALSE(ds.accept(Vec3(std::nan(""), 0, 0)));
  ds.reset();
  EXPECT_TRUE(ds.accept(kept.back()));
}

// ---- tangent ----

TEST(TrajTangent, HelixAndCircleWithNoiseWithinHalfADegree) {
  const Helix h;
  const TiltedCircle c;
  const AngleStats eh = tangent_errors(h, 1.0, 0.02, 17);
  const AngleStats ec = tangent_errors(c, 1.0, 0.02, 18);
  std::printf("[ figures  ] tangent, noise 0.02 mm, 1 mm spacing, 11-point cubic: helix rms %.3f max %.3f deg; "
              "circle rms %.3f max %.3f deg\n",
              eh.rms, eh.max, ec.rms, ec.max);
  EXPECT_LT(eh.rms, 0.5);
  EXPECT_LT(ec.rms, 0.5);
  EXPECT_LT(eh.max, 1.5);
  EXPECT_LT(ec.max, 1.5);
  // A quadratic (PathBuilderConfig::fit_degree = 2) has less than half the noise at the
  // centre of a symmetric window, for a small bias from the curve's third derivative.
  const AngleStats qh = tangent_errors(h, 1.0, 0.02, 17, 5, 400, 2);
  const AngleStats qc = tangent_errors(c, 1.0, 0.02, 18, 5, 400, 2);
  const AngleStats q8 = tangent_errors(h, 1.0, 0.02, 17, 8, 400, 3);
  std::printf("[ figures  ] tangent, quadratic: helix rms %.3f max %.3f deg; circle rms %.3f max %.3f deg; "
              "cubic over 17 points: helix rms %.3f max %.3f deg\n",
              qh.rms, qh.max, qc.rms, qc.max, q8.rms, q8.max);
  EXPECT_LT(qh.max, 0.5);
  EXPECT_LT(qc.max, 0.5);
  EXPECT_LT(qh.rms, 0.5 * eh.rms);
}

TEST(TrajTangent, ExactWithoutNoiseForAnySeamDirection) {
  const Helix h;
  const TiltedCircle c;
  EXPECT_LT(tangent_errors(h, 1.0, 0, 1).max, 0.01);
  EXPECT_LT(tangent_errors(c, 1.0, 0, 1).max, 0.01);
  // Along Y and along Z the paper's y(x), z(x) has no solution; arc length does.
  for (const Vec3& d : {Vec3(0, 1, 0), Vec3(0, 0, -1), Vec3(-1, 0, 0), Vec3(1, 1, 1)}) {
    const Line l(Vec3(10, 20, 30), d);
    const AngleStats e = tangent_errors(l, 1.0, 0, 1, 5, 30);
    EXPECT_LT(e.max, 1e-6) << d.transpose();
  }
}

TEST(TrajTangent, FewPointsLowerTheDegree) {
  const Vec3 pts[] = {{0, 0, 0}, {1, 0, 0}, {2, 0.1, 0}};
  const CurveFit f = fit_local_cubic(pts, 1);
  EXPECT_TRUE(f.ok);
  EXPECT_EQ(f.degree, 1);
  const Vec3 same[] = {{1, 1, 1}, {1, 1, 1}, {1, 1, 1}};
  EXPECT_FALSE(fit_local_cubic(same, 1).ok);
  EXPECT_FALSE(fit_local_cubic(pts, 3).ok);
}

// ---- posture ----

TEST(TrajPosture, VGrooveZAlongTheBisectorIntoTheMaterial) {
  // Seam along +X on a plate with its surface normal +Z; a 60 deg V-groove: from the seam
  // point at the root the stripe climbs both bevels, 30 deg either side of +Z.
  PostureInput in;
  in.point_mm = Vec3(100, 20, 5);
  in.tangent = Vec3(2, 0, 0);
  in.side_l = Vec3(0, std::sin(30 * kDeg), std::cos(30 * kDeg)) * 8.0;
  in.side_r = Vec3(0, -std::sin(30 * kDeg), std::cos(30 * kDeg)) * 8.0;
  const Posture p = torch_posture(in);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p.z_source, ZSource::bisector);
  EXPECT_EQ(p.x_source, XSource::tangent);  // no camera
  expect_rotation(p.r);
  EXPECT_TRUE(p.r.col(2).isApprox(Vec3(0, 0, -1), 1e-12)) << p.r;
  EXPECT_TRUE(p.r.col(0).isApprox(Vec3(1, 0, 0), 1e-12));
  EXPECT_TRUE(p.r.col(1).isApprox(Vec3(0, 0, -1).cross(Vec3(1, 0, 0)), 1e-12));
  // The stripe is not across the seam (laser plane oblique to a curved seam): the sides
  // get a component along the tangent; the projection on the normal plane removes it.
  in.side_l += Vec3(3, 0, 0);
  in.side_r += Vec3(-1.5, 0, 0);
  const Posture q = torch_posture(in);
  EXPECT_TRUE(q.r.col(2).isApprox(Vec3(0, 0, -1), 1e-12)) << q.r;
  // An asymmetric groove (left bevel 20 deg, right 40 deg): Z is the bisector, 10 deg off.
  in.side_l = Vec3(0, std::sin(20 * kDeg), std::cos(20 * kDeg));
  in.side_r = Vec3(0, -std::sin(40 * kDeg), std::cos(40 * kDeg));
  const Posture a = torch_posture(in);
  EXPECT_NEAR(angle_between(a.r.col(2), Vec3(0, 0, -1)), 10 * kDeg, 1e-12);
  EXPECT_GT(a.r.col(2).y(), 0);  // the bisector leans to -Y (the wider bevel), Z opposite
}

TEST(TrajPosture, FilletTorchPointsIntoTheCornerAt45Degrees) {
  // Horizontal plate (its surface along +Y from the corner) and vertical plate (up +Z);
  // seam along -X. The torch comes down the bisector into the corner.
  PostureInput in;
  in.point_mm = Vec3(0, 0, 0);
  in.tangent = Vec3(-1, 0, 0);
  in.side_l = Vec3(0, 6, 0);
  in.side_r = Vec3(0, 0, 6);
  const Posture p = torch_posture(in);
  ASSERT_TRUE(p.ok());
  expect_rotation(p.r);
  EXPECT_TRUE(p.r.col(2).isApprox(Vec3(0, -1, -1).normalized(), 1e-12)) << p.r;
  EXPECT_TRUE(p.r.col(0).isApprox(Vec3(-1, 0, 0), 1e-12));
  // Swapping left and right changes nothing (the bisector is symmetric).
  std::swap(in.side_l, in.side_r);
  EXPECT_TRUE(torch_posture(in).r.col(2).isApprox(Vec3(0, -1, -1).normalized(), 1e-12));
}

TEST(TrajPosture, CameraLineOfSightDecidesTheSignForAConvexJoint) {
  // Outside corner: the stripe goes down both faces from the ridge; the bisector points
  // into the material, and the camera above says so.
  PostureInput in;
  in.point_mm = Vec3(0, 0, 0);
  in.tangent = Vec3(1, 0, 0);
  in.side_l = Vec3(0, 1, -1);
  in.side_r = Vec3(0, -1, -1);
  in.camera_mm = Vec3(-40, 10, 150);
  in.has_camera = true;
  const Posture p = torch_posture(in);
  EXPECT_TRUE(p.r.col(2).isApprox(Vec3(0, 0, -1), 1e-12)) << p.r;
  // Without the camera the concave-joint rule applies (Z opposite to the bisector).
  in.has_camera = false;
  EXPECT_TRUE(torch_posture(in).r.col(2).isApprox(Vec3(0, 0, 1), 1e-12));
}

TEST(TrajPosture, FlatButtJointAndMissingSidesFallBack) {
  PostureInput in;
  in.point_mm = Vec3(0, 0, 0);
  in.tangent = Vec3(0, 1, 0);  // seam along Y
  in.side_l = Vec3(-1, 0, 0.01);
  in.side_r = Vec3(1, 0, 0.0);
  in.z_hint = Vec3(0.1, 0, -1);
  const Posture p = torch_posture(in);
  EXPECT_EQ(p.z_source, ZSource::stripe_normal);
  expect_rotation(p.r);
  EXPECT_LT(angle_between(p.r.col(2), Vec3(0, 0, -1)), 0.6 * kDeg);
  EXPECT_TRUE(p.r.col(0).isApprox(Vec3(0, 1, 0), 1e-12));
  // No sides: the hint projected on the normal plane.
  in.side_l.setZero();
  in.side_r.setZero();
  in.z_hint = Vec3(0, 0.5, -1);  // has a component along the tangent: removed
  const Posture h = torch_posture(in);
  EXPECT_EQ(h.z_source, ZSource::hint);
  EXPECT_TRUE(h.r.col(2).isApprox(Vec3(0, 0, -1), 1e-12));
  // Hint along the tangent and no sides: no posture.
  in.z_hint = Vec3(0, 1, 0);
  EXPECT_FALSE(torch_posture(in).ok());
  in.tangent.setZero();
  EXPECT_FALSE(torch_posture(in).ok());
}

TEST(TrajPosture, ForwardDirectionTowardMKeepsTheStripeInView) {
  // P_i at the origin, Z = -Z (plane pi_2: z = 0). P_(i+1) 1 mm ahead, 0.2 mm to the side
  // and 0.1 mm up; the camera 50 mm above it. The ray O_c -> P_(i+1) meets z = 0 at
  // M = O_c + lambda (P_(i+1) - O_c), lambda = 50 / 49.9: M = (1, 0.2 * 50 / 49.9, 0).
  PostureInput in;
  in.point_mm = Vec3(0, 0, 0);
  in.tangent = Vec3(1, 0, 0);
  in.side_l = Vec3(0, 1, 1);
  in.side_r = Vec3(0, -1, 1);
  in.next_mm = Vec3(1, 0.2, 0.1);
  in.has_next = true;
  in.camera_mm = Vec3(1, 0, 50);
  in.has_camera = true;
  const Posture p = torch_posture(in);
  ASSERT_EQ(p.x_source, XSource::toward_m);
  expect_rotation(p.r);
  const Vec3 m(1, 0.2 * 50 / 49.9, 0);
  EXPECT_TRUE(p.r.col(0).isApprox(m.normalized(), 1e-12)) << p.r.col(0).transpose();
  EXPECT_TRUE(p.r.col(2).isApprox(Vec3(0, 0, -1), 1e-12));
  // Ray parallel to pi_2: the tangent.
  in.camera_mm = Vec3(-10, 0.2, 0.0);
  in.next_mm = Vec3(1, 0.2, 0.0);
  EXPECT_EQ(torch_posture(in).x_source, XSource::tangent);
  // M_i behind P_i (more than 60 deg off the tangent): the tangent.
  in.camera_mm = Vec3(1, 0, 50);
  in.next_mm = Vec3(-1, 0.2, 0.0);
  const Posture b = torch_posture(in);
  EXPECT_EQ(b.x_source, XSource::tangent);
  EXPECT_TRUE(b.r.col(0).isApprox(Vec3(1, 0, 0), 1e-12));
  // No camera: the tangent.
  in.next_mm = Vec3(1, 0.2, 0.1);
  in.has_camera = false;
  EXPECT_EQ(torch_posture(in).x_source, XSource::tangent);
}

// ---- dual sequence ----

TEST(TrajDualSequence, ZeroOffsetGivesThePathPose) {
  const Transform p = transform_from_xyzrpy({10, 20, 30, 0.3, -0.2, 1.1});
  const Transform q = tracking_target(p, TorchAngles{});
  EXPECT_TRUE(q.isApprox(p, 1e-14));
  EXPECT_TRUE(tracking_offset(TorchAngles{}).isApprox(Transform::Identity(), 1e-15));
}

TEST(TrajDualSequence, PitchStandsTheToolBackAlongMinusZ) {
  // Path frame: X forward (+x), Z into the material (-z): Y = Z x X = -y.
  Mat3 r;
  r.col(0) = Vec3(1, 0, 0);
  r.col(2) = Vec3(0, 0, -1);
  r.col(1) = r.col(2).cross(r.col(0));
  const Transform p = make_transform(r, Vec3(5, 6, 7));
  TorchAngles a;
  a.pitch_mm = 15;
  const Transform q = tracking_target(p, a);
  EXPECT_TRUE(q.translation().isApprox(Vec3(5, 6, 22), 1e-12));  // 15 mm above, out of the material
  EXPECT_TRUE(q.linear().isApprox(r, 1e-14));
}

TEST(TrajDualSequence, TravelAngleTiltsTheTorchToPushAndWorkAngleSideways) {
  Mat3 r;
  r.col(0) = Vec3(1, 0, 0);
  r.col(2) = Vec3(0, 0, -1);
  r.col(1) = r.col(2).cross(r.col(0));  // -y
  const Transform p = make_transform(r, Vec3(0, 0, 0));
  // alpha > 0: the torch axis (toward the work) leans forward: the torch points along the
  // travel, its body trails: push (forehand).
  TorchAngles a;
  a.travel_rad = 10 * kDeg;
  a.pitch_mm = 15;
  const Transform q = tracking_target(p, a);
  const Vec3 axis = q.linear().col(2);
  EXPECT_NEAR(axis.dot(Vec3(1, 0, 0)), std::sin(10 * kDeg), 1e-12);
  EXPECT_NEAR(axis.y(), 0, 1e-12);
  // The tool point is behind and above the seam point, the axis passes through it.
  EXPECT_LT(q.translation().x(), 0);
  EXPECT_GT(q.translation().z(), 0);
  EXPECT_LT((q.translation() + 15 * axis - p.translation()).norm(), 1e-12);
  // beta > 0: rotation about the path X (right hand): the axis gets -sin(beta) along Y_p.
  TorchAngles b;
  b.work_rad = 20 * kDeg;
  const Vec3 ab = tracking_target(p, b).linear().col(2);
  EXPECT_NEAR(ab.dot(r.col(1)), -std::sin(20 * kDeg), 1e-12);
  EXPECT_NEAR(ab.dot(r.col(0)), 0, 1e-12);
}

TEST(TrajDualSequence, CombinedAnglesAreExactlyTheTravelAndWorkAngles) {
  // Travel angle: the axis against the plane normal to the seam = alpha; work angle: the
  // axis projected on that plane, against Z_p = beta (the AWS definitions).
  const Transform p = transform_from_xyzrpy({3, -4, 8, 0.4, 0.7, -1.9});
  for (double al : {-25.0, -5.0, 0.0, 12.0, 30.0}) {
    for (double be : {-40.0, -10.0, 0.0, 15.0, 45.0}) {
      TorchAngles a{al * kDeg, be * kDeg, 12.0};
      const Transform q = tracking_target(p, a);
      expect_rotation(q.linear());
      const Vec3 x = p.linear().col(0), y = p.linear().col(1), z = p.linear().col(2);
      const Vec3 axis = q.linear().col(2);
      EXPECT_NEAR(std::asin(axis.dot(x)), al * kDeg, 1e-12);
      EXPECT_NEAR(std::atan2(-axis.dot(y), axis.dot(z)), be * kDeg, 1e-12);
      EXPECT_TRUE((q.translation() + 12.0 * axis).isApprox(p.translation(), 1e-12));
    }
  }
}

// ---- PathBuilder ----

TEST(TrajPathBuilder, VGrooveOnAHelixFromDenseNoisyPoints) {
  // Seam points every 0.2 mm (fast camera), noise 0.02 mm, 60 deg V-groove sides with
  // 0.5 deg noise, camera 120 mm above and 40 mm behind each point.
  const Helix h;
  PathBuilderConfig cfg;
  cfg.torch = TorchAngles{10 * kDeg, 0, 15};
  PathBuilder b(cfg);
  std::mt19937 rng(31);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<PathPoint> out;
  const double step = 0.2, length = 250;
  int i = 0;
  auto drain = [&] {
    PathPoint pp;
    while (b.pop(pp)) out.push_back(pp);
  };
  for (double s = 0; s <= length; s += step, ++i) {
    const Section f = section(h, s);
    SeamPoint sp;
    sp.t_s = i * 0.01;
    sp.p_mm = h.p(s) + 0.02 * Vec3(g(rng), g(rng), g(rng));
    const double e = 0.5 * kDeg;
    sp.side_l = (std::sin(30 * kDeg) * f.b + std::cos(30 * kDeg) * f.n + e * Vec3(g(rng), g(rng), g(rng))) * 7.0;
    sp.side_r = (-std::sin(30 * kDeg) * f.b + std::cos(30 * kDeg) * f.n + e * Vec3(g(rng), g(rng), g(rng))) * 7.0;
    sp.camera_mm = h.p(s) + 120 * f.n - 40 * f.t;
    sp.has_camera = true;
    b.push(sp);
    drain();
    if (s > 20) {
      EXPECT_GT(b.latency_mm(), 4.5);  // m = 5 kept points of ~1.1 mm
      EXPECT_LT(b.latency_mm(), 7.0);
    }
  }
  const std::size_t before_flush = out.size();
  b.flush();
  drain();
  // The last m points, and the mean of the points after the last kept one.
  EXPECT_GE(out.size() - before_flush, 5u);
  EXPECT_LE(out.size() - before_flush, 6u);
  EXPECT_EQ(b.stats().emitted, b.stats().kept);
  EXPECT_EQ(b.stats().failed, 0u);
  EXPECT_NEAR(static_cast<double>(out.size()), length / 1.1, 20.0);
  EXPECT_EQ(b.latency_points(), 5);
  EXPECT_LT(b.latency_mm(), 0.1);  // after flush: everything released

  double max_pos = 0, max_z = 0, max_x = 0, sum_z2 = 0;
  int n = 0;
  for (std::size_t k = 0; k < out.size(); ++k) {
    const PathPoint& pp = out[k];
    expect_rotation(pp.path.linear());
    if (k > 1 && k + 1 < out.size()) {  // (the first kept point is alone, the last a tail mean)
      const double ds = pp.s_mm - out[k - 1].s_mm;
      EXPECT_GT(ds, 0.85);
      EXPECT_LT(ds, 1.3);
    }
    // Truth at the point's time (a kept point is the mean of a few: its mean time).
    const double s = pp.t_s / 0.01 * step;
    const Section f = section(h, s);
    // The target is the path pose times the offset (the dual sequence).
    EXPECT_TRUE(pp.target.isApprox(pp.path * tracking_offset(cfg.torch), 1e-12));
    if (k < 5 || k + 5 >= out.size()) continue;  // one-sided fits at the ends
    const Vec3 e = pp.path.translation() - h.p(s);
    max_pos = std::max(max_pos, (e - e.dot(f.t) * f.t).norm());  // across the seam
    const double ez = angle_between(pp.path.linear().col(2), -f.n) / kDeg;
    max_z = std::max(max_z, ez);
    sum_z2 += ez * ez;
    max_x = std::max(max_x, angle_between(pp.path.linear().col(0), f.t) / kDeg);
    ++n;
  }
  std::printf("[ figures  ] PathBuilder on a helix: cross-seam position max %.3f mm, Z max %.2f deg (rms %.2f), "
              "X vs tangent max %.2f deg\n",
              max_pos, max_z, std::sqrt(sum_z2 / n), max_x);
  EXPECT_LT(max_pos, 0.04);
  EXPECT_LT(max_z, 1.0);
  EXPECT_LT(max_x, 2.0);
  EXPECT_LT(b.stats().x_fallback, 3u);  // only the last point (no P_(i+1))
  EXPECT_EQ(b.stats().z_fallback, 0u);
}

TEST(TrajPathBuilder, RejectsBadConfigAndInput) {
  PathBuilderConfig c;
  c.fit_neighbours = 1;
  EXPECT_THROW(PathBuilder{c}, std::invalid_argument);
  c = {};
  c.downsample_mm = 0;
  EXPECT_THROW(PathBuilder{c}, std::invalid_argument);
  c = {};
  c.z_hint = Vec3::Zero();
  EXPECT_THROW(PathBuilder{c}, std::invalid_argument);
  PathBuilder b;
  SeamPoint p;
  p.p_mm = Vec3(std::nan(""), 0, 0);
  EXPECT_FALSE(b.push(p));
  EXPECT_EQ(b.stats().invalid, 1u);
  // Fewer points than a window, then flush: all released with lower-degree fits.
  for (int i = 0; i < 3; ++i) {
    p.t_s = i;
    p.p_mm = Vec3(0, 2.0 * i, 0);
    EXPECT_TRUE(b.push(p));
  }
  b.flush();
  PathPoint pp;
  int n = 0;
  while (b.pop(pp)) {
    EXPECT_TRUE(pp.path.linear().col(0).isApprox(Vec3(0, 1, 0), 1e-12));
    EXPECT_TRUE(pp.path.linear().col(2).isApprox(Vec3(0, 0, -1), 1e-12));  // the hint
    ++n;
  }
  EXPECT_EQ(n, 3);
}

TEST(TrajPathBuilder, TheTorchFallingBackDoesNotTurnThePathRound) {
  // The laser runs ahead of the torch: a torch that falls back (the velocity law slowed by
  // its angular limit, a robot that lags) measures the seam again behind the points already
  // kept. Those must not become path points: a path turned round behind the torch turns its
  // posture through 180 deg (seen at 40 mm/s in the simulated cell before this rule).
  PathBuilderConfig cfg;
  PathBuilder b(cfg);
  std::vector<PathPoint> out;
  auto push_at = [&](double x, int i) {
    SeamPoint sp;
    sp.t_s = 0.03 * i;
    sp.p_mm = Vec3(x, 0, 0);
    sp.side_l = Vec3(0, 1, 1);
    sp.side_r = Vec3(0, -1, 1);
    sp.camera_mm = sp.p_mm + Vec3(-40, 0, 120);
    sp.has_camera = true;
    b.push(sp);
    PathPoint pp;
    while (b.pop(pp)) out.push_back(pp);
  };
  int i = 0;
  for (double x = 0; x <= 30; x += 0.5) push_at(x, i++);   // forward to 30 mm
  for (double x = 30; x >= 18; x -= 0.5) push_at(x, i++);  // the laser back over 12 mm
  for (double x = 18; x <= 50; x += 0.5) push_at(x, i++);  // and on again
  b.flush();
  PathPoint pp;
  while (b.pop(pp)) out.push_back(pp);
  ASSERT_GT(out.size(), 30u);
  for (std::size_t k = 1; k < out.size(); ++k) {
    EXPECT_GT(out[k].path.translation().x(), out[k - 1].path.translation().x()) << "path point " << k;
    EXPECT_GT(out[k].path.linear().col(0).x(), 0.99) << "path point " << k << ": X turned";
  }
  EXPECT_GT(b.stats().behind, 20u);
  EXPECT_NEAR(out.back().path.translation().x(), 50, 1.0);
}
