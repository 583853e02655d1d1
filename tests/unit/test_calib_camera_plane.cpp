// Camera and laser-plane calibration against the simulator's known truth (pixel noise on).
#include "seamtrack/calib/camera.hpp"
#include "seamtrack/calib/plane.hpp"
#include "seamtrack/sim/calib_render.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace seamtrack {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

cv::Mat to_mat(const hal::Image8& img) {
  return cv::Mat(img.height, img.width, CV_8UC1, const_cast<std::uint8_t*>(img.data()),
                 static_cast<std::size_t>(img.stride))
      .clone();
}

struct CalibSim {
  config::CellConfig cell = test::sim_cell();
  sim::Checkerboard board;
  calib::BoardSpec spec{board.cols, board.rows, board.square_mm};
  sim::CalibRenderer renderer{cell.calibration.camera_model(), cell.camera.width_px, cell.camera.height_px};
};

const CalibSim& setup() {
  static const CalibSim s;
  return s;
}

TEST(CalibRender, CornersMatchTheProjectedTruth) {
  const CalibSim& s = setup();
  const auto views = sim::camera_calibration_views(s.renderer, s.board, 3, 7);
  ASSERT_EQ(views.size(), 3u);
  hal::Image8 img;
  for (std::size_t k = 0; k < views.size(); ++k) {
    s.renderer.render_board(s.board, views[k], k, img);
    const auto c = calib::find_corners(to_mat(img), s.spec);
    ASSERT_TRUE(c) << "view " << k;
    const auto truth = s.board.corners();
    double worst = 0;
    for (std::size_t i = 0; i < truth.size(); ++i) {
      const auto uv = s.renderer.camera().project(views[k] * truth[i]);
      ASSERT_TRUE(uv);
      worst = std::max(worst, (*uv - Vec2((*c)[i].x, (*c)[i].y)).norm());
    }
    EXPECT_LT(worst, 0.2) << "view " << k << ": corners in the board's order, sub-pixel";
  }
}

TEST(CalibCamera, RecoversTheIntrinsics) {
  const CalibSim& s = setup();
  const auto views = sim::camera_calibration_views(s.renderer, s.board, 15, 3);
  ASSERT_GE(views.size(), 14u);
  std::vector<calib::NamedImage> images;
  hal::Image8 img;
  for (std::size_t k = 0; k < views.size(); ++k) {
    s.renderer.render_board(s.board, views[k], k, img);
    images.push_back({"board-" + std::to_string(k), to_mat(img)});
  }
  const auto r = calib::calibrate_camera(images, s.spec);
  const Intrinsics& t = s.cell.calibration.intrinsics;
  EXPECT_NEAR(r.intrinsics.fx_px / t.fx_px, 1.0, 0.005);
  EXPECT_NEAR(r.intrinsics.fy_px / t.fy_px, 1.0, 0.005);
  EXPECT_NEAR(r.intrinsics.cx_px, t.cx_px, 1.0);
  EXPECT_NEAR(r.intrinsics.cy_px, t.cy_px, 1.0);
  EXPECT_NEAR(r.distortion.k1, s.cell.calibration.distortion.k1, 0.01);
  EXPECT_LT(r.rms_px, 0.3);
  EXPECT_EQ(r.used_views, static_cast<int>(views.size()));
  EXPECT_TRUE(r.warnings.empty()) << test::joined(r.warnings);
  std::printf("[calib] camera: fx %.3f fy %.3f cx %.3f cy %.3f k1 %.5f k2 %.5f rms %.4f px coverage %.2f\n",
              r.intrinsics.fx_px, r.intrinsics.fy_px, r.intrinsics.cx_px, r.intrinsics.cy_px, r.distortion.k1,
              r.distortion.k2, r.rms_px, r.coverage);
}

TEST(CalibPlane, RecoversTheLaserPlane) {
  const CalibSim& s = setup();
  const LaserPlane& truth = s.cell.calibration.laser_plane;
  const auto views = sim::plane_calibration_views(s.renderer, s.board, truth, 8, 5);
  ASSERT_GE(views.size(), 7u);
  std::vector<calib::PlanePair> pairs;
  hal::Image8 img;
  for (std::size_t k = 0; k < views.size(); ++k) {
    calib::PlanePair p;
    p.name = "pair-" + std::to_string(k);
    s.renderer.render_board(s.board, views[k], 2 * k, img);
    p.board = to_mat(img);
    s.renderer.render_laser(s.board, views[k], truth, 2 * k + 1, img);
    p.laser = to_mat(img);
    pairs.push_back(std::move(p));
  }
  // With the true camera: isolates the plane step.
  const auto r = calib::calibrate_plane(pairs, s.renderer.camera(), s.spec);
  const double angle = std::acos(std::clamp(r.plane.normal.dot(truth.normal), -1.0, 1.0)) * kDeg;
  EXPECT_LT(angle, 0.1);
  EXPECT_NEAR(r.plane.d_mm, truth.d_mm, 0.05);
  EXPECT_LT(r.rms_mm, 0.03);
  EXPECT_EQ(r.used_pairs, static_cast<int>(views.size()));
  std::printf("[calib] plane: n (%.6f %.6f %.6f) d %.4f mm, angle %.4f deg, rms %.4f mm, %d/%d points, %d pairs\n",
              r.plane.normal.x(), r.plane.normal.y(), r.plane.normal.z(), r.plane.d_mm, angle, r.rms_mm, r.inliers,
              r.points, r.used_pairs);
}

}  // namespace
}  // namespace seamtrack
