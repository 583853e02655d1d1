// Camera model and laser triangulation, checked against OpenCV's own functions.
#include "seamtrack/core/sensor_model.hpp"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

using namespace seamtrack;

namespace {

struct Lens {
  const char* name;
  Intrinsics k;
  Distortion d;
};

// Several realistic distortion sets for a 1536x1024 (and one 2592x2048) sensor.
std::vector<Lens> lenses() {
  auto brown = [](double k1, double k2, double p1, double p2, double k3) {
    Distortion d;
    d.model = DistortionModel::brown;
    d.k1 = k1; d.k2 = k2; d.p1 = p1; d.p2 = p2; d.k3 = k3;
    return d;
  };
  return {
      {"none", {2400, 2400, 768, 512}, Distortion{}},
      {"mild_barrel", {2400, 2410, 770, 508}, brown(-0.08, 0.12, 0.0005, -0.0003, 0.0)},
      {"strong_barrel", {1800, 1790, 760, 515}, brown(-0.32, 0.15, 0.001, 0.002, -0.03)},
      {"pincushion", {3000, 3000, 768, 512}, brown(0.12, -0.05, -0.0008, 0.0006, 0.01)},
      {"large_sensor", {4200, 4195, 1296, 1024}, brown(-0.15, 0.3, 0.0002, 0.0001, -0.2)},
  };
}

cv::Mat camera_matrix(const Intrinsics& k) {
  return (cv::Mat_<double>(3, 3) << k.fx_px, 0, k.cx_px, 0, k.fy_px, k.cy_px, 0, 0, 1);
}
cv::Mat dist_coeffs(const Distortion& d) {
  return (cv::Mat_<double>(1, 5) << d.k1, d.k2, d.p1, d.p2, d.k3);
}

}  // namespace

TEST(CameraModel, ProjectionAgreesWithCvProjectPoints) {
  std::mt19937 rng(11);
  for (const Lens& lens : lenses()) {
    const CameraModel cam(lens.k, lens.d);
    const double w = 2 * lens.k.cx_px, h = 2 * lens.k.cy_px;
    // Random points whose undistorted image lies over the whole sensor.
    std::uniform_real_distribution<double> uu(0, w), vv(0, h), zz(80, 400);
    std::vector<cv::Point3d> obj;
    for (int i = 0; i < 2000; ++i) {
      const double z = zz(rng);
      obj.emplace_back((uu(rng) - lens.k.cx_px) / lens.k.fx_px * z,
                       (vv(rng) - lens.k.cy_px) / lens.k.fy_px * z, z);
    }
    std::vector<cv::Point2d> ref;
    cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), camera_matrix(lens.k),
                      dist_coeffs(lens.d), ref);
    for (std::size_t i = 0; i < obj.size(); ++i) {
      const auto uv = cam.project(Vec3(obj[i].x, obj[i].y, obj[i].z));
      ASSERT_TRUE(uv.has_value());
      EXPECT_NEAR(uv->x(), ref[i].x, 1e-6) << lens.name;
      EXPECT_NEAR(uv->y(), ref[i].y, 1e-6) << lens.name;
    }
  }
}

TEST(CameraModel, UndistortionAgreesWithCvUndistortPoints) {
  std::mt19937 rng(12);
  for (const Lens& lens : lenses()) {
    const CameraModel cam(lens.k, lens.d);
    const double w = 2 * lens.k.cx_px, h = 2 * lens.k.cy_px;
    std::uniform_real_distribution<double> uu(0, w), vv(0, h);
    std::vector<cv::Point2d> px;
    for (int i = 0; i < 2000; ++i) px.emplace_back(uu(rng), vv(rng));
    // OpenCV's default is 5 fixed-point iterations; ask it to converge fully so both
    // sides are exact solutions and the comparison is about correctness, not iteration count.
    std::vector<cv::Point2d> ref;
    cv::undistortPoints(px, ref, camera_matrix(lens.k), dist_coeffs(lens.d), cv::noArray(),
                        cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 500, 1e-15));
    for (std::size_t i = 0; i < px.size(); ++i) {
      const auto xy = cam.pixel_to_normalized(Vec2(px[i].x, px[i].y));
      ASSERT_TRUE(xy.has_value()) << lens.name << " at " << px[i];
      // Compare in pixels: normalized difference times focal length.
      EXPECT_NEAR(xy->x() * lens.k.fx_px, ref[i].x * lens.k.fx_px, 1e-6) << lens.name << " " << px[i];
      EXPECT_NEAR(xy->y() * lens.k.fy_px, ref[i].y * lens.k.fy_px, 1e-6) << lens.name << " " << px[i];
    }
  }
}

TEST(CameraModel, DistortUndistortRoundTrip) {
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> u(-0.35, 0.35);
  for (const Lens& lens : lenses()) {
    const CameraModel cam(lens.k, lens.d);
    for (int i = 0; i < 1000; ++i) {
      const Vec2 xy(u(rng), u(rng));
      const auto uv = cam.normalized_to_pixel(xy);
      ASSERT_TRUE(uv.has_value());
      const auto back = cam.pixel_to_normalized(*uv);
      ASSERT_TRUE(back.has_value());
      EXPECT_LT((*back - xy).norm() * lens.k.fx_px, 1e-8) << lens.name;
    }
  }
}

TEST(CameraModel, DivisionModelMatchesRttwEquation2) {
  Distortion d;
  d.model = DistortionModel::division;
  d.k = -0.2;
  const CameraModel cam({2000, 2000, 768, 512}, d);
  const Vec2 xy(0.2, -0.15);
  const double r2 = xy.squaredNorm();
  const Vec2 expect = xy * (2 / (1 + std::sqrt(1 - 4 * d.k * r2)));  // RTTW eq. 2
  const auto xd = cam.distort(xy);
  ASSERT_TRUE(xd.has_value());
  EXPECT_TRUE(xd->isApprox(expect, 1e-14));
  // The inverse is the classic division form x = x_d / (1 + k r_d^2).
  const auto back = cam.undistort(*xd);
  ASSERT_TRUE(back.has_value());
  EXPECT_TRUE(back->isApprox(xy, 1e-12));
  // k > 0 has no image beyond r^2 = 1/(4k): reported, not invented.
  d.k = 2.0;
  const CameraModel bad({2000, 2000, 768, 512}, d);
  EXPECT_FALSE(bad.distort(Vec2(0.5, 0.5)).has_value());
}

TEST(CameraModel, PointsBehindTheCameraDoNotProject) {
  const CameraModel cam({2000, 2000, 768, 512}, {});
  EXPECT_FALSE(cam.project(Vec3(0, 0, -10)).has_value());
  EXPECT_FALSE(cam.project(Vec3(1, 1, 0)).has_value());
}

namespace {

// A laser sensor like RTTW's: the laser plane tilted 25 degrees to the optical axis,
// crossing it about 150 mm in front of the camera.
SensorModel make_sensor(const Lens& lens) {
  const double a = 25.0 * std::numbers::pi / 180.0;
  const auto plane = LaserPlane::from_coefficients(0, std::cos(a), std::sin(a), -150 * std::sin(a));
  const Transform tool_T_cam = transform_from_xyzrpy({0, 60, 80, 0.1, -0.05, 0.02});
  return SensorModel(CameraModel(lens.k, lens.d), *plane, tool_T_cam);
}

}  // namespace

TEST(SensorModel, TriangulatedPointsLieOnThePlaneAndReprojectToTheirPixel) {
  std::mt19937 rng(14);
  for (const Lens& lens : lenses()) {
    const SensorModel s = make_sensor(lens);
    std::uniform_real_distribution<double> uu(0, 2 * lens.k.cx_px), vv(0, 2 * lens.k.cy_px);
    for (int i = 0; i < 1000; ++i) {
      const Vec2 uv(uu(rng), vv(rng));
      const Triangulated t = s.pixel_to_camera(uv);
      ASSERT_TRUE(t.ok()) << to_string(t.status);
      EXPECT_NEAR(s.plane().signed_distance_mm(t.p), 0, 1e-9);
      const auto back = s.camera().project(t.p);
      ASSERT_TRUE(back.has_value());
      EXPECT_LT((*back - uv).norm(), 1e-6) << lens.name;
    }
  }
}

TEST(SensorModel, MatchesMultiEquation5ForAnUndistortedCamera) {
  // MULTI eq. 5 written out with the plane's raw coefficients A B C D.
  const double A = 0.1, B = 0.8, C = 0.5, D = -70;
  const double fx = 2400, fy = 2380, u0 = 770, v0 = 510;
  const SensorModel s(CameraModel({fx, fy, u0, v0}, {}), *LaserPlane::from_coefficients(A, B, C, D),
                      Transform::Identity());
  for (const Vec2& uv : {Vec2(100, 900), Vec2(770, 510), Vec2(1500, 30)}) {
    const double u = uv.x(), v = uv.y();
    const double den = C * fy * fx + A * fy * (u - u0) + B * fx * (v - v0);
    const Vec3 expect(-D * fy * (u - u0) / den, -D * fx * (v - v0) / den, -D * fx * fy / den);
    const Triangulated t = s.pixel_to_camera(uv);
    ASSERT_TRUE(t.ok());
    EXPECT_TRUE(t.p.isApprox(expect, 1e-12)) << t.p.transpose() << " vs " << expect.transpose();
  }
}

TEST(SensorModel, RayParallelToThePlaneIsAClearFailure) {
  // Plane x = 10 contains direction (0, y, 1): the central ray is parallel to it.
  const SensorModel s(CameraModel({1000, 1000, 500, 500}, {}), *LaserPlane::from_coefficients(1, 0, 0, -10),
                      Transform::Identity());
  const Triangulated t = s.pixel_to_camera(Vec2(500, 700));
  EXPECT_EQ(t.status, TriangulationStatus::ray_parallel);
  EXPECT_STREQ(to_string(t.status), "viewing ray parallel to the laser plane");
  // A ray that meets the plane behind the camera.
  const SensorModel s2(CameraModel({1000, 1000, 500, 500}, {}), *LaserPlane::from_coefficients(0, 0, 1, 10),
                       Transform::Identity());
  EXPECT_EQ(s2.pixel_to_camera(Vec2(500, 500)).status, TriangulationStatus::behind_camera);
}

TEST(SensorModel, DegeneratePlaneCoefficientsAreRejected) {
  EXPECT_FALSE(LaserPlane::from_coefficients(0, 0, 0, 5).has_value());
  EXPECT_FALSE(LaserPlane::from_coefficients(std::nan(""), 0, 1, 5).has_value());
  const auto p = LaserPlane::from_coefficients(0, 0, 2, -10);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(p->normal.z(), 1, 1e-15);
  EXPECT_NEAR(p->d_mm, -5, 1e-15);
}

TEST(SensorModel, CameraToBaseChainsHandEyeAndRobotPose) {
  // MULTI eq. 6: bP = bT_t * tT_c * cP, checked against a hand-built 4x4 product.
  const Lens lens = lenses()[1];
  const SensorModel s = make_sensor(lens);
  const Transform base_T_tool = transform_from_xyzrpy({450, 10, 210, 3.0, 0.1, -1.2});
  const Vec3 pc(3, -2, 151);
  const Mat4 m = base_T_tool.matrix() * s.tool_T_camera().matrix();
  const Eigen::Vector4d expect = m * Eigen::Vector4d(pc.x(), pc.y(), pc.z(), 1);
  EXPECT_TRUE(s.camera_to_base(pc, base_T_tool).isApprox(expect.head<3>(), 1e-12));
  const Vec2 uv(800, 600);
  const Triangulated tb = s.pixel_to_base(uv, base_T_tool);
  ASSERT_TRUE(tb.ok());
  EXPECT_TRUE(tb.p.isApprox(s.camera_to_base(s.pixel_to_camera(uv).p, base_T_tool), 1e-12));
}

TEST(SensorModel, LaserPlaneCutsALine) {
  // The plane x + z = 10 (normalised): the line (0, 3, 0) + t (1, 0, 0) cuts it at t = 10,
  // with the direction's length as the unit; a line inside a parallel plane has no cut.
  const auto p = LaserPlane::from_coefficients(1, 0, 1, -10);
  ASSERT_TRUE(p.has_value());
  const auto t = p->line_parameter(Vec3(0, 3, 0), Vec3(1, 0, 0));
  ASSERT_TRUE(t.has_value());
  EXPECT_NEAR(*t, 10, 1e-12);
  EXPECT_NEAR(*p->line_parameter(Vec3(0, 3, 0), Vec3(2, 0, 0)), 5, 1e-12);
  EXPECT_NEAR(p->signed_distance_mm(Vec3(0, 3, 0) + *t * Vec3(1, 0, 0)), 0, 1e-12);
  EXPECT_FALSE(p->line_parameter(Vec3(0, 0, 0), Vec3(1, 0, -1)).has_value());
  EXPECT_FALSE(p->line_parameter(Vec3(0, 0, 0), Vec3(0, 0, 0)).has_value());
  EXPECT_FALSE(p->line_parameter(Vec3(0, 0, 0), Vec3(std::nan(""), 0, 0)).has_value());
}
