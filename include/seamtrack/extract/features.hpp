#pragma once
// Joint feature points from a stripe centre line.
//   v_groove : RTTW §4.2 steps 1-6: shield holes, remove jumping points (eq. 13), fit the
//              outer lines f1, f4, isolate the valley bottom, fit the bevel lines f2, f3
//              (eq. 14), intersect: Te_l = f1 x f2, Te_r = f3 x f4, Te_b = f2 x f3; seam
//              point Te_c = the groove centre on the top surface (midpoint of Te_l, Te_r).
//   fillet, lap, butt: MULTI §3.1.1: the joint point p0 (fillet: intersection of the two
//              lines; lap: the root where the top sheet's edge meets the lower plate; butt:
//              the gap centre on the top surface) and p1, p2 on the centre line either side,
//              equally far from p0.
// Pure code: no threads, clocks or I/O; no allocation per call.
#include "seamtrack/core/named_points.hpp"
#include "seamtrack/core/pose.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/extract/centerline.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace seamtrack::extract {

enum class Joint : std::uint8_t { v_groove, fillet, lap, butt };

/// A fitted image line: through `point` along unit `dir`, fitted on columns [u0, u1].
/// Lines are least-squares fits v = f(u) on robustly chosen inliers; dir points toward +u.
struct FittedLine {
  Vec2 point = Vec2::Zero();
  Vec2 dir = Vec2::UnitX();
  double rms_px = 0;  // residual of the fit (perpendicular rms of the inliers)
  int n = 0;          // points used
  int u0 = 0, u1 = 0;
  /// Intersection with another line; false when (nearly) parallel.
  bool intersect(const FittedLine& o, Vec2& out) const;
  double distance(const Vec2& p) const;  // perpendicular, px
};

inline constexpr int kMaxFeaturePoints = 8;
inline constexpr int kMaxLines = 6;
inline constexpr int kMaxSegments = 8;

/// Conventions: u is the column, v the row (down); larger v is deeper (farther from the
/// camera). "_l" / "left" / p1 is always the image left (smaller u), "_r" / "right" / p2 the
/// image right; lap: p1 on the upper sheet, p2 on the lower plate. (The simulator's "_l" is
/// the -B side, which the reference sensor images on the right.) When not valid: points and
/// seam_px are cleared, confidence is 0, the lines fitted so far stay (for drawing); the
/// segments are always filled.
struct JointFeatures {
  bool valid = false;
  const char* reason = "";     // why not valid (a string literal), "" when valid
  Vec2 seam_px = Vec2::Zero(); // the point the torch aims at (v_groove: Te_c; others: p0)
  /// v_groove: Te_l Te_r Te_b Te_c ed_l ed_r (ed: the stripe's first / last point);
  /// fillet: p0 p1 p2; lap: p0 p1 p2 edge (the top sheet's edge); butt: p0 p1 p2 edge_l edge_r.
  NamedPoints<Vec2, kMaxFeaturePoints> points;
  /// v_groove: f1 f2 f3 f4; fillet, butt: left right; lap: upper lower (+ face when seen).
  NamedPoints<FittedLine, kMaxLines> lines;
  double confidence = 0;       // 0..1: how well the line model fits (residuals, coverage, angles)
  /// The models that search and choose (fillet): how many distinct candidates were scored,
  /// and the best one that was not chosen (its seam point and score; candidates == 1: none).
  /// Filled whether or not the frame is valid (debugging, `seamtrack extract`).
  int candidates = 0;
  Vec2 runner_up_px = Vec2::Zero();
  double runner_up_score = 0;
  /// Which image direction was taken as deeper (+1: larger v, -1: smaller v; 0: not decided).
  int deeper = 0;
  /// Lengths (px, along the stripe) of the stripe's continuous segments, left to right:
  /// they change near the seam's start and end (MULTI Fig. 5, 11). A segment ends at more
  /// than segment_gap_px missing columns or at a jump; removed jumping points are bridged.
  /// More than kMaxSegments: the rest is added to the last entry.
  std::array<float, kMaxSegments> segment_length_px{};
  int segment_count = 0;
  float total_length_px = 0;   // sum of the segment lengths
};

struct FeatureParams {
  // Cleaning, all joints (RTTW step 2, eq. 13). Neighbouring points belong to one run while
  // |dv| <= jump_slope * du + jump_tol_px; a run of at most spike_max_run points whose
  // neighbouring runs continue each other (each one's local line predicts the other's end
  // within jump_tol_px) is a jumping point / spurious run and is dropped (butt: at most 2,
  // so the gap's dip survives).
  float jump_slope = 2.5f;     // k_{alpha/2} * theta of eq. 13: max |dv/du| between neighbours
  float jump_tol_px = 2.0f;
  int spike_max_run = 20;
  // v_groove (RTTW eq. 13, 14).
  float bevel_distance_px = 10;  // da of eq. 14
  int outer_fit_px = 80;       // n1, n4: points for the first (rough) outer lines
  float bottom_exclude_px = 3; // RTTW step 4: the valley's bottom this many px (depth) is
                               // left out of the bevel fits (reflections in the valley)
  float max_outer_angle_deg = 4;   // f1 and f4 are the same top surface: angle between them
  float max_outer_offset_px = 4;   // ... and offset of one from the other at the groove
  float min_groove_coverage = 0.5f;  // share of the columns of each half of the groove with points
  float max_bevel_asymmetry_deg = 3;  // the two bevels' angles to the top surface differ at
                                      // most this much (in the laser plane with the sensor
                                      // model; without it, through depth_aspect and 3x this
                                      // bound); 0: no check
  float max_oblique_asymmetry_deg = 18;  // ... or this much when both bevels are straight (rms
                                      // at most max(0.3 px, 1.5x the top surface's)): a laser
                                      // plane cutting a bending seam obliquely (yaw and pitch
                                      // together) shears the section, up to ~16 deg on the
                                      // strongly bent seam; a ghost replacing part of a bevel
                                      // bends it. Within the bound the asymmetry lowers the score
  // v_groove search (issue 20): every valley at least kMinGrooveDepthPx deep below the
  // stripe's shallowest points within vgroove_search_px on both sides is a candidate (the
  // deepest vgroove_max_candidates, in each orientation tried); each is fitted locally (the
  // top surface on windows next to its bevel edges, so curved plates do not matter) and
  // scored against the template; the best answers when its score reaches vgroove_min_score
  // and beats every other distinct groove by vgroove_min_margin.
  int vgroove_search_px = 300;        // the widest groove's half width + a top-surface window
  int vgroove_max_candidates = 4;
  float max_hi_lo_px = 12;            // hi-lo misalignment allowed on top of max_outer_offset_px
                                      // (the reference sensor: 4.2 px per mm, ~2.9 mm)
  float vgroove_min_score = 0.3f;
  float vgroove_min_margin = 0.1f;
  float groove_angle_deg = 0;         // expected included angle (in the laser plane: needs the
                                      // sensor model), 0 = unknown: any in 20..150 deg
  float groove_angle_tolerance_deg = 15;
  int vgroove_max_outlier_run = 8;    // next to the groove's corners, runs of at most this many
                                      // points off the model (spatter touching the stripe) are
                                      // outliers left out, not stray structure
  // Line fitting, all joints: robust fits (deterministic MSAC, then least squares v = f(u)
  // on the inliers), refined on windows of local_fit_px columns next to each feature point,
  // leaving corner_margin_px out next to a corner.
  float inlier_tol_px = 1.5f;
  int local_fit_px = 100;
  float corner_margin_px = 5;
  // fillet / lap / butt.
  float p12_distance_px = 50;  // p1, p2 this far (along the stripe) from p0
  /// Which image direction is deeper (farther from the sensor): +1 larger v (the reference
  /// mounting), -1 smaller v (a sensor mounted the other way up), 0 from the sensor model
  /// when one is set, else both are tried and the better joint wins (fillet).
  int deeper = 0;
  // fillet: the template. The corner is searched among every place where the stripe turns
  // (and every step in it), each candidate scored, the best taken when it beats the runner-up.
  float fillet_min_leg_px = 80;     // each leg explained over at least this many columns
  float fillet_max_angle_deg = 170; // the legs turn by at most this much
  float fillet_full_angle_deg = 20; // a turn this large scores fully (smaller: less)
  float fillet_max_step_px = 45;    // a step at the root (one leg's stripe ending nearer than
                                    // the other's) up to this high: the root is the deeper end
  float fillet_max_round_px = 200;  // a rounded / flat root bridged between the legs up to
                                    // this many columns (its points inside the corner)
  float fillet_max_glare_px = 150;  // with the frame: a corner drowned in saturated arc glare
                                    // is the legs' crossing, each leg's stripe ending at most
                                    // this far short of it
  float min_score_margin = 0.1f;    // the best candidate's score beats the runner-up's by this
  float min_candidate_score = 0.3f; // (butt, searched) and scores at least this
  // lap: the step between the two segments, the hidden edge face.
  float lap_min_step_px = 3;       // smaller steps are no lap joint
  float lap_max_angle_deg = 6;     // the upper and lower lines are nearly parallel
  int max_edge_gap_px = 4;         // an edge between two points more columns apart: not seen
  /// Image anisotropy of the sensor: (px per mm along the plates' normal, in v) / (px per mm
  /// across the seam, in u); the reference sensor: 4.2 / 10. Used to turn the plates' image
  /// direction into the image direction of a face along their normal (lap: the hidden edge
  /// face from the sheet's top edge down to the root; butt: a gap wall seen in one column).
  /// 0: take that direction as straight down the column.
  float depth_aspect = 0.42f;
  // butt: the gap between the plate edges.
  float butt_min_gap_px = 3;       // gap width, px (columns between the plate edges)
  float butt_max_gap_px = 60;
  float butt_min_depth_px = 3;     // points this much below the top line are in the gap
  float butt_max_mismatch_px = 3;  // the two plates' lines may differ this much at the gap
  float butt_gap_px = 0;           // expected gap width (px), 0 = unknown; a gap that shows
                                   // as a hole (no points in it) is only accepted with it
  float butt_gap_tolerance_px = 4;
  // butt, searched (real stripes; used when the gap model finds no single clean gap): one
  // dip or one hi-lo step between two level plates.
  float butt_min_step_px = 2.5f;   // a step between the plates this high is a hi-lo ...
  float butt_max_hilo_px = 10;     // ... up to this high (higher: two surfaces, not a butt)
  // Validity.
  float max_line_rms_px = 1.5f;
  int min_points_per_line = 15;
  float min_angle_between_lines_deg = 5;  // fillet: the two lines must differ this much
  float min_explained = 0.8f;      // share of the points within explain_tol_px of the model
  float min_explained_local = 0.9f;  // ... of the points within local_fit_px of the joint
  float min_explained_edge = 0.95f;  // lap, butt: ... within edge_zone_px of the edges
  float edge_zone_px = 30;
  float explain_tol_px = 3;
  // Segments (lengths for the seam's start / end): split at more than segment_gap_px missing
  // columns or at a jump (eq. 13 above).
  int segment_gap_px = 3;
};

class FeatureExtractor {
 public:
  /// Allocates its scratch for centre lines of up to max_width columns.
  FeatureExtractor(Joint joint, int max_width, const FeatureParams& params = {});
  Joint joint() const { return joint_; }
  const FeatureParams& params() const { return p_; }

  /// Optional (not owned; nullptr = none, the default): the sensor's calibration. With it,
  /// the points that need a metric construction are exact under perspective: Te_c is the
  /// projection of the 3D midpoint of Te_l and Te_r on the laser plane (the image midpoint
  /// is off by up to ~0.5 px when the top surface is tilted toward the camera), and the
  /// direction of a face along the plates' normal (lap: the hidden edge face; butt: a wall
  /// seen in one column) is taken in the laser plane instead of from depth_aspect.
  void set_sensor(const SensorModel* sensor) { sensor_ = sensor; }
  const SensorModel* sensor() const { return sensor_; }

  /// Optional, per frame: where the previous frames put the seam point (the tracker's
  /// prediction) and how far from it the answer may be (RTTW eq. 16's prior, used on the
  /// features). The models that search (fillet, butt's search) weigh a candidate farther than
  /// radius_px from it by kFarFromPriorWeight, so time chooses between candidates that a
  /// single frame scores alike. clear_prior(): none (a cold frame).
  void set_prior(const Vec2& seam_px, double radius_px) {
    prior_px_ = seam_px;
    prior_radius_px_ = radius_px;
    has_prior_ = true;
  }
  void clear_prior() { has_prior_ = false; }
  static constexpr double kFarFromPriorWeight = 0.5;

  /// Finds the joint in the centre line. Never a confident wrong answer: when the shape does
  /// not fit the joint model, out.valid = false with a reason. Returns out.valid.
  bool extract(const CenterLine& line, JointFeatures& out);

  /// For tests: a fingerprint of the scratch buffers (their data pointers and capacities).
  /// It never changes after construction, since extract() does not allocate.
  std::size_t scratch_fingerprint() const;

 private:
  int collect(const CenterLine& line);
  int remove_spikes(int n, int max_run);
  void segments(int n, JointFeatures& out) const;
  bool v_groove(int n, JointFeatures& out);
  bool fillet(int n, JointFeatures& out);
  int deeper_sign() const;  // +1 / -1 from the sensor model or params; 0: try both
  bool lap(int n, JointFeatures& out);
  bool butt(int n, JointFeatures& out);

  bool butt_image(int n, JointFeatures& out);
  bool butt_search(int n, JointFeatures& out);
  bool face_foot(double plate_uc, double plate_a, double plate_b, const Vec2& q, Vec2& out) const;
  bool midpoint(const Vec2& a, const Vec2& b, Vec2& out) const;
  Vec3 metric_dir(double uc, double a, double b, double u) const;

  Joint joint_;
  FeatureParams p_;
  const SensorModel* sensor_ = nullptr;
  bool has_prior_ = false;
  Vec2 prior_px_ = Vec2::Zero();
  double prior_radius_px_ = 0;
  double prior_weight(const Vec2& p) const {
    return has_prior_ && (p - prior_px_).norm() > prior_radius_px_ ? kFarFromPriorWeight : 1.0;
  }
  GrayView img_{};  // the centre line's frame during extract() (empty: centre line only)
  const CenterLine* line_ = nullptr;  // the centre line during extract() (its peaks)
  int max_width_ = 0;
  // Scratch, allocated at construction (max_width entries); extract() never allocates.
  std::vector<double> su_, sv_;     // the points (u, v) in column order
  std::vector<int> raw_;            // index of each kept point among the line's valid columns
  std::vector<double> fu_, fv_;     // input of one line fit
  std::vector<std::uint8_t> flag_;  // per point / per fit input
  std::vector<int> run_b_, run_e_, run_prev_, run_next_;  // runs (cleaning)
  std::vector<double> mom_;         // prefix moments (split search), 5 per point
  std::vector<double> alt_v_;       // the points' v mirrored (-v): the other mounting
};

}  // namespace seamtrack::extract
