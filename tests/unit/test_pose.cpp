#include "seamtrack/core/pose.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

using namespace seamtrack;
constexpr double kPi = std::numbers::pi;

namespace {
double deg(double d) { return d * kPi / 180.0; }
}  // namespace

TEST(Pose, ElementaryRotationsMatchHandComputedMatrices) {
  // Rx(90) takes +Y to +Z; Ry(90) takes +Z to +X; Rz(90) takes +X to +Y.
  EXPECT_TRUE((rot_x(deg(90)) * Vec3::UnitY()).isApprox(Vec3::UnitZ(), 1e-12));
  EXPECT_TRUE((rot_y(deg(90)) * Vec3::UnitZ()).isApprox(Vec3::UnitX(), 1e-12));
  EXPECT_TRUE((rot_z(deg(90)) * Vec3::UnitX()).isApprox(Vec3::UnitY(), 1e-12));
}

TEST(Pose, RpyIsZYXFixedAxisOrder) {
  // Hand-computed: Rx=90, Ry=0, Rz=90. Rx first maps Y->Z, then Rz maps X->Y.
  const Mat3 r = rotation_from_rpy(deg(90), 0, deg(90));
  Mat3 expect;
  expect << 0, 0, 1,  //
      1, 0, 0,        //
      0, 1, 0;
  EXPECT_TRUE(r.isApprox(expect, 1e-12)) << r;
  // Rx=30, Ry=45, Rz=60 against the explicit product of RTTW eq. 9-11.
  const double a = deg(30), b = deg(45), c = deg(60);
  Mat3 r1, r2, r3;
  r1 << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  r2 << std::cos(b), 0, std::sin(b), 0, 1, 0, -std::sin(b), 0, std::cos(b);
  r3 << std::cos(c), -std::sin(c), 0, std::sin(c), std::cos(c), 0, 0, 0, 1;
  EXPECT_TRUE(rotation_from_rpy(a, b, c).isApprox(r3 * r2 * r1, 1e-12));
  // And Eigen's own Euler angles: (Z, Y, X) order.
  const Vec3 eul = rotation_from_rpy(a, b, c).eulerAngles(2, 1, 0);
  EXPECT_NEAR(eul[0], c, 1e-12);
  EXPECT_NEAR(eul[1], b, 1e-12);
  EXPECT_NEAR(eul[2], a, 1e-12);
}

TEST(Pose, RpyRoundTripOnRandomAngles) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-kPi, kPi), h(-kPi / 2 + 1e-3, kPi / 2 - 1e-3);
  for (int i = 0; i < 1000; ++i) {
    const double rx = u(rng), ry = h(rng), rz = u(rng);
    const Vec3 back = rpy_from_rotation(rotation_from_rpy(rx, ry, rz));
    EXPECT_NEAR(back.x(), rx, 1e-9);
    EXPECT_NEAR(back.y(), ry, 1e-9);
    EXPECT_NEAR(back.z(), rz, 1e-9);
  }
}

TEST(Pose, RpyAtGimbalLockStillReproducesTheRotation) {
  for (double ry : {kPi / 2, -kPi / 2}) {
    const Mat3 r = rotation_from_rpy(deg(20), ry, deg(-70));
    const Vec3 back = rpy_from_rotation(r);
    EXPECT_TRUE(rotation_from_rpy(back.x(), back.y(), back.z()).isApprox(r, 1e-9));
  }
}

TEST(Pose, TransformFromXyzRpyRoundTrip) {
  const XyzRxRyRz p{400, -100, 200, deg(170), deg(-10), deg(35)};
  const Transform t = transform_from_xyzrpy(p);
  const XyzRxRyRz q = xyzrpy_from_transform(t);
  EXPECT_NEAR(q.x_mm, 400, 1e-12);
  EXPECT_NEAR(q.y_mm, -100, 1e-12);
  EXPECT_NEAR(q.z_mm, 200, 1e-12);
  EXPECT_NEAR(q.rx_rad, p.rx_rad, 1e-12);
  EXPECT_NEAR(q.ry_rad, p.ry_rad, 1e-12);
  EXPECT_NEAR(q.rz_rad, p.rz_rad, 1e-12);
  // A transform maps child-frame points into the parent: the tool origin is at T.
  EXPECT_TRUE((t * Vec3::Zero()).isApprox(Vec3(400, -100, 200)));
}

TEST(Pose, QuaternionAndAxisAngleRoundTrips) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 200; ++i) {
    Vec3 axis(u(rng), u(rng), u(rng));
    axis.normalize();
    const double angle = std::abs(u(rng)) * kPi * 0.999;
    const Vec3 rv = axis * angle;
    const Mat3 r = matrix_from_rotation_vector(rv);
    EXPECT_TRUE(rotation_vector_from_matrix(r).isApprox(rv, 1e-9));
    const Quat q(r);
    EXPECT_TRUE(q.toRotationMatrix().isApprox(r, 1e-12));
  }
  EXPECT_TRUE(matrix_from_rotation_vector(Vec3::Zero()).isApprox(Mat3::Identity()));
}

TEST(Pose, RotationAngleBetween) {
  EXPECT_NEAR(rotation_angle_between(rot_z(deg(10)), rot_z(deg(40))), deg(30), 1e-12);
  EXPECT_NEAR(rotation_angle_between(Mat3::Identity(), rot_x(deg(179))), deg(179), 1e-9);
}

TEST(Pose, SlerpInterpolationIsHalfwayInAngleAndLinearInTranslation) {
  const Transform a = make_transform(rot_z(0), Vec3(0, 0, 0));
  const Transform b = make_transform(rot_z(deg(90)), Vec3(10, 20, -30));
  const Transform m = interpolate(a, b, 0.5);
  EXPECT_TRUE(m.linear().isApprox(rot_z(deg(45)), 1e-12));
  EXPECT_TRUE(m.translation().isApprox(Vec3(5, 10, -15), 1e-12));
  EXPECT_TRUE(interpolate(a, b, 0).isApprox(a, 1e-12));
  EXPECT_TRUE(interpolate(a, b, 1).isApprox(b, 1e-12));
}

TEST(Pose, PoseAtInterpolatesTimestampedHistory) {
  std::vector<StampedPose> h;
  for (int i = 0; i < 10; ++i) {
    h.push_back({0.1 * i, make_transform(rot_z(deg(10.0 * i)), Vec3(1.0 * i, 0, 0))});
  }
  const auto p = pose_at(h, 0.35);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(p->translation().x(), 3.5, 1e-9);
  EXPECT_NEAR(rotation_angle_between(p->linear(), rot_z(deg(35))), 0, 1e-9);
  // Exactly on a sample.
  EXPECT_NEAR(pose_at(h, 0.2)->translation().x(), 2.0, 1e-9);
  // Outside the history: refused unless within the extrapolation margin.
  EXPECT_FALSE(pose_at(h, 0.95).has_value());
  EXPECT_FALSE(pose_at(h, -0.01).has_value());
  const auto ex = pose_at(h, 0.95, 0.1);
  ASSERT_TRUE(ex.has_value());
  EXPECT_NEAR(ex->translation().x(), 9.5, 1e-9);
  EXPECT_FALSE(pose_at(std::span<const StampedPose>{}, 0.0).has_value());
}
