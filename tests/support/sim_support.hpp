#pragma once
// Simulator fixtures shared by the simulator's tests.
#include "seamtrack/sim/scenario.hpp"
#include "seamtrack/sim/workpiece.hpp"

#include <utility>
#include <vector>

#include <numbers>

namespace seamtrack::test {

/// A typical joint of each type (the simulator tests' reference workpieces): 60 deg V-groove
/// with a 2 mm gap in 10 mm plate, 90 deg fillet, 3 mm lap, 2 mm butt gap in 8 mm plate.
inline sim::JointSpec reference_joint(config::JointType t) {
  constexpr double kDegree = std::numbers::pi / 180.0;
  sim::JointSpec j;
  j.type = t;
  switch (t) {
    case config::JointType::v_groove:
      j.groove_angle_rad = 60 * kDegree;
      j.root_gap_mm = 2;
      j.thickness_mm = 10;
      break;
    case config::JointType::fillet:
      j.groove_angle_rad = 90 * kDegree;
      break;
    case config::JointType::lap:
      j.thickness_mm = 3;
      break;
    case config::JointType::butt:
      j.root_gap_mm = 2;
      j.thickness_mm = 8;
      break;
  }
  return j;
}

/// A 90 deg fillet workpiece along the points (base frame, up +Z): a weld of a job.
inline sim::WorkpieceSpec fillet_spec(std::vector<Vec3> pts) {
  sim::WorkpieceSpec w;
  w.joint = config::JointType::fillet;
  w.groove_angle_rad = std::numbers::pi / 2;
  w.seam_points_mm = std::move(pts);
  return w;
}

/// The simulator's workpiece of a spec (its seam curve and tool poses: the truth).
inline sim::Workpiece workpiece_of(const sim::WorkpieceSpec& truth) {
  sim::JointSpec j;
  j.type = truth.joint;
  j.groove_angle_rad = truth.groove_angle_rad;
  return sim::Workpiece(sim::SeamCurve(truth.seam_points_mm), j, truth.up);
}

}  // namespace seamtrack::test
