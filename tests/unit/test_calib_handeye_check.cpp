// Hand-eye calibration, the square check (MULTI §4.1) and the YAML the steps write, against
// the simulator's known truth (pixel noise and robot pose noise on); error paths.
#include "seamtrack/calib/calib_yaml.hpp"
#include "seamtrack/calib/check.hpp"
#include "seamtrack/calib/handeye.hpp"
#include "seamtrack/calib/plane.hpp"
#include "seamtrack/sim/calib_render.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

namespace seamtrack {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

cv::Mat mat_of(const hal::Image8& img) {
  return cv::Mat(img.height, img.width, CV_8UC1, const_cast<std::uint8_t*>(img.data()),
                 static_cast<std::size_t>(img.stride))
      .clone();
}

struct Cell {
  config::CellConfig cell = test::sim_cell();
  sim::Checkerboard board;
  calib::BoardSpec spec{board.cols, board.rows, board.square_mm};
  sim::CalibRenderer renderer{cell.calibration.camera_model(), cell.camera.width_px, cell.camera.height_px};
};
const Cell& cell() {
  static const Cell c;
  return c;
}

// The board lies on the table; the sensor looks down at it from the tool.
Transform table_board() { return make_transform(rotation_from_rpy(std::numbers::pi, 0, 0.5), Vec3(900, 150, 20)); }

TEST(CalibHandEye, RecoversToolTCamera) {
  const Cell& c = cell();
  const Transform truth = c.cell.calibration.tool_T_camera;
  const auto he = sim::hand_eye_views(c.renderer, c.board, table_board(), truth, 12, 0.01, 0.005 / kDeg, 11);
  ASSERT_GE(he.base_T_tool.size(), 10u);
  std::vector<calib::HandEyeView> views;
  hal::Image8 img;
  for (std::size_t k = 0; k < he.reported.size(); ++k) {
    c.renderer.render_board(c.board, he.camera_T_board[k], 100 + k, img);
    views.push_back({"pose-" + std::to_string(k), mat_of(img), he.reported[k]});
  }
  const auto r = calib::calibrate_hand_eye(views, c.renderer.camera(), c.spec);
  const double dt = (r.X.translation() - truth.translation()).norm();
  const double dr = rotation_angle_between(r.X.linear(), truth.linear()) * kDeg;
  EXPECT_LT(dt, 0.2);
  EXPECT_LT(dr, 0.05);
  EXPECT_LT(r.after.mean_t_mm, 0.2);
  EXPECT_LE(r.after.mean_t_mm, r.before.mean_t_mm + 1e-9);
  const double bt = (r.Z.translation() - table_board().translation()).norm();
  EXPECT_LT(bt, 0.5) << "base_T_board";
  std::printf("[calib] hand-eye: method %s, |dt| %.4f mm, dR %.4f deg; E_T %.4f -> %.4f mm, E_R %.4f %.4f %.4f deg\n",
              r.method.c_str(), dt, dr, r.before.mean_t_mm, r.after.mean_t_mm, r.after.mean_rx_deg,
              r.after.mean_ry_deg, r.after.mean_rz_deg);
  for (const auto& m : r.methods)
    std::printf("[calib]   %-14s ok %d E_T %.4f mm\n", m.name.c_str(), m.ok ? 1 : 0, m.errors.mean_t_mm);
}

TEST(CalibHandEye, FixedSensorAXZB) {
  // Exact board poses (no images): the AX = ZB path for a sensor fixed in the cell.
  const Transform base_T_camera = make_transform(rotation_from_rpy(3.0, 0.1, 0.4), Vec3(700, -200, 600));
  const Transform tool_T_board = make_transform(rotation_from_rpy(0, 0.2, 0), Vec3(0, 10, 80));
  std::vector<Transform> B, A;
  for (int k = 0; k < 10; ++k) {
    const Transform bt = make_transform(rotation_from_rpy(3.1 + 0.2 * std::sin(k), 0.3 * std::cos(1.7 * k), 0.5 * k),
                                        Vec3(650 + 10 * k, -180 + 5 * k, 450 - 3 * k));
    B.push_back(bt);
    A.push_back(base_T_camera.inverse() * bt * tool_T_board);
  }
  calib::HandEyeOptions o;
  o.mount = calib::Mount::fixed;
  const auto r = calib::solve_hand_eye(B, A, o);
  EXPECT_LT((r.X.translation() - base_T_camera.translation()).norm(), 1e-3);
  EXPECT_LT(rotation_angle_between(r.X.linear(), base_T_camera.linear()) * kDeg, 1e-4);
  EXPECT_LT((r.Z.translation() - tool_T_board.translation()).norm(), 1e-3);
}

TEST(CalibHandEye, RejectsDegeneratePoses) {
  std::vector<Transform> B, A;
  for (int k = 0; k < 8; ++k) {
    B.push_back(make_transform(Mat3::Identity(), Vec3(10.0 * k, 0, 0)));  // translations only
    A.push_back(make_transform(Mat3::Identity(), Vec3(0, 0, 150.0 + k)));
  }
  try {
    calib::solve_hand_eye(B, A);
    FAIL() << "no error";
  } catch (const calib::CalibError& e) {
    EXPECT_EQ(e.kind(), calib::ErrorKind::bad_input);
    EXPECT_NE(std::string(e.what()).find("degenerate robot poses"), std::string::npos) << e.what();
  }
  B.resize(3);
  A.resize(3);
  EXPECT_THROW(calib::solve_hand_eye(B, A), calib::CalibError);  // too few
}

// The whole chain on rendered images: camera -> plane -> square check (MULTI §4.1, eq. 26).
TEST(CalibCheck, SquaresAlongTheLaserLine) {
  const Cell& c = cell();
  const LaserPlane& plane = c.cell.calibration.laser_plane;
  hal::Image8 img;
  std::vector<calib::NamedImage> cam_images;
  for (const auto& v : sim::camera_calibration_views(c.renderer, c.board, 14, 21)) {
    c.renderer.render_board(c.board, v, 300 + cam_images.size(), img);
    cam_images.push_back({"board-" + std::to_string(cam_images.size()), mat_of(img)});
  }
  const auto cam = calib::calibrate_camera(cam_images, c.spec);
  const CameraModel model(cam.intrinsics, cam.distortion);
  std::vector<calib::PlanePair> pairs;
  for (const auto& v : sim::plane_calibration_views(c.renderer, c.board, plane, 7, 22)) {
    calib::PlanePair p;
    p.name = "pair-" + std::to_string(pairs.size());
    c.renderer.render_board(c.board, v, 400 + 2 * pairs.size(), img);
    p.board = mat_of(img);
    c.renderer.render_laser(c.board, v, plane, 401 + 2 * pairs.size(), img);
    p.laser = mat_of(img);
    pairs.push_back(std::move(p));
  }
  const auto pl = calib::calibrate_plane(pairs, model, c.spec);
  const double angle = std::acos(std::clamp(pl.plane.normal.dot(plane.normal), -1.0, 1.0)) * kDeg;
  EXPECT_LT(angle, 0.1);
  EXPECT_NEAR(pl.plane.d_mm, plane.d_mm, 0.05);
  std::vector<calib::NamedImage> boards, lasers;
  for (const auto& v : sim::check_views(c.renderer, c.board, plane, 3, 23)) {
    c.renderer.render_board(c.board, v, 500 + 2 * boards.size(), img);
    boards.push_back({"check-" + std::to_string(boards.size()) + "-board", mat_of(img)});
    c.renderer.render_laser(c.board, v, plane, 501 + 2 * lasers.size(), img);
    lasers.push_back({"check-" + std::to_string(lasers.size()) + "-laser", mat_of(img)});
  }
  ASSERT_EQ(boards.size(), 3u);
  const SensorModel sensor(model, pl.plane, Transform::Identity());
  const auto r = calib::square_check(boards, lasers, sensor, c.spec);
  EXPECT_EQ(r.squares.size(), 3u * static_cast<std::size_t>(c.board.cols - 1));
  EXPECT_LE(r.mean_abs_error_mm, 0.05);
  for (const auto& p : r.pairs) EXPECT_LT(p.line_offset_px, 0.5) << p.name;
  std::printf("[calib] chain: fx %.3f cx %.3f cy %.3f; plane angle %.4f deg d %+.4f mm; check %zu squares mean |e| %.4f "
              "mm, e in [%.4f, %.4f] mm\n",
              cam.intrinsics.fx_px, cam.intrinsics.cx_px, cam.intrinsics.cy_px, angle, pl.plane.d_mm - plane.d_mm,
              r.squares.size(), r.mean_abs_error_mm, r.min_error_mm, r.max_error_mm);

  // A laser line not on a row of corners: named and rejected.
  std::vector<calib::NamedImage> off_b{{"off-board", pairs[0].board}}, off_l{{"off-laser", pairs[0].laser}};
  try {
    calib::square_check(off_b, off_l, sensor, c.spec);
    ADD_FAILURE() << "no error";
  } catch (const calib::CalibError& e) {
    EXPECT_NE(std::string(e.what()).find("off-board"), std::string::npos) << e.what();
  }
}

TEST(CalibErrors, WrongBoardSizeAndTooFewImages) {
  const Cell& c = cell();
  hal::Image8 img;
  std::vector<calib::NamedImage> images;
  for (const auto& v : sim::camera_calibration_views(c.renderer, c.board, 3, 5)) {
    c.renderer.render_board(c.board, v, images.size(), img);
    images.push_back({"view-" + std::to_string(images.size()) + ".png", mat_of(img)});
  }
  try {
    calib::calibrate_camera(images, calib::parse_board("8x6", 7));
    FAIL() << "no error";
  } catch (const calib::CalibError& e) {
    const std::string w = e.what();
    EXPECT_EQ(e.kind(), calib::ErrorKind::bad_input);
    EXPECT_NE(w.find("check --board"), std::string::npos) << w;
    EXPECT_NE(w.find("view-0.png"), std::string::npos) << w;
  }
  try {
    calib::calibrate_camera(images, c.spec);
    FAIL() << "no error";
  } catch (const calib::CalibError& e) {
    EXPECT_NE(std::string(e.what()).find("need at least 6"), std::string::npos) << e.what();
  }
  EXPECT_THROW(calib::parse_board("9by6", 7), calib::CalibError);
  EXPECT_THROW(calib::parse_board("2x6", 7), calib::CalibError);
  EXPECT_THROW(calib::parse_board("9x6", 0), calib::CalibError);
  EXPECT_FALSE(calib::parse_board("8x6", 7).oriented());
  EXPECT_TRUE(calib::parse_board("9x6", 7).oriented());
}

TEST(CalibYaml, DropsIntoTheCellConfig) {
  const auto cfg = test::sim_cell();
  calib::CalibrationSection s;
  s.intrinsics = Intrinsics{1501.25, 1499.5, 770.125, 510.5};
  s.distortion = Distortion{DistortionModel::brown, -0.049, 0.021, 1e-4, -2e-4, 0.0, 0.0};
  s.laser_plane = LaserPlane::from_coefficients(0.001, -0.9062, 0.4227, -63.4);
  s.tool_T_camera = make_transform(rotation_from_rpy(0.43, 0.001, 1.57), Vec3(-13.4, 0.02, -135.9));
  s.comments = {"written by a test"};
  const std::string yaml = calib::to_yaml(s);
  std::ifstream in(std::string(SEAMTRACK_SOURCE_DIR) + "/config/sim-cell.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  const auto a = text.find("\ncalibration:\n"), b = text.find("\njoint:\n");
  ASSERT_NE(a, std::string::npos);
  ASSERT_NE(b, std::string::npos);
  text = text.substr(0, a + 1) + yaml + text.substr(b);
  const auto r = config::parse_cell_config(text, "merged.yaml");
  ASSERT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors[0].to_string());
  const auto& c = r.config->calibration;
  EXPECT_NEAR(c.intrinsics.fx_px, 1501.25, 1e-6);
  EXPECT_NEAR(c.intrinsics.cy_px, 510.5, 1e-6);
  EXPECT_NEAR(c.distortion.p2, -2e-4, 1e-9);
  EXPECT_NEAR(c.laser_plane.normal.dot(s.laser_plane->normal), 1.0, 1e-12);
  EXPECT_NEAR(c.laser_plane.d_mm, s.laser_plane->d_mm, 1e-5);
  EXPECT_LT((c.tool_T_camera.translation() - s.tool_T_camera->translation()).norm(), 1e-4);
  EXPECT_LT(rotation_angle_between(c.tool_T_camera.linear(), s.tool_T_camera->linear()), 1e-7);
  // And back through our own reader.
  const auto back = calib::parse_calibration_yaml(yaml, "x.yaml");
  ASSERT_TRUE(back.intrinsics && back.distortion && back.laser_plane && back.tool_T_camera);
  EXPECT_NEAR(back.intrinsics->fx_px, 1501.25, 1e-6);
  EXPECT_THROW(calib::parse_calibration_yaml("cell: {name: x}\n", "nocal.yaml"), calib::CalibError);
  EXPECT_THROW(calib::parse_calibration_yaml("calibration:\n  intrinsics: {fx_px: a}\n", "bad.yaml"), calib::CalibError);
  (void)cfg;
}

}  // namespace
}  // namespace seamtrack
