// A seam taught in the base frame (seamtrackd --weld, issue 21): the file's fields, the end
// from length_mm, the start posture, and every mistake named at once. The job of one weld
// made of it (runtime::single_seam_job), and the simulated cell's seam the daemon runs that
// way when it is given no job (hal::Backends::seam).
#include "seamtrack/hal/factory.hpp"
#include "seamtrack/job/taught_weld.hpp"
#include "seamtrack/runtime/daemon.hpp"
#include "seamtrack/runtime/lockstep_clock.hpp"
#include "test_support.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <string>

using namespace seamtrack;

namespace {

std::string errors_of(const job::TaughtWeldLoad& l) {
  std::string s;
  for (const auto& e : l.errors) s += e.to_string() + "\n";
  return s;
}

}  // namespace

TEST(TaughtWeld, AFileGivesTheSeamItsEndAndItsStartPosture) {
  const job::TaughtWeldLoad l = job::parse_taught_weld(
      "name: root pass\njoint: v_groove\nstart_mm: [400, -120, 200]\ndirection: [0, 3, 0]\n"
      "normal: [0, 0.5, 2]\nlength_mm: 90\n",
      "seam.yaml");
  ASSERT_TRUE(l.ok()) << errors_of(l);
  const job::TaughtWeld& w = *l.weld;
  EXPECT_EQ(w.name, "root pass");
  ASSERT_TRUE(w.joint.has_value());
  EXPECT_EQ(*w.joint, config::JointType::v_groove);
  EXPECT_TRUE(w.direction.isApprox(Vec3(0, 1, 0)));
  EXPECT_TRUE(w.normal.isApprox(Vec3(0, 0, 1)));  // made square to the direction
  ASSERT_TRUE(w.end_mm.has_value());
  EXPECT_TRUE(w.end_mm->isApprox(Vec3(400, -30, 200)));
  EXPECT_TRUE(w.search);
  EXPECT_DOUBLE_EQ(w.clearance_mm, 30);
  const Mat3 r = w.start_posture();
  EXPECT_TRUE((r.transpose() * r).isIdentity(1e-12));
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
  EXPECT_TRUE(r.col(0).isApprox(Vec3(0, 1, 0)));
  EXPECT_TRUE(r.col(2).isApprox(Vec3(0, 0, -1)));  // into the joint
}

TEST(TaughtWeld, WithoutAnEndTheSeamRunsToThePlatesEnd) {
  const job::TaughtWeldLoad l =
      job::parse_taught_weld("start_mm: [0, 0, 0]\ndirection: [1, 0, 0]\nsearch: false\n", "seam.yaml");
  ASSERT_TRUE(l.ok()) << errors_of(l);
  EXPECT_FALSE(l.weld->end_mm.has_value());
  EXPECT_FALSE(l.weld->joint.has_value());
  EXPECT_FALSE(l.weld->search);
  EXPECT_TRUE(l.weld->normal.isApprox(Vec3(0, 0, 1)));
}

TEST(TaughtWeld, EveryMistakeIsNamedAtOnce) {
  const job::TaughtWeldLoad l = job::parse_taught_weld(
      "start_mm: [0, 0, 0]\ndirection: [0, 0, 0]\nend_mm: [10, 0, 0]\nlength_mm: 10\ncolour: red\n", "bad.yaml");
  EXPECT_FALSE(l.ok());
  const std::string e = errors_of(l);
  EXPECT_THAT(e, ::testing::HasSubstr("bad.yaml:2: direction: [0, 0, 0] is not a direction"));
  EXPECT_THAT(e, ::testing::HasSubstr("bad.yaml:4: length_mm: is given with end_mm"));
  EXPECT_THAT(e, ::testing::HasSubstr("colour"));
  // A normal along the seam, an end behind the start.
  const job::TaughtWeldLoad b = job::parse_taught_weld(
      "start_mm: [0, 0, 0]\ndirection: [1, 0, 0]\nnormal: [2, 0, 0]\nend_mm: [-5, 0, 0]\n", "b.yaml");
  const std::string eb = errors_of(b);
  EXPECT_THAT(eb, ::testing::HasSubstr("b.yaml:3: normal: [2, 0, 0] is not a direction square to the seam's"));
  EXPECT_THAT(eb, ::testing::HasSubstr("b.yaml:4: end_mm: [-5, 0, 0] is not ahead of start_mm"));
  // Missing keys.
  const job::TaughtWeldLoad m = job::parse_taught_weld("name: x\n", "m.yaml");
  const std::string em = errors_of(m);
  EXPECT_THAT(em, ::testing::HasSubstr("start_mm"));
  EXPECT_THAT(em, ::testing::HasSubstr("direction"));
  // An unreadable file.
  const job::TaughtWeldLoad u = job::load_taught_weld("/nonexistent/seam.yaml");
  EXPECT_TRUE(u.unreadable);
  EXPECT_FALSE(u.ok());
}

TEST(SingleSeamJob, IsOneWeldWithTheSeamsStartDirectionAndEnd) {
  runtime::SingleSeam ss;
  ss.name = "root pass";
  ss.start_mm = Vec3(400, -120, 200);
  ss.frame.col(0) = Vec3(0, 1, 0);
  ss.frame.col(1) = Vec3(1, 0, 0);
  ss.frame.col(2) = Vec3(0, 0, -1);
  ss.end_mm = Vec3(400, -30, 200);
  ss.search = false;
  ss.clearance_mm = 45;
  const runtime::DaemonJob j = runtime::single_seam_job(ss, config::JointType::v_groove);
  EXPECT_EQ(j.name, "root pass");
  ASSERT_EQ(j.welds.size(), 1u);
  const runtime::JobWeldPlan& w = j.welds.front();
  EXPECT_EQ(w.name, "root pass");
  EXPECT_EQ(w.joint, config::JointType::v_groove);
  EXPECT_TRUE(w.planned_start_mm.isApprox(ss.start_mm));
  ASSERT_TRUE(w.planned_end_mm.has_value());
  EXPECT_TRUE(w.planned_end_mm->isApprox(Vec3(400, -30, 200)));
  EXPECT_TRUE(w.scan_direction.isApprox(Vec3(0, 1, 0)));
  EXPECT_TRUE(w.start_posture.isApprox(ss.frame));
  EXPECT_FALSE(j.runner.search);
  // The moves lift out of the joint (the frame's -Z), above the start.
  EXPECT_TRUE(j.runner.transit.up.isApprox(Vec3(0, 0, 1)));
  EXPECT_TRUE(j.runner.transit.plane_point_mm.isApprox(ss.start_mm));
  EXPECT_DOUBLE_EQ(j.runner.transit.clearance_mm, 45);
}

TEST(SingleSeamJob, TheSimulatedCellKnowsItsSeamRealDevicesDoNot) {
  // The simulated cell: the scenario's true start moved by robot.start_offset_mm (the
  // teaching error), the seam's frame there.
  const std::string path = ::testing::TempDir() + "/known-seam.yaml";
  {
    std::ofstream f(path);
    f << "seed: 1\nduration_s: 10\nworkpiece:\n  joint: v_groove\n  groove_angle_deg: 60\n  root_gap_mm: 0.5\n"
         "  thickness_mm: 5\n  seam:\n    points_mm: [[400, -120, 200], [400, 130, 200]]\n"
         "robot:\n  start_offset_mm: [0, 2, 1]\nfaults: []\n";
  }
  config::CellConfig cell = test::sim_cell();
  cell.joint.type = config::JointType::v_groove;
  if (!cell.camera.sim) cell.camera.sim = config::SimCameraConfig{};
  cell.camera.sim->scenario = path;
  runtime::LockstepClock clock(0);
  std::string err;
  const hal::Backends b = hal::create_backends(cell, clock, err);
  ASSERT_TRUE(b) << err;
  ASSERT_TRUE(b.seam.known);
  EXPECT_TRUE(b.seam.start_mm.isApprox(Vec3(400, -118, 201), 1e-9)) << b.seam.start_mm.transpose();
  EXPECT_TRUE(b.seam.frame.col(0).isApprox(Vec3(0, 1, 0), 1e-9)) << b.seam.frame;   // along the seam
  EXPECT_TRUE(b.seam.frame.col(2).isApprox(Vec3(0, 0, -1), 1e-9)) << b.seam.frame;  // into the work
  EXPECT_NEAR(b.seam.frame.determinant(), 1.0, 1e-9);
  // Real devices: nothing known, the seam is taught or localised.
  EXPECT_FALSE(hal::Backends{}.seam.known);
}
