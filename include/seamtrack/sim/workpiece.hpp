#pragma once
// The simulated workpiece: two plates forming a joint (v_groove, fillet, lap, butt) swept
// along a SeamCurve, and its intersection with the laser plane (the stripe's 3D truth).
//
// Cross-section frame at arc length s (SectionFrame):
//   T = tangent(s); N = the surface normal out of the material toward the torch, from the
//   "up" vector (default base +Z) by Gram-Schmidt against T; B = N x T (lateral).
// The joint's profile is a 2D polyline in (y along B, z along N) with the seam curve at
// (0, 0), listed from y < 0 ("left", suffix _l) to y > 0 ("right", suffix _r). A surface's
// outward normal is the segment direction (dy, dz) turned by +90 deg: (-dz, dy).
//
// Pure code: no threads, clocks, I/O. intersect() uses fixed-capacity arrays only.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/core/named_points.hpp"
#include "seamtrack/core/pose.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/sim/seam_curve.hpp"

#include <array>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace seamtrack::sim {

inline constexpr int kMaxProfileVertices = 10;
inline constexpr int kMaxFeatures = 8;
inline constexpr int kMaxStripePoints = 128;
inline constexpr int kMaxMirrors = 4;

using Features2 = NamedPoints<Vec2, kMaxFeatures>;
using Features3 = NamedPoints<Vec3, kMaxFeatures>;

/// Joint geometry. Angles in radians, lengths in mm.
struct JointSpec {
  config::JointType type = config::JointType::v_groove;
  /// v_groove: included angle of the V (default 60 deg); fillet: angle between the two
  /// plates (default 90 deg). Ignored for lap and butt.
  double groove_angle_rad = 1.0471975511965976;
  double root_gap_mm = 0;     // v_groove, butt
  double thickness_mm = 10;   // v_groove, butt; lap: the upper sheet
  /// v_groove: hi-lo misalignment, the +B plate (the simulator's "_r" side) this much higher
  /// along N than the -B plate; each plate is moved by half of it, so the seam point (the
  /// midpoint of the bevels' top edges) stays on the seam curve. |hi_lo_mm| < thickness_mm.
  double hi_lo_mm = 0;
  double plate_half_width_mm = 40;   // W: the profile spans |y| <= W (fillet: W along each plate)
  double feature_distance_mm = 5;    // p1, p2: 3D distance from their reference (MULTI 3.1.1)
  double stripe_step_mm = 2;         // stripe points between vertices at most this far apart

  /// From the cell config (groove angle 0 = the joint type's default).
  static JointSpec from_config(const config::JointConfig& j);
  /// "" when usable, else what is wrong.
  std::string validate() const;
};

/// Cross-section frame at one arc length.
struct SectionFrame {
  Vec3 origin = Vec3::Zero();  // the seam curve point
  Vec3 t = Vec3::UnitX();      // tangent
  Vec3 n = Vec3::UnitZ();      // surface normal toward the torch
  Vec3 b = Vec3::UnitY();      // lateral, n x t
  Vec3 to_base(const Vec2& yz) const { return origin + yz.x() * b + yz.y() * n; }
  /// (y, z) of a base point, dropping its component along t.
  Vec2 to_section(const Vec3& p) const {
    const Vec3 d = p - origin;
    return Vec2(d.dot(b), d.dot(n));
  }
};

enum class StripeStatus {
  ok,               // the laser plane crosses the seam within [0, length]
  before_start,     // it crosses the seam's continuation before s = 0
  after_end,        // ... after s = length
  no_intersection,  // it does not cross the seam (line) at all
};
const char* to_string(StripeStatus s);

/// One point of the 3D stripe polyline: on the laser plane and on the workpiece surface.
struct StripePoint {
  Vec3 p_base = Vec3::Zero();
  Vec2 yz = Vec2::Zero();  // profile coordinates
  double s_mm = 0;         // arc length of the cross-section that holds it
  int segment = 0;         // profile segment [segment, segment + 1] it lies on
  bool vertex = false;     // a profile vertex (else a subdivision or clip point)
  bool run_start = false;  // not connected to the previous point (first point, after a gap)
};

/// For the reflection effect: the stripe on profile segment `source` seen mirrored in
/// profile segment `mirror`.
struct MirrorPair {
  int source = 0;
  int mirror = 0;
};

/// The laser plane meeting the workpiece: the 3D stripe and its truth.
struct Stripe {
  StripeStatus status = StripeStatus::no_intersection;
  std::array<StripePoint, kMaxStripePoints> points{};
  int count = 0;
  Vec3 seam_base_mm = Vec3::Zero();  // where the plane meets the seam (curve continued
                                     // along its end tangents when status is not ok)
  double seam_s_mm = 0;              // its arc length (outside [0, length] when not ok)
  Features3 features;                // named feature points, base frame (status ok only,
                                     // and only those that exist on the plates)
  SectionFrame frame;                // cross-section frame at the seam point (s clamped)
  std::array<Vec2, kMaxProfileVertices> profile{};
  int profile_count = 0;
  std::array<MirrorPair, kMaxMirrors> mirrors{};
  int mirror_count = 0;
  config::JointType joint = config::JointType::v_groove;
  LaserPlane plane_base{};

  bool ok() const { return status == StripeStatus::ok; }
  std::span<const StripePoint> span() const {
    return {points.data(), static_cast<std::size_t>(count)};
  }
  std::span<const Vec2> profile_span() const {
    return {profile.data(), static_cast<std::size_t>(profile_count)};
  }
};

struct WorkpieceResult;

class Workpiece {
 public:
  /// Throws std::invalid_argument with create()'s message on bad input.
  Workpiece(SeamCurve curve, const JointSpec& joint, const Vec3& up = Vec3::UnitZ());
  /// Never throws for bad input: a bad joint, a zero up vector, a seam (nearly) parallel
  /// to the up vector anywhere.
  static WorkpieceResult create(SeamCurve curve, const JointSpec& joint,
                                const Vec3& up = Vec3::UnitZ());

  const SeamCurve& curve() const { return curve_; }
  const JointSpec& joint() const { return joint_; }
  const Vec3& up() const { return up_; }
  /// The cross-section polyline (y, z), left to right.
  std::span<const Vec2> profile() const {
    return {profile_.data(), static_cast<std::size_t>(profile_count_)};
  }
  /// Named points of the cross-section in (y, z) (p1/p2 at feature_distance_mm measured
  /// in the cross-section; intersect() measures it in 3D on the stripe).
  const Features2& profile_features() const { return profile_features_; }

  /// Frame at s (clamped to [0, length]; the origin is the continued curve outside).
  SectionFrame frame(double s_mm) const;
  /// C(s) + y B(s) + z N(s) (curve continued along the end tangents outside [0, length]).
  Vec3 surface_point(double s_mm, const Vec2& yz) const;
  /// Arc length s where the profile point yz of the cross-section lies on the plane,
  /// searched near s_hint (may lie outside [0, length]); nullopt when there is none.
  std::optional<double> solve_on_plane(const LaserPlane& plane_base, const Vec2& yz,
                                       double s_hint) const;

  /// The stripe where the laser plane (base frame) meets the workpiece; the plates exist
  /// for s in [0, length] only, the stripe is clipped there (it shortens or vanishes near
  /// the ends). Returns out.status; never throws, never allocates.
  StripeStatus intersect(const LaserPlane& plane_base, double s_hint, Stripe& out) const;

  /// base_T_tool of a torch standing on the seam at s: origin C(s), X = T, Z = -N.
  Transform tool_pose_on_seam(double s_mm) const;

 private:
  Workpiece(SeamCurve curve, const JointSpec& joint, const Vec3& up, std::string& error);
  std::string build();
  // One distance feature: the point on the stripe at feature_distance_mm (3D) from `ref`,
  // walking the profile from vertex `from` in direction dir (-1 or +1).
  struct DistanceFeature {
    std::string_view name;
    int ref_vertex = -1;  // -1: the seam point
    int from = 0;
    int dir = 1;
  };
  struct NamedVertex {
    std::string_view name;
    int vertex = 0;
  };

  SeamCurve curve_;
  JointSpec joint_{};
  Vec3 up_ = Vec3::UnitZ();
  std::array<Vec2, kMaxProfileVertices> profile_{};
  int profile_count_ = 0;
  Features2 profile_features_;
  std::array<NamedVertex, kMaxFeatures> named_vertices_{};
  int named_vertex_count_ = 0;
  std::array<DistanceFeature, 2> distance_features_{};
  int distance_feature_count_ = 0;
  std::string_view seam_name_;
  std::array<MirrorPair, kMaxMirrors> mirrors_{};
  int mirror_count_ = 0;
};

struct WorkpieceResult {
  std::optional<Workpiece> workpiece;
  std::string error;  // empty when workpiece is set
  bool ok() const { return workpiece.has_value(); }
};

}  // namespace seamtrack::sim
