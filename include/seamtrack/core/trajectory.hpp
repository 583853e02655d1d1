#pragma once
// Look-ahead buffer and trajectory: the types shared by the planner's stages.
//
// The chain (one planner thread; every class here is pure: no threads, no clocks, no I/O;
// time is an argument; memory is allocated in constructors only; nothing throws after
// construction):
//
//   SeamPoint (extraction, base frame)
//     -> PautaFilter      outlier rejection, causal, RTTW §5 eq. 17          (pauta.hpp)
//     -> PathBuilder      down-sampling (MULTI eq. 11), local cubic tangent  (posture.hpp)
//                         (eq. 12), torch posture (eq. 13-15), tracking
//                         target Q = P * T(alpha, beta, d) (eq. 16-17)
//     -> LookaheadBuffer  fixed-capacity ring of PathPoint                    (lookahead.hpp)
//     -> VelocityLaw      PBVS twist toward the next target (eq. 18-21)       (velocity_law.hpp)
//
// Frames and units: base frame of the robot, mm, s, rad. A posture frame (path pose P_i,
// target pose Q_i, the tool) has +X forward along the travel, +Z along the torch INTO the
// material, Y = Z x X (the same tool convention as the simulator, docs/simulator.md).
// See docs/trajectory.md for the conventions and the reasons behind them.
#include "seamtrack/core/pose.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <span>

namespace seamtrack {

/// One seam point from one camera frame, in the robot base frame.
struct SeamPoint {
  double t_s = 0;             // capture time of the frame (monotonic clock of the cell)
  Vec3 p_mm = Vec3::Zero();   // the seam (torch aim) point P
  Vec3 side_l = Vec3::Zero(); // direction from P toward the stripe's left feature p_l (any
                              // length); zero = unknown. MULTI eq. 13 n_l
  Vec3 side_r = Vec3::Zero(); // the same toward the right feature p_r; MULTI eq. 13 n_r
  Vec3 camera_mm = Vec3::Zero();  // camera origin O_c when the frame was taken
  bool has_camera = false;        // false: camera_mm is unknown (X falls back to the tangent)
};

/// One point of the path in the look-ahead buffer.
struct PathPoint {
  double s_mm = 0;  // arc length along the path (from the first path point)
  double t_s = 0;   // capture time of the seam point it came from
  Transform path = Transform::Identity();    // P_i: posture frame on the seam (eq. 13-15)
  Transform target = Transform::Identity();  // Q_i = P_i * T(alpha, beta, d) (eq. 16-17)
};

/// Cartesian velocity of the tool centre point, base frame (the HAL's hal::Twist has the
/// same fields). Angular velocity w: dR/dt = [w]x R (base frame, rotation vector per s).
struct Twist {
  Vec3 linear_mm_s = Vec3::Zero();
  Vec3 angular_rad_s = Vec3::Zero();
};

/// Polynomial curve p(u) = sum_k c(k, :) u^k per coordinate, degree 0..3.
struct Poly3d {
  int degree = -1;  // -1: no fit
  Eigen::Matrix<double, 4, 3> c = Eigen::Matrix<double, 4, 3>::Zero();
  Vec3 value(double u) const noexcept;
  Vec3 derivative(double u) const noexcept;
};

/// Least-squares fit of p_j ~ poly(u_j), per coordinate, over the points with use[j] != 0
/// (use may be empty: all points). u should be normalised to about [-1, 1]. The degree is
/// lowered when the points cannot support it (fewer than degree+1 distinct points, or an
/// ill-conditioned system); returns false when not even a constant fits (no point).
/// No allocation; u, p (and use) have the same length.
bool fit_polynomial(std::span<const double> u, std::span<const Vec3> p,
                    std::span<const std::uint8_t> use, int degree, Poly3d& out) noexcept;

}  // namespace seamtrack
