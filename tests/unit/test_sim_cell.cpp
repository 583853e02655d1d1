// The simulated cell as a HAL backend: camera timing, faults, ground truth, and the
// consistency of the rendered truth with the cell's own sensor model.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>

using namespace seamtrack;
using namespace seamtrack::sim;

namespace {

using seamtrack::test::sim_cell;

Scenario straight(config::JointType joint) {
  Scenario s;
  s.seed = 3;
  s.workpiece.joint = joint;
  s.workpiece.groove_angle_rad = joint == config::JointType::fillet ? M_PI / 2 : M_PI / 3;
  s.workpiece.root_gap_mm = 0.5;
  s.workpiece.thickness_mm = 5;
  s.workpiece.seam_points_mm = {Vec3(400, -120, 200), Vec3(400, 130, 200)};
  s.robot.start_s_mm = 0;  // the torch on the seam's start: the camera sees the seam at once
  s.imaging.pixel_noise = 0;
  s.imaging.speckle = 0;
  return s;
}

struct Rig {
  config::CellConfig cfg = sim_cell();
  hal::ManualClock clock{0};
  std::unique_ptr<SimCell> cell;
  hal::Image8 img;
  explicit Rig(const Scenario& sc) {
    std::string err;
    cell = SimCell::create(cfg, sc, clock, err);
    EXPECT_TRUE(cell) << err;
    img.allocate(cfg.camera.width_px, cfg.camera.height_px);
  }
  hal::Camera& cam() { return cell->camera(); }
  void open_and_start() {
    ASSERT_TRUE(cam().open(hal::CameraSettings{0, 0, cfg.camera.width_px, cfg.camera.height_px, 0, 0,
                                               cfg.camera.frame_rate_hz, false}));
    ASSERT_TRUE(cam().start());
  }
};

}  // namespace

TEST(SimCell, RenderedSeamTriangulatesBackThroughTheCellCalibration) {
  // The renderer and the pipeline's sensor model must agree: the true seam pixel of a frame,
  // triangulated with the cell's calibration and the tool pose, gives the true 3D seam point.
  for (auto joint : {config::JointType::v_groove, config::JointType::fillet, config::JointType::lap,
                     config::JointType::butt}) {
    Rig rig(straight(joint));
    const SensorModel sensor = rig.cfg.calibration.sensor_model();
    for (double s : {0.0, 40.0, 120.0}) {
      const Transform pose = rig.cell->tool_pose_on_seam(s);
      FrameTruth t;
      rig.cell->render_at(pose, 0, s + 50, rig.img, t);
      ASSERT_TRUE(t.visible) << config::to_string(joint) << " s=" << s;
      EXPECT_NEAR(t.s_mm, s + 50, 1e-3) << "the laser line is not 50 mm ahead of the torch";
      EXPECT_NEAR(t.seam_px.x(), 768, 2.0) << "seam not in the middle of the image";
      const Triangulated back = sensor.pixel_to_base(t.seam_px, pose);
      ASSERT_TRUE(back.ok());
      EXPECT_LT((back.p - t.seam_base_mm).norm(), 1e-6) << config::to_string(joint);
    }
  }
}

TEST(SimCell, CameraDeliversFramesAtItsRateWithIncreasingTimestamps) {
  Rig rig(straight(config::JointType::v_groove));
  hal::FrameMeta m;
  EXPECT_EQ(rig.cam().grab(1.0, rig.img, m), hal::CameraStatus::not_streaming);
  rig.open_and_start();
  const double period = 1.0 / rig.cfg.camera.frame_rate_hz;
  double last_t = -1;
  for (std::uint64_t k = 0; k < 10; ++k) {
    ASSERT_EQ(rig.cam().grab(rig.clock.now_s() + 0.2, rig.img, m), hal::CameraStatus::ok) << rig.cam().last_error();
    EXPECT_EQ(m.sequence, k);
    EXPECT_NEAR(m.t_s, static_cast<double>(k) * period, 1e-12);
    EXPECT_GT(m.t_s, last_t);
    EXPECT_NEAR(rig.clock.now_s(), m.t_s, 1e-12) << "lockstep clock not advanced to the frame";
    last_t = m.t_s;
    FrameTruth t;
    ASSERT_TRUE(rig.cell->truth_of(m.sequence, t));
    EXPECT_TRUE(t.visible);
  }
  // A deadline before the next frame: timeout, and the clock stops at the deadline.
  const double deadline = rig.clock.now_s() + period / 2;
  EXPECT_EQ(rig.cam().grab(deadline, rig.img, m), hal::CameraStatus::timeout);
  EXPECT_NEAR(rig.clock.now_s(), deadline, 1e-12);
}

// Glare and spatter come from the arc: before ignition the camera sees the laser alone
// (imaging.arc_light: with_arc, the default), while the arc burns both are there; with
// arc_light: always they are there in every frame.
TEST(SimCell, ArcLightOnlyWhileTheArcBurns) {
  for (const ArcLight light : {ArcLight::with_arc, ArcLight::always}) {
    SCOPED_TRACE(to_string(light));
    Scenario sc = straight(config::JointType::v_groove);
    sc.imaging.spatter = 0.8;
    sc.imaging.arc_glare = 0.5;
    sc.imaging.arc_light = light;
    Rig rig(sc);
    ASSERT_TRUE(rig.cell->welder().connect());
    rig.open_and_start();
    auto grab = [&]() {
      hal::FrameMeta m;
      EXPECT_EQ(rig.cam().grab(rig.clock.now_s() + 0.2, rig.img, m), hal::CameraStatus::ok) << rig.cam().last_error();
      FrameTruth t;
      EXPECT_TRUE(rig.cell->truth_of(m.sequence, t));
      return t;
    };
    for (int k = 0; k < 3; ++k) {
      const FrameTruth t = grab();
      EXPECT_EQ(t.effects.arc_glare, light == ArcLight::always) << "arc off, frame " << k;
      EXPECT_EQ(t.effects.spatter_blobs + t.effects.spatter_streaks > 0, light == ArcLight::always);
    }
    ASSERT_EQ(rig.cell->welder().arc_on(rig.clock.now_s()), hal::WelderCommandStatus::ok);
    for (int k = 0; k < 3; ++k) (void)grab();  // frames within the arc-on delay (50 ms)
    for (int k = 0; k < 3; ++k) {
      const FrameTruth t = grab();
      EXPECT_TRUE(t.effects.arc_glare) << "arc on, frame " << k;
      EXPECT_GT(t.effects.spatter_blobs + t.effects.spatter_streaks, 0);
    }
  }
}

TEST(SimCell, CameraCropsToTheRoi) {
  Rig rig(straight(config::JointType::v_groove));
  hal::Image8 full(rig.cfg.camera.width_px, rig.cfg.camera.height_px);
  FrameTruth t;
  rig.cell->render_at(rig.cell->start_pose(), 0, 50, full, t);
  ASSERT_TRUE(rig.cam().open(hal::CameraSettings{100, 400, 1200, 300, 0, 0, 30, false}));
  ASSERT_TRUE(rig.cam().start());
  hal::Image8 roi(1200, 300);
  hal::FrameMeta m;
  ASSERT_EQ(rig.cam().grab(1.0, roi, m), hal::CameraStatus::ok);
  for (int y = 0; y < 300; y += 37) {
    EXPECT_EQ(std::memcmp(roi.row(y), full.row(y + 400) + 100, 1200), 0) << "row " << y;
  }
  hal::Image8 wrong(64, 64);
  EXPECT_EQ(rig.cam().grab(2.0, wrong, m), hal::CameraStatus::error);
  EXPECT_FALSE(rig.cam().open(hal::CameraSettings{1000, 0, 1000, 100, 0, 0, 30, false})) << "ROI beyond the sensor";
}

TEST(SimCell, CameraStallStopsFramesAndTheSequenceShowsTheGap) {
  Scenario sc = straight(config::JointType::v_groove);
  sc.faults = {Fault{FaultType::camera_stall, 0.5, 0.5, 0}};
  Rig rig(sc);
  rig.open_and_start();
  hal::FrameMeta m;
  double last_ok = 0;
  std::uint64_t last_seq = 0;
  hal::CameraStatus st;
  while ((st = rig.cam().grab(rig.clock.now_s() + 0.1, rig.img, m)) == hal::CameraStatus::ok) {
    last_ok = m.t_s;
    last_seq = m.sequence;
  }
  EXPECT_EQ(st, hal::CameraStatus::timeout);
  EXPECT_LT(last_ok, 0.5);
  EXPECT_GT(last_ok, 0.45);
  // During the stall: timeouts until it ends at 1.0 s.
  int timeouts = 1;
  while (rig.cam().grab(rig.clock.now_s() + 0.1, rig.img, m) == hal::CameraStatus::timeout) ++timeouts;
  EXPECT_GE(timeouts, 4);
  EXPECT_GE(m.t_s, 1.0);
  EXPECT_GT(m.sequence, last_seq + 10) << "frames lost in the stall should leave a gap";
}

TEST(SimCell, CameraDisconnectFiresAtItsTime) {
  Scenario sc = straight(config::JointType::v_groove);
  sc.faults = {Fault{FaultType::camera_disconnect, 0.3, 0, 0}};
  Rig rig(sc);
  rig.open_and_start();
  hal::FrameMeta m;
  hal::CameraStatus st = hal::CameraStatus::ok;
  while ((st = rig.cam().grab(rig.clock.now_s() + 0.1, rig.img, m)) == hal::CameraStatus::ok) {
    EXPECT_LT(m.t_s, 0.3);
  }
  EXPECT_EQ(st, hal::CameraStatus::disconnected);
  EXPECT_GE(rig.clock.now_s(), 0.3 - 1e-9);
  EXPECT_LT(rig.clock.now_s(), 0.3 + 1.0 / 30 + 1e-9);
  EXPECT_NE(std::string(rig.cam().last_error()).find("disconnect"), std::string::npos);
}

TEST(SimCell, SameSeedSameFramesThroughTheCamera) {
  Scenario sc = straight(config::JointType::v_groove);
  sc.imaging.spatter = 0.5;
  sc.imaging.pixel_noise = 3;
  sc.imaging.corrupt_frame_ratio = 0.2;
  Rig a(sc), b(sc);
  sc.seed = 4;
  Rig c(sc);
  a.open_and_start();
  b.open_and_start();
  c.open_and_start();
  hal::FrameMeta m;
  bool any_difference = false;
  for (int k = 0; k < 5; ++k) {
    ASSERT_EQ(a.cam().grab(10, a.img, m), hal::CameraStatus::ok);
    ASSERT_EQ(b.cam().grab(10, b.img, m), hal::CameraStatus::ok);
    ASSERT_EQ(c.cam().grab(10, c.img, m), hal::CameraStatus::ok);
    EXPECT_EQ(std::memcmp(a.img.data(), b.img.data(), a.img.size_bytes()), 0) << "frame " << k;
    any_difference = any_difference || std::memcmp(a.img.data(), c.img.data(), a.img.size_bytes()) != 0;
  }
  EXPECT_TRUE(any_difference) << "a different seed gave the same frames";
}

TEST(SimCell, CameraRidesOnTheRobot) {
  // Moving the robot sideways moves the seam in the image the other way.
  Rig rig(straight(config::JointType::v_groove));
  rig.open_and_start();
  ASSERT_TRUE(rig.cell->robot().connect());
  hal::FrameMeta m;
  ASSERT_EQ(rig.cam().grab(1, rig.img, m), hal::CameraStatus::ok);
  FrameTruth t0;
  ASSERT_TRUE(rig.cell->truth_of(m.sequence, t0));
  hal::Twist sideways;
  sideways.linear_mm_s = Vec3(10, 0, 0);  // base +X is across this seam
  for (double t = rig.clock.now_s(); t < 1.0; t += 0.004) {
    rig.clock.advance_to(t);
    ASSERT_EQ(rig.cell->robot().send_twist(sideways, t), hal::CommandStatus::ok);
  }
  ASSERT_EQ(rig.cam().grab(2, rig.img, m), hal::CameraStatus::ok);
  FrameTruth t1;
  ASSERT_TRUE(rig.cell->truth_of(m.sequence, t1));
  const double moved_mm = rig.cell->robot().true_pose_now().translation().x() - rig.cell->start_pose().translation().x();
  EXPECT_GT(moved_mm, 5);
  EXPECT_GT(std::abs(t1.seam_px.x() - t0.seam_px.x()), moved_mm * 8) << "seam did not move in the image";
}

// A multi-weld workpiece: three fillet seams in one cell (a panel's welds). The camera shows
// the seam nearest its laser line, and the truth says which; the torch starts on the first.
TEST(SimCell, SeveralWorkpiecesTheCameraSeesTheNearestSeam) {
  Scenario sc = straight(config::JointType::fillet);
  WorkpieceSpec second = sc.workpiece;
  second.seam_points_mm = {Vec3(600, -120, 200), Vec3(600, 130, 200)};  // 200 mm away, parallel
  WorkpieceSpec third = sc.workpiece;
  third.seam_points_mm = {Vec3(450, 300, 200), Vec3(700, 300, 200)};    // across the others
  sc.more_workpieces = {second, third};
  Rig rig(sc);
  ASSERT_TRUE(rig.cell);
  ASSERT_EQ(rig.cell->workpiece_count(), 3u);
  EXPECT_LT((rig.cell->start_pose().translation() - rig.cell->workpiece().curve().point(0)).norm(), 20.0);
  const SensorModel sensor = rig.cfg.calibration.sensor_model();
  // Visit them out of order, each with a stale hint from the one before.
  for (std::size_t k : {1u, 0u, 2u, 1u}) {
    const Workpiece& wp = rig.cell->workpiece(k);
    const Transform pose = wp.tool_pose_on_seam(60);
    FrameTruth t;
    rig.cell->render_at(pose, 0, 5.0, rig.img, t);
    EXPECT_EQ(t.workpiece, static_cast<int>(k));
    ASSERT_TRUE(t.visible) << k;
    EXPECT_NEAR(t.s_mm, 110, 1e-3) << k;  // the laser line 50 mm ahead, on this seam
    const Triangulated back = sensor.pixel_to_base(t.seam_px, pose);
    ASSERT_TRUE(back.ok());
    EXPECT_LT((back.p - wp.curve().point(110)).norm(), 1e-3) << k;
  }
  // A bad extra workpiece is named.
  sc.more_workpieces[1].seam_points_mm = {Vec3(450, 300, 200)};
  hal::ManualClock clock{0};
  std::string err;
  EXPECT_EQ(SimCell::create(rig.cfg, sc, clock, err), nullptr);
  EXPECT_NE(err.find("more_workpieces[1].seam.points_mm"), std::string::npos) << err;
}
