// Simulator geometry: the seam curve, the joint profiles and the laser-plane stripe.
#include "seamtrack/sim/seam_curve.hpp"
#include "seamtrack/sim/workpiece.hpp"
#include "sim_support.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

using namespace seamtrack;
using namespace seamtrack::sim;
using config::JointType;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// The sensor of config/sim-cell.yaml: camera 150 mm from (50, 0, 0)_tool, 25 deg from the
// laser plane x_tool = 50 mm.
struct RefSensor {
  CameraModel camera;
  LaserPlane plane_camera;
  Transform tool_T_camera;
};

RefSensor reference_sensor() {
  Distortion d;
  d.model = DistortionModel::brown;
  d.k1 = -0.05;
  d.k2 = 0.02;
  RefSensor s;
  s.camera = CameraModel(Intrinsics{2400, 2400, 768, 512}, d);
  s.tool_T_camera = transform_from_xyzrpy({-13.3927, 0, -135.946, 25 * kDeg, 0, 90 * kDeg});
  // The laser plane x_tool = 50, expressed in the camera frame.
  const Transform cam_T_tool = s.tool_T_camera.inverse();
  s.plane_camera.normal = cam_T_tool.linear() * Vec3::UnitX();
  s.plane_camera.d_mm = -50.0 + Vec3::UnitX().dot(s.tool_T_camera.translation());
  return s;
}

// Laser plane in the base frame for a torch standing on the seam at s.
LaserPlane plane_for_tool(const RefSensor& sensor, const Transform& base_T_tool) {
  return plane_in_base(sensor.plane_camera, base_T_tool * sensor.tool_T_camera);
}

SeamCurve straight_seam(double length = 300) {
  const std::vector<Vec3> pts{Vec3(0, 0, 0), Vec3(length, 0, 0)};
  return SeamCurve(pts);
}

SeamCurve curved_seam() {
  const std::vector<Vec3> pts{Vec3(0, 0, 0), Vec3(80, 10, 2), Vec3(160, 35, 6), Vec3(240, 40, 4),
                              Vec3(320, 20, -3)};
  return SeamCurve(pts);
}

JointSpec joint(JointType t) { return test::reference_joint(t); }

double dist_to_polyline(const Vec2& p, std::span<const Vec2> poly) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < poly.size(); ++i) {
    const Vec2 a = poly[i], e = poly[i + 1] - poly[i];
    const double t = std::clamp((p - a).dot(e) / e.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (a + t * e - p).norm());
  }
  return best;
}

// Every stripe point lies on the laser plane and on the workpiece; the seam point on the
// seam curve.
void expect_stripe_consistent(const Workpiece& wp, const Stripe& st) {
  ASSERT_GT(st.count, 0);
  for (const StripePoint& p : st.span()) {
    EXPECT_NEAR(st.plane_base.signed_distance_mm(p.p_base), 0.0, 1e-6);
    EXPECT_GE(p.s_mm, 0.0);
    EXPECT_LE(p.s_mm, wp.curve().length());
    EXPECT_LT(dist_to_polyline(p.yz, wp.profile()), 1e-9);
    const SectionFrame f = wp.frame(p.s_mm);
    EXPECT_NEAR((p.p_base - f.origin).dot(f.t), 0.0, 1e-6) << "not in the cross-section at s";
    EXPECT_LT((f.to_base(p.yz) - p.p_base).norm(), 1e-9);
  }
  if (st.ok()) {
    const double s = wp.curve().closest_arc_length(st.seam_base_mm);
    EXPECT_LT((wp.curve().point(s) - st.seam_base_mm).norm(), 1e-6);
    EXPECT_NEAR(s, st.seam_s_mm, 1e-6);
    EXPECT_NEAR(st.plane_base.signed_distance_mm(st.seam_base_mm), 0.0, 1e-6);
    for (const auto& f : st.features) {
      EXPECT_NEAR(st.plane_base.signed_distance_mm(f.value), 0.0, 1e-6) << f.name;
    }
  }
}

double height(const Stripe& st, const Vec3& p) { return (p - st.frame.origin).dot(st.frame.n); }
double lateral(const Stripe& st, const Vec3& p) { return (p - st.frame.origin).dot(st.frame.b); }

const Vec3& feature(const Stripe& st, std::string_view name) {
  const Vec3* p = st.features.find(name);
  if (p == nullptr) {
    ADD_FAILURE() << "missing feature " << name;
    static const Vec3 zero = Vec3::Zero();
    return zero;
  }
  return *p;
}

Stripe stripe_at(const Workpiece& wp, double tool_s) {
  const RefSensor sensor = reference_sensor();
  Stripe st;
  wp.intersect(plane_for_tool(sensor, wp.tool_pose_on_seam(tool_s)), tool_s + 50, st);
  return st;
}

double angle_between(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace

// ---------------------------------------------------------------------------------------
// SeamCurve

TEST(SimSeamCurve, PassesThroughItsPoints) {
  const std::vector<Vec3> pts{Vec3(0, 0, 0), Vec3(50, 12, 1), Vec3(90, 30, 5), Vec3(150, 31, 2),
                              Vec3(200, 10, -4), Vec3(260, -5, 0)};
  for (SplineEnd end : {SplineEnd::natural, SplineEnd::not_a_knot}) {
    const SeamCurve c(pts, end);
    ASSERT_EQ(c.knots().size(), pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
      EXPECT_LT((c.point(c.knot_arc_length(i)) - pts[i]).norm(), 1e-8) << "knot " << i;
    }
    EXPECT_NEAR(c.knot_arc_length(pts.size() - 1), c.length(), 1e-12);
  }
}

TEST(SimSeamCurve, StraightTwoPointLine) {
  const Vec3 a(10, -20, 5), b(110, 30, 25);
  const std::vector<Vec3> pts{a, b};
  const SeamCurve c(pts);
  EXPECT_NEAR(c.length(), (b - a).norm(), 1e-9);
  const Vec3 dir = (b - a).normalized();
  for (double s : {0.0, 1.0, 33.3, 77.0, c.length()}) {
    EXPECT_LT((c.point(s) - (a + s * dir)).norm(), 1e-9) << s;
    EXPECT_LT((c.tangent(s) - dir).norm(), 1e-12);
  }
  // Clamped inside, continued outside.
  EXPECT_LT((c.point(-5) - a).norm(), 1e-12);
  EXPECT_LT((c.point_extended(-5) - (a - 5 * dir)).norm(), 1e-9);
  EXPECT_LT((c.point_extended(c.length() + 7) - (b + 7 * dir)).norm(), 1e-9);
}

TEST(SimSeamCurve, TangentIsUnitAndArcLengthParametrised) {
  const SeamCurve c = curved_seam();
  const double h = 1e-4;
  for (double s = 0.5; s < c.length() - 0.5; s += 3.7) {
    const Vec3 t = c.tangent(s);
    EXPECT_NEAR(t.norm(), 1.0, 1e-12);
    const Vec3 fd = (c.point(s + h) - c.point(s - h)) / (2 * h);
    EXPECT_LT((fd - t).norm(), 1e-6) << "s = " << s;
    // Arc-length parametrised: unit speed.
    EXPECT_NEAR((c.point(s + 0.01) - c.point(s)).norm(), 0.01, 1e-6);
  }
}

TEST(SimSeamCurve, CircleLengthCloseToAnalytic) {
  const double r = 200;
  std::vector<Vec3> pts;
  for (int i = 0; i <= 18; ++i) {
    const double a = kPi * i / 18.0;  // half circle through 19 points
    pts.emplace_back(r * std::cos(a), r * std::sin(a), 0);
  }
  const SeamCurve c(pts);
  EXPECT_NEAR(c.length(), kPi * r, kPi * r * 2e-5);
  for (double s = 0; s <= c.length(); s += 5) {
    EXPECT_NEAR(c.point(s).norm(), r, 0.01);
    EXPECT_NEAR(c.curvature_vector(s).norm(), 1.0 / r, 0.1 / r) << s;
  }
}

TEST(SimSeamCurve, ClosestArcLengthRoundTrip) {
  const SeamCurve c = curved_seam();
  for (double s : {0.0, 12.5, 100.0, 222.2, c.length()}) {
    EXPECT_NEAR(c.closest_arc_length(c.point(s)), s, 1e-7);
  }
}

TEST(SimSeamCurve, BadInputsGiveMessages) {
  const std::vector<Vec3> none;
  const std::vector<Vec3> one{Vec3(1, 2, 3)};
  const std::vector<Vec3> nan{Vec3(0, 0, 0), Vec3(std::nan(""), 0, 0)};
  const std::vector<Vec3> inf{Vec3(0, 0, 0), Vec3(1, std::numeric_limits<double>::infinity(), 0)};
  const std::vector<Vec3> repeated{Vec3(0, 0, 0), Vec3(10, 0, 0), Vec3(10, 0, 0), Vec3(20, 0, 0)};
  struct Case {
    const std::vector<Vec3>* pts;
    const char* expect;
  };
  for (const Case& k : {Case{&none, "at least 2 points (got 0)"}, Case{&one, "at least 2 points (got 1)"},
                        Case{&nan, "not finite"}, Case{&inf, "not finite"},
                        Case{&repeated, "seam points 1 and 2"}}) {
    const SeamCurveResult r = SeamCurve::create(*k.pts);
    EXPECT_FALSE(r.ok());
    EXPECT_NE(r.error.find(k.expect), std::string::npos) << r.error;
    EXPECT_THROW(SeamCurve c(*k.pts), std::invalid_argument);
  }
  EXPECT_NE(SeamCurve::create(repeated).error.find("repeated"), std::string::npos);
  const std::vector<Vec3> good{Vec3(0, 0, 0), Vec3(1, 0, 0)};
  EXPECT_TRUE(SeamCurve::create(good).ok());
  EXPECT_EQ(SeamCurve::validate(good), "");
}

// ---------------------------------------------------------------------------------------
// Workpiece

TEST(SimWorkpiece, SensorGeometryMatchesTheBrief) {
  const RefSensor s = reference_sensor();
  // In the camera frame the plane is 0 x - 0.906308 y + 0.422618 z - 63.3927 = 0.
  EXPECT_NEAR(s.plane_camera.normal.x(), 0.0, 1e-6);
  EXPECT_NEAR(s.plane_camera.normal.y(), -0.906308, 1e-5);
  EXPECT_NEAR(s.plane_camera.normal.z(), 0.422618, 1e-5);
  EXPECT_NEAR(s.plane_camera.d_mm, -63.3927, 1e-4);
  // The optical axis passes through (50, 0, 0)_tool, 150 mm away.
  const Vec3 c = s.tool_T_camera.inverse() * Vec3(50, 0, 0);
  EXPECT_NEAR(c.x(), 0, 1e-3);
  EXPECT_NEAR(c.y(), 0, 1e-3);
  EXPECT_NEAR(c.z(), 150, 1e-3);
}

TEST(SimWorkpiece, FrameIsRightHandedWithNormalTowardUp) {
  const Workpiece wp(curved_seam(), joint(JointType::v_groove));
  for (double s = 0; s <= wp.curve().length(); s += 20) {
    const SectionFrame f = wp.frame(s);
    EXPECT_NEAR(f.t.norm(), 1, 1e-12);
    EXPECT_NEAR(f.n.norm(), 1, 1e-12);
    EXPECT_NEAR(f.t.dot(f.n), 0, 1e-12);
    EXPECT_LT((f.b - f.n.cross(f.t)).norm(), 1e-12);
    EXPECT_GT(f.n.z(), 0.9);
    const Transform tool = wp.tool_pose_on_seam(s);
    EXPECT_LT((tool.linear().col(0) - f.t).norm(), 1e-12);
    EXPECT_LT((tool.linear().col(2) + f.n).norm(), 1e-12);
    EXPECT_NEAR(tool.linear().determinant(), 1.0, 1e-12);
  }
}

TEST(SimWorkpiece, VGrooveStripeShape) {
  const JointSpec j = joint(JointType::v_groove);
  const Workpiece wp(straight_seam(), j);
  const Stripe st = stripe_at(wp, 100);
  ASSERT_EQ(st.status, StripeStatus::ok);
  expect_stripe_consistent(wp, st);
  EXPECT_NEAR(st.seam_s_mm, 150, 1e-6);
  int vertices = 0;
  double zmin = 1e9, zmax = -1e9;
  for (const StripePoint& p : st.span()) {
    vertices += p.vertex ? 1 : 0;
    zmin = std::min(zmin, height(st, p.p_base));
    zmax = std::max(zmax, height(st, p.p_base));
  }
  EXPECT_GE(vertices, 6);
  EXPECT_NEAR(zmax, 0.0, 1e-6);
  EXPECT_NEAR(zmin, -j.thickness_mm, 1e-6);
  const Vec3& tel = feature(st, "Te_l");
  const Vec3& ter = feature(st, "Te_r");
  const Vec3& teb = feature(st, "Te_b");
  const Vec3& tec = feature(st, "Te_c");
  EXPECT_TRUE(st.features.contains("ed_l"));
  EXPECT_TRUE(st.features.contains("ed_r"));
  const double half_top = j.root_gap_mm / 2 + j.thickness_mm * std::tan(j.groove_angle_rad / 2);
  EXPECT_NEAR((tel - ter).norm(), 2 * half_top, 1e-6);
  EXPECT_NEAR(lateral(st, tel), -half_top, 1e-6);
  EXPECT_NEAR(height(st, teb), -j.thickness_mm, 1e-6);
  EXPECT_NEAR(lateral(st, teb), 0.0, 1e-6);
  EXPECT_LT((tec - st.seam_base_mm).norm(), 1e-12);
  // The bevels meet the groove's included angle.
  const Vec3 bl = wp.surface_point(st.seam_s_mm, Vec2(-j.root_gap_mm / 2, -j.thickness_mm));
  const Vec3 br = wp.surface_point(st.seam_s_mm, Vec2(j.root_gap_mm / 2, -j.thickness_mm));
  EXPECT_NEAR(angle_between(tel - bl, ter - br), j.groove_angle_rad, 1e-9);
}

TEST(SimWorkpiece, FilletStripeIsTwoLinesAtTheAngle) {
  for (double angle_deg : {90.0, 120.0, 60.0}) {
    JointSpec j = joint(JointType::fillet);
    j.groove_angle_rad = angle_deg * kDeg;
    const Workpiece wp(straight_seam(), j);
    const Stripe st = stripe_at(wp, 80);
    ASSERT_EQ(st.status, StripeStatus::ok);
    expect_stripe_consistent(wp, st);
    const Vec3& p0 = feature(st, "p0");
    const Vec3& p1 = feature(st, "p1");
    const Vec3& p2 = feature(st, "p2");
    EXPECT_LT((p0 - st.seam_base_mm).norm(), 1e-12);
    EXPECT_NEAR((p1 - p0).norm(), j.feature_distance_mm, 1e-6);
    EXPECT_NEAR((p2 - p0).norm(), j.feature_distance_mm, 1e-6);
    EXPECT_NEAR(angle_between(p1 - p0, p2 - p0), j.groove_angle_rad, 1e-6) << angle_deg;
    // Every stripe point is on one of the two lines p0-p1, p0-p2.
    for (const StripePoint& p : st.span()) {
      const Vec3 d = p.p_base - p0;
      const double off1 = d.cross((p1 - p0).normalized()).norm();
      const double off2 = d.cross((p2 - p0).normalized()).norm();
      EXPECT_LT(std::min(off1, off2), 1e-6);
    }
    // N is the bisector: both lines rise equally.
    EXPECT_NEAR(height(st, p1), height(st, p2), 1e-6);
    EXPECT_GT(height(st, p1), 0);
  }
}

TEST(SimWorkpiece, LapStripeHasAStepOfTheThickness) {
  const JointSpec j = joint(JointType::lap);
  const Workpiece wp(straight_seam(), j);
  const Stripe st = stripe_at(wp, 120);
  ASSERT_EQ(st.status, StripeStatus::ok);
  expect_stripe_consistent(wp, st);
  int upper = 0, lower = 0;
  for (const StripePoint& p : st.span()) {
    const double y = lateral(st, p.p_base), z = height(st, p.p_base);
    if (y < -1e-9) {
      EXPECT_NEAR(z, j.thickness_mm, 1e-6);
      ++upper;
    } else if (y > 1e-9) {
      EXPECT_NEAR(z, 0.0, 1e-6);
      ++lower;
    }
  }
  EXPECT_GT(upper, 5);
  EXPECT_GT(lower, 5);
  const Vec3& p0 = feature(st, "p0");
  const Vec3& p1 = feature(st, "p1");
  const Vec3& p2 = feature(st, "p2");
  EXPECT_NEAR(height(st, p1) - height(st, p0), j.thickness_mm, 1e-6);
  EXPECT_NEAR(height(st, p2), 0.0, 1e-6);
  const Vec3 edge_top = wp.surface_point(st.seam_s_mm, Vec2(0, j.thickness_mm));
  EXPECT_NEAR((p1 - edge_top).norm(), j.feature_distance_mm, 1e-6);
  EXPECT_NEAR((p2 - p0).norm(), j.feature_distance_mm, 1e-6);
}

TEST(SimWorkpiece, ButtStripeHasAGapOfTheRootGap) {
  const JointSpec j = joint(JointType::butt);
  const Workpiece wp(straight_seam(), j);
  const Stripe st = stripe_at(wp, 60);
  ASSERT_EQ(st.status, StripeStatus::ok);
  expect_stripe_consistent(wp, st);
  // The top surface has a gap of width g; inside it the stripe is t deeper.
  double gap_l = -1e9, gap_r = 1e9, zmin = 1e9;
  for (const StripePoint& p : st.span()) {
    const double y = lateral(st, p.p_base), z = height(st, p.p_base);
    zmin = std::min(zmin, z);
    if (std::abs(z) < 1e-9) {
      if (y < 0) gap_l = std::max(gap_l, y);
      if (y > 0) gap_r = std::min(gap_r, y);
    }
  }
  EXPECT_NEAR(gap_r - gap_l, j.root_gap_mm, 1e-6);
  EXPECT_NEAR(zmin, -j.thickness_mm, 1e-6);
  const Vec3& p0 = feature(st, "p0");
  EXPECT_NEAR((feature(st, "p1") - p0).norm(), j.feature_distance_mm, 1e-6);
  EXPECT_NEAR((feature(st, "p2") - p0).norm(), j.feature_distance_mm, 1e-6);
  EXPECT_NEAR(height(st, feature(st, "p1")), 0.0, 1e-6);
}

TEST(SimWorkpiece, CurvedSeamObliquePlaneStaysConsistent) {
  // Curved seam and a tool that is yawed and tilted: the laser plane is oblique to the
  // cross-section, so the stripe's points lie at different arc lengths.
  for (JointType t : config::all_joint_types) {
    const Workpiece wp(curved_seam(), joint(t));
    const RefSensor sensor = reference_sensor();
    for (double s : {40.0, 130.0, 210.0}) {
      const Transform tilt = transform_from_xyzrpy({0, 0, 0, 4 * kDeg, -6 * kDeg, 15 * kDeg});
      const Transform base_T_tool = wp.tool_pose_on_seam(s) * tilt;
      Stripe st;
      const StripeStatus status =
          wp.intersect(plane_for_tool(sensor, base_T_tool), s + 50, st);
      ASSERT_EQ(status, StripeStatus::ok) << config::to_string(t) << " s=" << s;
      expect_stripe_consistent(wp, st);
      double smin = 1e9, smax = -1e9;
      for (const StripePoint& p : st.span()) {
        smin = std::min(smin, p.s_mm);
        smax = std::max(smax, p.s_mm);
      }
      EXPECT_GT(smax - smin, 2.0) << "plane not oblique? " << config::to_string(t);
      if (t != JointType::v_groove) {
        const Vec3& p0 = feature(st, "p0");
        EXPECT_NEAR((feature(st, "p2") - p0).norm(), 5.0, 1e-6) << config::to_string(t);
      }
    }
  }
}

TEST(SimWorkpiece, StripeShortensAndVanishesAtTheSeamEnds) {
  const Workpiece wp(straight_seam(200), joint(JointType::v_groove));
  const RefSensor sensor = reference_sensor();
  // Perpendicular plane: before the start and after the end there is nothing.
  {
    Stripe st;
    EXPECT_EQ(wp.intersect(plane_for_tool(sensor, wp.tool_pose_on_seam(-60)), -10, st),
              StripeStatus::before_start);
    EXPECT_EQ(st.count, 0);
    EXPECT_TRUE(st.features.empty());
    EXPECT_NEAR(st.seam_s_mm, -10, 1e-6);
    EXPECT_EQ(wp.intersect(plane_for_tool(sensor, wp.tool_pose_on_seam(170)), 220, st),
              StripeStatus::after_end);
    EXPECT_EQ(st.count, 0);
  }
  // A yawed plane sweeping over the start: the stripe grows from nothing to full length.
  const Transform yaw = transform_from_xyzrpy({0, 0, 0, 0, 0, 20 * kDeg});
  double prev_len = -1;
  bool saw_partial = false;
  for (double s_tool = -75; s_tool <= -30; s_tool += 1.5) {
    // Tool positions before the start (the seam continued along its start tangent).
    Transform base_T_tool = wp.tool_pose_on_seam(0);
    base_T_tool.translation() = wp.curve().point_extended(s_tool);
    base_T_tool = base_T_tool * yaw;
    Stripe st;
    wp.intersect(plane_for_tool(sensor, base_T_tool), s_tool + 50, st);
    double len = 0;
    for (int i = 1; i < st.count; ++i) {
      const StripePoint& p = st.points[static_cast<std::size_t>(i)];
      if (!p.run_start) len += (p.p_base - st.points[static_cast<std::size_t>(i - 1)].p_base).norm();
      EXPECT_GE(p.s_mm, -1e-9);
    }
    if (st.count > 0) {
      expect_stripe_consistent(wp, st);
      bool clipped = false;
      for (const StripePoint& p : st.span()) clipped |= std::abs(p.s_mm) < 1e-6;
      if (len > 1 && len < 80) {
        saw_partial = true;
        EXPECT_TRUE(clipped) << "a partial stripe ends at the plate edge s = 0";
      }
    }
    EXPECT_GE(len, prev_len - 1e-9) << "the stripe grows as the sensor moves onto the plates";
    prev_len = len;
  }
  EXPECT_TRUE(saw_partial);
  EXPECT_GT(prev_len, 80);
}

TEST(SimWorkpiece, BadJointsAndUpVectorsGiveMessages) {
  JointSpec fillet = joint(JointType::fillet);
  fillet.groove_angle_rad = 0;
  auto r = Workpiece::create(straight_seam(), fillet);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.error.find("fillet"), std::string::npos) << r.error;

  JointSpec vg = joint(JointType::v_groove);
  vg.plate_half_width_mm = 5;
  r = Workpiece::create(straight_seam(), vg);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.error.find("half width"), std::string::npos) << r.error;

  JointSpec lap = joint(JointType::lap);
  lap.thickness_mm = -1;
  EXPECT_THROW(Workpiece(straight_seam(), lap), std::invalid_argument);

  r = Workpiece::create(straight_seam(), joint(JointType::butt), Vec3::UnitX());
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.error.find("up vector"), std::string::npos) << r.error;
  EXPECT_TRUE(Workpiece::create(straight_seam(), joint(JointType::butt)).ok());
}

TEST(SimWorkpiece, JointSpecFromConfigUsesDefaults) {
  config::JointConfig c;
  c.type = JointType::fillet;
  c.groove_angle_rad = 0;
  EXPECT_NEAR(JointSpec::from_config(c).groove_angle_rad, 90 * kDeg, 1e-12);
  c.type = JointType::v_groove;
  c.thickness_mm = 12;
  c.root_gap_mm = 1.5;
  const JointSpec j = JointSpec::from_config(c);
  EXPECT_NEAR(j.groove_angle_rad, 60 * kDeg, 1e-12);
  EXPECT_EQ(j.thickness_mm, 12);
  EXPECT_EQ(j.root_gap_mm, 1.5);
}
