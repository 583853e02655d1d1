#pragma once
// From filtered seam points to path points: down-sampling (MULTI eq. 11), the local cubic
// fit for the tangent (eq. 12), the torch posture (eq. 13-15, Fig. 6-7) and the tracking
// target of the dual sequence (eq. 16-17, Fig. 8). PathBuilder chains them.
//
// Posture frame (P_i, and the tool): +X forward, +Z along the torch INTO the material,
// Y = Z x X, right-handed and orthonormal. docs/trajectory.md has the conventions.
// No allocation after construction, no exceptions after construction.
#include "seamtrack/core/trajectory.hpp"

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

namespace seamtrack {

// ---- down-sampling by distance (MULTI eq. 11) ----

class DownSampler {
 public:
  explicit DownSampler(double d_thres_mm = 1.0) noexcept : d_(d_thres_mm) {}
  /// True (and remembered as the last kept point) when p is >= d_thres from the last kept
  /// point, or is the first point; false otherwise (and for a non-finite p).
  bool accept(const Vec3& p) noexcept;
  void reset() noexcept { have_ = false; }
  double threshold_mm() const noexcept { return d_; }

 private:
  double d_;
  Vec3 last_ = Vec3::Zero();
  bool have_ = false;
};

// ---- local cubic fit (MULTI eq. 12, parametrised by arc length) ----

struct CurveFit {
  bool ok = false;
  Vec3 position = Vec3::Zero();  // fitted position at the point
  Vec3 tangent = Vec3::UnitX();  // unit, toward increasing index
  int degree = -1;               // 3 with >= 5 points
};

/// Fits x(s), y(s), z(s) with cubics (or `degree` 1..3; lower with fewer than 5 points) in
/// the chord-length arc parameter s of the points, and evaluates at pts[at]. Works for any
/// seam direction (the paper's y(x), z(x) fails for seams along Y or Z). pts: 2..64
/// consecutive points in travel order, spaced apart (down-sampled).
CurveFit fit_local_cubic(std::span<const Vec3> pts, int at, int degree = 3) noexcept;

// ---- torch posture (MULTI eq. 13-15) ----

struct PostureInput {
  Vec3 point_mm = Vec3::Zero();   // P_i
  Vec3 tangent = Vec3::UnitX();   // tau_i, forward (any length > 0)
  Vec3 side_l = Vec3::Zero();     // n_l: from P_i toward p_l (any length; zero = unknown)
  Vec3 side_r = Vec3::Zero();     // n_r: from P_i toward p_r
  Vec3 next_mm = Vec3::Zero();    // P_(i+1)
  bool has_next = false;
  Vec3 camera_mm = Vec3::Zero();  // O_c, the camera origin that saw P_(i+1)
  bool has_camera = false;
  Vec3 z_hint{0, 0, -1};          // a direction into the material (e.g. the previous Z):
                                  // Z when the sides are unknown; Z's sign without a camera
};

enum class ZSource : std::uint8_t {
  bisector,       // -(n_l + n_r) projected on the normal plane (eq. 13)
  stripe_normal,  // sides nearly opposite (flat): normal of the stripe line, sign from the
                  // camera's line of sight or the hint
  hint,           // no usable sides: z_hint projected on the normal plane
  none,           // nothing usable: r is the identity, ok() false
};
enum class XSource : std::uint8_t {
  toward_m,  // toward M_i (eq. 15, Fig. 7)
  tangent,   // M_i degenerate or unknown: the tangent projected on the plane normal to Z
};
const char* to_string(ZSource s);
const char* to_string(XSource s);

struct Posture {
  Mat3 r = Mat3::Identity();  // columns X_p, Y_p, Z_p in the base frame
  ZSource z_source = ZSource::none;
  XSource x_source = XSource::tangent;
  bool ok() const noexcept { return z_source != ZSource::none; }
};

/// Z_p = the bisector of the stripe sides projected on the plane normal to tau, pointing
/// into the material (its sign: toward the camera's line of sight P_i - O_c when the camera
/// is known, else opposite to the bisector n_l + n_r, i.e. a concave joint); X_p = unit
/// (M_i - P_i), M_i = the ray O_c -> P_(i+1) met with the plane through P_i normal to Z_p,
/// or the tangent projected on that plane when M_i is degenerate (no camera or next point,
/// ray parallel to the plane, M_i behind the camera, or more than 60 deg off the tangent);
/// Y_p = Z_p x X_p.
Posture torch_posture(const PostureInput& in) noexcept;

// ---- dual sequence: tracking target (MULTI eq. 16-17) ----

/// Travel angle alpha, work angle beta, pitch d (MULTI §3.1.4).
struct TorchAngles {
  double travel_rad = 0;  // alpha: about the path Y; > 0 = push (forehand), < 0 = drag
  double work_rad = 0;    // beta: about the path X (travel axis)
  double pitch_mm = 0;    // d: the tool point stands d mm back along the torch axis (-Z')
};

/// The fixed offset T of eq. 16: R = R_X(beta) * R_Y(alpha), t = -d * R * e_z, so the tilted
/// torch axis Z' = R e_z = (sin a, -sin b cos a, cos b cos a) in the path frame: travel angle
/// (Z' against the plane normal to X) = alpha and work angle (Z' projected on the YZ plane,
/// against Z) = beta exactly, and the torch axis passes through the seam point.
Transform tracking_offset(const TorchAngles& a) noexcept;
/// Q_i = P_i * T(alpha, beta, d).
Transform tracking_target(const Transform& path_pose, const TorchAngles& a) noexcept;

// ---- the chain: down-sample, fit, posture, target ----

struct PathBuilderConfig {
  double downsample_mm = 1.0;  // d_thres (MULTI eq. 11), > 0
  int fit_neighbours = 5;      // m: fits over 2m+1 points (the point and m on each side), 2..31
  int fit_degree = 3;          // MULTI eq. 12: cubic; 2 halves the tangent noise (docs)
  bool average_dropped = true; // a kept point is the mean of the points since the last one
                               // (the down-sampler's decision itself is eq. 11 exactly)
  int forward_points = 1;      // X toward M_i through P_(i+k): k = 1 is eq. 15; up to m
                               // turns X further into a curve (docs/trajectory.md)
  bool smooth_position = true; // P_i = the fitted position (false: the measured point)
  bool average_sides = true;   // n_l, n_r averaged (unit vectors) over the fit window
  TorchAngles torch{};
  /// Posture change at x_m (MULTI Fig. 9, job files): from change_at_mm of path length on
  /// (s_mm of the path points, from the first one), the torch angles become torch_after,
  /// blended over change_blend_mm around it (torch_angles_at). change_at_mm < 0: no change.
  double change_at_mm = -1;
  /// Or at a point: x_m itself (base frame). The change then happens where the path passes
  /// it, whatever path length the first path point started at: at each path point before
  /// x_m the change's path length is re-estimated as s + (x_m - P).X (exact on a straight
  /// seam, converging on a curved one), and kept once x_m is passed. Overrides change_at_mm.
  std::optional<Vec3> change_point_mm;
  TorchAngles torch_after{};
  double change_blend_mm = 10;
  Vec3 z_hint{0, 0, -1};       // into the material, before the first posture (then: previous Z)
};

struct PathBuilderStats {
  std::uint64_t pushed = 0;     // points given to push()
  std::uint64_t kept = 0;       // kept by the down-sampler
  std::uint64_t emitted = 0;    // path points released
  std::uint64_t invalid = 0;    // non-finite input
  std::uint64_t z_fallback = 0; // posture Z not from the bisector
  std::uint64_t x_fallback = 0; // posture X from the tangent instead of M_i
  std::uint64_t failed = 0;     // no posture at all (points dropped)
  std::uint64_t behind = 0;     // measured behind the last kept point along the path (dropped)
  std::uint64_t overflowed = 0; // released but lost because pop() was not called
};

class PathBuilder {
 public:
  /// Throws std::invalid_argument on a bad configuration (construction only).
  explicit PathBuilder(const PathBuilderConfig& cfg = {});

  /// Adds a filtered seam point; false when the down-sampler dropped it, it is not finite,
  /// or it lies behind the last kept point along the path's direction (the X of the last
  /// path point released): the path only goes on along the seam. A torch that falls back
  /// (the laser ahead of it falling back with it) must not have its path turned round
  /// behind it. May release path points: pop them after every push.
  bool push(const SeamPoint& p) noexcept;
  bool pop(PathPoint& out) noexcept;
  /// End of the seam: releases the last m points (one-sided fits), and one more for the
  /// mean of the points dropped after the last kept one (average_dropped) when it is at
  /// least d_thres / 2 from it.
  void flush() noexcept;
  void reset() noexcept;

  /// Kept points a path point waits for (m).
  int latency_points() const noexcept { return cfg_.fit_neighbours; }
  /// The distance that is right now: from the newest path point released to the newest
  /// point kept (about m * the kept spacing, which is >= d_thres); 0 before the first.
  double latency_mm() const noexcept;
  const PathBuilderStats& stats() const noexcept { return stats_; }
  const PathBuilderConfig& config() const noexcept { return cfg_; }

 private:
  void emit_up_to(std::uint64_t last_seq) noexcept;
  void release(const PathPoint& p) noexcept;
  std::size_t slot(std::uint64_t seq) const noexcept { return static_cast<std::size_t>(seq % n_); }

  PathBuilderConfig cfg_;
  std::uint64_t n_;  // 2m + 1
  Transform offset_;
  DownSampler ds_;
  // Points dropped since the last kept one (average_dropped).
  struct Accumulator {
    int n = 0, cam_n = 0;
    double t = 0;
    Vec3 p = Vec3::Zero(), l = Vec3::Zero(), r = Vec3::Zero(), cam = Vec3::Zero();
  } acc_;
  void keep(const SeamPoint& q) noexcept;
  Vec3 last_kept_ = Vec3::Zero();
  bool have_kept_ = false;
  std::vector<SeamPoint> ring_;
  std::uint64_t next_seq_ = 0, next_emit_ = 0;
  std::vector<Vec3> win_;  // scratch: window positions in order
  std::vector<double> s_;  // scratch: chord-length parameter
  Vec3 z_prev_;
  Vec3 x_prev_ = Vec3::Zero();  // X of the last path point released (zero before it)
  Vec3 last_pos_ = Vec3::Zero();
  double s_total_ = 0;
  bool have_last_pos_ = false;
  double change_s_ = -1;  // the posture change's path length (change_at_mm, or from change_point_mm)
  std::vector<PathPoint> out_;
  std::size_t out_head_ = 0, out_count_ = 0;
  PathBuilderStats stats_;
};

}  // namespace seamtrack
