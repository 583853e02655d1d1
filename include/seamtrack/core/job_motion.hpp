#pragma once
// The motion between and onto the welds of a multi-weld job (MULTI §3.2.3-3.2.4, Fig. 9, 11).
//
// Frames: {B} robot base, {M} workpiece (CAD model), {t} tool, {C} camera. A Transform
// a_T_b maps points of frame b into frame a (core/pose.hpp). Tool posture convention as
// core/posture.hpp: +X forward, +Z along the torch INTO the material.
//
//   docking-independent start posture (eq. 22-24): the tool's attitude relative to the
//     workpiece, M_R_t, is taught once (with the stripe in the middle of the image); after
//     any later deployment i, with the workpiece localised at B_T_M^i, the start posture is
//     B_R_t^i = B_R_M^i * M_R_t. (The paper prints eq. 24 as M_R_t * M_R_B^i; composed
//     frame by frame the product is the one above, which is what keeps M_R_t unchanged.)
//   approach point (eq. 25): x_m0 = x0 - r * Z_t, on the sphere of radius r around the start
//     x0, backed off along the torch axis so the torch does not run into the part.
//   exact start (Fig. 11): scan along the direction Gamma and watch the length of one
//     stripe segment; it falls below a threshold where the weld starts (StartPointSearch).
//   posture change at x_m (Fig. 9): the torch angles alpha, beta, d switch to a second set
//     past x_m, blended over a distance so the command stays smooth (torch_angles_at).
//   transit (end of one weld -> approach point of the next): lift off along -Z_t, cross at a
//     clearance height, come down to the approach point (transit_waypoints). The velocity
//     law moves the tool through the waypoints within its speed and acceleration limits.
//
// Pure code: no threads, clocks, I/O; no allocation but transit_waypoints' result.
#include "seamtrack/core/posture.hpp"
#include "seamtrack/core/pose.hpp"

#include <cstdint>
#include <vector>

namespace seamtrack {

// ---- docking-independent posture (MULTI eq. 22-24) ----

/// eq. 22 (as a whole pose): B_T_M from the registration in the camera (C_T_M), the
/// hand-eye calibration (t_T_C) and the robot's tool pose when the cloud was taken (B_T_t).
Transform workpiece_in_base(const Transform& base_T_tool, const Transform& tool_T_camera,
                            const Transform& camera_T_workpiece);
/// eq. 23: M_R_t from one taught deployment (its B_R_t and B_R_M).
Mat3 tool_attitude_in_workpiece(const Mat3& base_R_tool_taught, const Mat3& base_R_workpiece_taught);
/// eq. 24: B_R_t for a deployment whose workpiece attitude in the base is B_R_M.
Mat3 tool_attitude_in_base(const Mat3& workpiece_R_tool, const Mat3& base_R_workpiece);

// ---- approach point (MULTI eq. 25) ----

/// x_m0 = x0 - r * Z_t, Z_t the third column of the start posture. r > 0.
Vec3 approach_point(const Vec3& start_mm, const Mat3& base_R_tool, double r_mm);

// ---- posture change at x_m (MULTI Fig. 9) ----

/// The torch angles at arc length s along the weld: `before` up to s_change - blend/2,
/// `after` from s_change + blend/2, and a smooth (cosine) blend between. blend_mm = 0: a
/// step at s_change.
TorchAngles torch_angles_at(const TorchAngles& before, const TorchAngles& after, double s_mm,
                            double s_change_mm, double blend_mm) noexcept;

// ---- transit between welds ----

struct TransitConfig {
  double lift_mm = 30;           // back-off along -Z_t at the end of a weld (also r of eq. 25)
  double clearance_mm = 50;      // the crossing height: waypoints of the crossing are at
                                 // least this high above the workpiece's top plane
  Vec3 up = Vec3::UnitZ();       // the workpiece's up (its top plane's normal, base frame; the
                                 // localised pose's Z for a panel), any length > 0
  Vec3 plane_point_mm = Vec3::Zero();  // a point of that top plane (base frame)
};

/// Height of p above the plane of `cfg` (along cfg.up, normalised).
double transit_height_mm(const Vec3& p, const TransitConfig& cfg) noexcept;

/// Waypoints from the end of one weld to the approach point of the next: the lift-off
/// point above `from`, the same two raised (along cfg.up) to the clearance height where
/// they are lower,
/// and the approach point of `to` (to's posture from the first raised point on). Every
/// waypoint is a full pose; consecutive duplicates are dropped. Throws std::invalid_argument
/// on a non-finite input, a non-positive lift or a zero `up` (job start-up only).
std::vector<Transform> transit_waypoints(const Transform& from, const Transform& to, const TransitConfig& cfg);

// ---- exact start point (MULTI §3.2.4, Fig. 11) ----

/// Which side of the threshold the watched length is on once the weld has started.
enum class StartLength : std::uint8_t {
  shorter,  // MULTI Fig. 11: the base plate runs on before the stiffener, so the stripe's
            // left segment ends at the corner once the corner is there
  longer,   // both plates begin at the start (the simulator's workpieces): the stripe appears
};

struct StartSearchConfig {
  double threshold = 5;           // the watched length (any unit: mm or px) at the weld start
  StartLength start_is = StartLength::shorter;
  double max_travel_mm = 40;      // how far to scan on each side of the approach point
  int confirm_samples = 2;        // consecutive samples past the threshold that confirm it
  int max_invalid_samples = 10;   // frames in a row without a stripe: give up
};

enum class StartSearchStatus : std::uint8_t {
  forward,     // scanning along +Gamma (the watched length is not yet past the threshold)
  backward,    // scanning along -Gamma (it was past the threshold at the approach point)
  found,       // start_s_mm() holds the start, interpolated between the bracketing samples
  not_found,   // max_travel_mm scanned on both sides without a crossing
  no_stripe,   // max_invalid_samples frames in a row without a usable stripe
};
const char* to_string(StartSearchStatus s);

/// Fed one sample per frame: the position along Gamma (s, mm, as measured from the robot)
/// and the watched length; tells which way to move. A frame with no stripe at all is a
/// valid sample of length 0 when the caller knows it (e.g. before the plates begin); `valid`
/// false is for frames that say nothing (unreadable, dropped).
class StartPointSearch {
 public:
  /// Throws std::invalid_argument on a bad configuration (job start-up only).
  explicit StartPointSearch(const StartSearchConfig& cfg = {});
  StartSearchStatus update(double s_mm, bool valid, double segment_mm) noexcept;
  StartSearchStatus status() const noexcept { return status_; }
  /// +1 forward, -1 backward, 0 when done (found or failed).
  int direction() const noexcept;
  double start_s_mm() const noexcept { return start_s_; }
  void reset() noexcept;

 private:
  bool beyond(double len) const noexcept {
    return cfg_.start_is == StartLength::shorter ? len < cfg_.threshold : len > cfg_.threshold;
  }
  StartSearchConfig cfg_;
  StartSearchStatus status_ = StartSearchStatus::forward;
  bool have_first_ = false;
  bool started_short_ = false;    // the first sample was already past the threshold
  bool reversed_ = false;         // the first side was scanned in vain
  double before_s_ = 0, before_len_ = 0;  // the last sample on the starting side
  double first_past_s_ = 0, first_past_len_ = 0;
  int past_count_ = 0;
  int invalid_ = 0;
  double origin_s_ = 0;
  double start_s_ = 0;
};

}  // namespace seamtrack
