#pragma once
// Offline seam reconstruction from a segmented laser scan (RECON, issue 10).
//
//   profile poses (eq. 1) -> base-frame point cloud -> height-difference gray image (eq. 2)
//   -> median 3x3, Otsu, dilate/erode, connected-domain filter, Canny, Zhang-Suen thinning
//   (Table 1) -> seam edge points (refined on the cloud) -> cubic smoothing spline (eq. 7-10)
//   or cubic B-spline -> start/end points where the fitted workpiece edge lines meet the seam
//   curves (§3.3) -> gap along the seam (Fig. 12).
//
// Every stage is a plain function. Pure code: no threads, clocks or file I/O.
#include "seamtrack/core/pose.hpp"
#include "seamtrack/recon/scan.hpp"

#include <opencv2/core.hpp>

#include <optional>
#include <string>
#include <vector>

namespace seamtrack::recon {

// ---------------------------------------------------------------------------------------
// Poses and the cloud

/// RECON eq. 1: the pose of each of a segment's n profiles, k = 0 .. n-1, interpolated
/// between start_pose (k = 0) and end_pose (k = n-1): linear in translation, SLERP in rotation.
std::vector<Transform> profile_poses(const Transform& start_pose, const Transform& end_pose, int n);

/// The scan as an m x n grid of base-frame points: row i = profile i (all segments in
/// order), column j = camera column col0 + j. Missing points are invalid.
struct Cloud {
  int rows = 0, cols = 0;
  int col0 = 0;                    // camera column of grid column 0
  std::vector<Vec3> p;             // rows * cols
  std::vector<unsigned char> valid;
  std::vector<int> segment;        // per row
  std::vector<Transform> pose;     // per row: base_T_tool
  bool ok(int i, int j) const {
    return i >= 0 && j >= 0 && i < rows && j < cols &&
           valid[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols) + static_cast<std::size_t>(j)] != 0;
  }
  const Vec3& at(int i, int j) const {
    return p[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols) + static_cast<std::size_t>(j)];
  }
  std::size_t valid_count() const;
};

/// Profiles -> base frame: p_base = base_T_tool(k) * tool_T_profile * p, with tool_T_profile
/// the hand-eye transform (camera-frame profiles) or the identity (tool-frame profiles).
Cloud base_cloud(const Scan& scan, const Transform& tool_T_camera);

// ---------------------------------------------------------------------------------------
// Image stages (Table 1)

/// RECON eq. 2: I(i, j) = round(255 (dz - dz_min) / (dz_max - dz_min)), dz = |h(i,j) - h(i,j-k)|,
/// h = p . up. k = 1 is eq. 2 as printed; the default k = 3 widens a sharp step (a lap sheet's
/// edge is one 0.1 mm column wide, which the 3 x 3 median would erase) and triples the bevel
/// signal against the noise. Pixels without both points are 0 (and do not enter the min/max).
/// CV_8UC1, rows x cols.
cv::Mat height_difference_image(const Cloud& cloud, const Vec3& up, int k = 3, double* dz_max_mm = nullptr);

struct ImageParams {
  int difference_px = 3;              // k of height_difference_image
  int median_ksize = 3;               // Table 1: 3 x 3
  int morph_ksize = 3;                // dilate then erode (a closing), square kernel
  int morph_iterations = 2;
  double min_component_fraction = 0.2;  // keep components >= this fraction of the largest
  int min_component_area_px = 30;       // and at least this many pixels
  double canny_low = 50, canny_high = 150;
};

struct ImageStages {
  cv::Mat gray, median, binary, smoothed, filtered, edges, thin;  // CV_8UC1, 0/255 from binary on
  double otsu_threshold = 0;
  int components_found = 0, components_kept = 0;
};

/// Median 3x3 -> Otsu -> dilate/erode -> connected-domain filter -> Canny -> Zhang-Suen thinning.
ImageStages process_image(const cv::Mat& gray, const ImageParams& params = {});

// ---------------------------------------------------------------------------------------
// Seam edge points

/// Per profile row that shows the seam. Lap: a = the upper sheet's top edge, b = the bottom
/// edge (the seam, where the sheet's edge face meets the lower plate). V-groove: a, b = the
/// groove's left and right top edges (Te_l, Te_r); the seam is their midpoint (Te_c).
struct EdgePoints {
  std::vector<int> rows;
  std::vector<Vec3> seam, a, b;
  std::vector<int> seam_column;  // grid column of the seam in that row
  std::vector<int> a_column, b_column;  // grid columns of a and b (lap: the sheet side, the plate side)
  std::size_t size() const { return rows.size(); }
};

struct EdgeParams {
  int search_px = 4;        // around the thinned edge pixels
  int fit_px = 30;          // points per side for the local line fits
  int skip_px = 2;          // next to the edge, not used in the fits
  double min_step_mm = 1.0; // lap: the smallest height step taken for the sheet's edge
                            // (reconstruct() lowers it to half the sheet thickness)
};

/// The thinned image's pixels say where the seam is in each row; the cloud gives the 3D
/// edge points, refined by local line fits either side (lap: the two surfaces at the step;
/// V-groove: plate and bevel lines meeting at each top edge).
EdgePoints edge_points(const Cloud& cloud, const cv::Mat& thin, config::JointType joint,
                       const Vec3& up, const EdgeParams& params = {});

// ---------------------------------------------------------------------------------------
// Curves

/// Cubic smoothing spline (RECON eq. 7-10) of vector data y_i at increasing sites t_i:
/// minimises p sum |y_i - f(t_i)|^2 + (1 - p) int |f''|^2, natural ends (M_1 = M_n = 0).
/// Solved as (R + lambda Q^T Q) M = Q^T y, f = y - lambda Q M, lambda = (1 - p) / p, with the
/// tridiagonal R and Q of the three-moment equations (eq. 9); banded sparse LDL^T (Eigen).
class SmoothingSpline {
 public:
  /// p in (0, 1]; t strictly increasing; >= 3 points. nullopt with *error set otherwise.
  static std::optional<SmoothingSpline> fit(const std::vector<double>& t, const std::vector<Vec3>& y,
                                            double p, std::string* error = nullptr);
  Vec3 point(double t) const;   // linear extrapolation outside [t_min, t_max]
  Vec3 d1(double t) const;
  Vec3 d2(double t) const;
  double t_min() const { return t_.front(); }
  double t_max() const { return t_.back(); }
  const std::vector<Vec3>& values() const { return f_; }

 private:
  std::size_t span(double t) const;
  std::vector<double> t_;
  std::vector<Vec3> f_, m_;  // values and second derivatives at the sites
};

/// Least-squares uniform cubic B-spline (RECON eq. 3-6): one control point per `m` data
/// points (RECON §3.4: m = 5), control points solved with Eigen (sparse normal equations, a
/// light second-difference ridge, 1e-4 of the mean diagonal, so an empty span stays straight).
class BSpline {
 public:
  static std::optional<BSpline> fit(const std::vector<double>& t, const std::vector<Vec3>& y, int m,
                                    std::string* error = nullptr);
  Vec3 point(double t) const;   // outside [t_min, t_max]: along the chord of the last 2 mm
  Vec3 d1(double t) const;
  Vec3 d2(double t) const;
  double t_min() const { return t0_; }
  double t_max() const { return t1_; }
  int control_points() const { return static_cast<int>(c_.size()); }

 private:
  Vec3 eval(double t, int deriv) const;
  double t0_ = 0, t1_ = 1, h_ = 1;
  std::vector<Vec3> c_;
};

enum class CurveKind { smoothing_spline, bspline };
const char* to_string(CurveKind k);
std::optional<CurveKind> curve_kind_from(const std::string& s);

/// Either curve, behind one interface.
class Curve {
 public:
  Curve(SmoothingSpline s) : kind_(CurveKind::smoothing_spline), s_(std::move(s)) {}
  Curve(BSpline b) : kind_(CurveKind::bspline), b_(std::move(b)) {}
  CurveKind kind() const { return kind_; }
  Vec3 point(double t) const { return s_ ? s_->point(t) : b_->point(t); }
  Vec3 d1(double t) const { return s_ ? s_->d1(t) : b_->d1(t); }
  Vec3 d2(double t) const { return s_ ? s_->d2(t) : b_->d2(t); }
  double t_min() const { return s_ ? s_->t_min() : b_->t_min(); }
  double t_max() const { return s_ ? s_->t_max() : b_->t_max(); }
  /// |r' x r''| / |r'|^3 (1/mm).
  double curvature(double t) const;

 private:
  CurveKind kind_;
  std::optional<SmoothingSpline> s_;
  std::optional<BSpline> b_;
};

struct CurveParams {
  CurveKind kind = CurveKind::smoothing_spline;
  double p = 0.008;   // smoothing parameter for sites about 0.25 mm apart (the paper: 0.008145)
  int bspline_m = 5;  // data points per B-spline control point (RECON §3.4)
};

/// Fits the ordered points: sites = chord length; refitted once with the sites at the first
/// fit's chord length (noise no longer inflates the parameter). Points closer than 1e-6 mm
/// to the previous are dropped (their site is the previous point's). `sites` (optional) gets
/// the curve parameter of each input point.
std::optional<Curve> fit_curve(const std::vector<Vec3>& points, const CurveParams& params,
                               std::vector<double>* sites = nullptr, std::string* error = nullptr);

struct Stats {
  double mean = 0, max = 0, rms = 0;
  int n = 0;
};
Stats stats_of(const std::vector<double>& v);

/// RECON Fig. 8: distance of each point to the curve (nearest point, searched from its site).
std::vector<double> fit_deviation(const Curve& c, const std::vector<Vec3>& points, const std::vector<double>& sites);
/// The parameter of the curve point nearest to p, Newton from t0 (kept within +/- 50 of t0).
double nearest_parameter(const Curve& c, const Vec3& p, double t0);

// ---------------------------------------------------------------------------------------
// Lines and end points (§3.3)

struct Line3 {
  Vec3 point = Vec3::Zero();
  Vec3 dir = Vec3::UnitX();  // unit
  double rms_mm = 0;          // of the points it was fitted to
  int n = 0;
};
/// Total least squares line (PCA), refitted three times without the points > 3 rms away.
std::optional<Line3> fit_line(const std::vector<Vec3>& pts);
/// The curve parameter where the curve crosses the line in the XY projection (RECON §3.3),
/// searched in [t_from, t_to] (the curve continues linearly past its ends).
std::optional<double> intersect_xy(const Curve& c, const Line3& l, double t_from, double t_to);

/// Workpiece edge points at the start (first valid row of each column after invalid rows)
/// or the end (last valid row before invalid rows), half a profile step outward; columns
/// col_from..col_to, and only where that row lies in row_from..row_to (near the seam's first
/// or last edge row: a column that first meets a plate at its side edge is not an end edge).
std::vector<Vec3> workpiece_edge_points(const Cloud& cloud, bool at_start, int col_from, int col_to,
                                        int row_from = 0, int row_to = 1 << 30);

// ---------------------------------------------------------------------------------------
// The model

struct ReconParams {
  ImageParams image;
  EdgeParams edge;
  CurveParams curve;
  config::JointType joint = config::JointType::lap;
  double thickness_mm = 3;          // lap: upper sheet (the gap is the step minus this)
  double groove_angle_rad = 1.0471975511965976;  // v_groove: the root gap from the top width
  Vec3 up = Vec3::UnitZ();
  double path_step_mm = 1.0;        // output path and gap profile
  double edge_margin_px = 15;       // edge-line points this far from the seam columns are used
  int edge_lateral_px = 250;        // ... and at most this much farther
  int edge_row_window = 40;         // ... from profiles this close to the first / last seam row
  double outlier_mm = 0.5;          // edge points farther than max(this, 5 x median) from a first fit are dropped
};

struct PathPoint {
  double s_mm = 0;
  Vec3 p = Vec3::Zero();
  Vec3 tangent = Vec3::UnitX();
  double curvature_per_mm = 0;
};

struct GapSample {
  double s_mm = 0;
  Vec3 seam = Vec3::Zero();
  double gap_mm = 0;  // lap: gap under the sheet; v_groove: root gap estimated from the top width
};

struct CurveSummary {
  CurveKind kind = CurveKind::smoothing_spline;
  Stats deviation_mm;   // Fig. 8
  Stats curvature;      // Fig. 9, 1/mm over the path
  double curvature_variation = 0;  // mean |dkappa/ds| (1/mm^2)
};

struct SeamModel {
  config::JointType joint = config::JointType::lap;
  CurveKind kind = CurveKind::smoothing_spline;
  std::vector<PathPoint> path;          // the seam from start to end, every path_step_mm
  std::vector<PathPoint> edge_a_path;   // lap: the sheet's top edge; v_groove: left edge
  std::vector<PathPoint> edge_b_path;   // v_groove: right edge (lap: = path)
  Vec3 start = Vec3::Zero(), end = Vec3::Zero();  // on the seam (lap: bottom edge, P1 / P3)
  std::optional<Vec3> top_start, top_end;         // lap: top edge (P2 / P4)
  double length_mm = 0;
  std::vector<GapSample> gap;
  Stats gap_stats;
  CurveSummary summary;                  // the chosen curve
  std::vector<CurveSummary> compared;    // both curve kinds (Fig. 8-9)
  // For plots and reports.
  EdgePoints edges;
  std::vector<Vec3> start_edge_points, end_edge_points;
  std::vector<Line3> start_lines, end_lines;  // lap: [L1 top, L2 bottom]; v_groove: one each
  int rows = 0, cols = 0;
  int edge_outliers = 0;
  double dz_max_mm = 0;
  double otsu_threshold = 0;
  int components_found = 0, components_kept = 0;
  std::size_t cloud_points = 0;
};

/// The whole chain. false with `error` when the scan does not give a seam model.
bool reconstruct(const Cloud& cloud, const ReconParams& params, SeamModel& out, std::string& error);

// ---------------------------------------------------------------------------------------
// Comparison with a known truth (simulated scans)

struct Truth {
  std::vector<Vec3> seam;        // dense polyline of the seam (lap: bottom edge)
  std::vector<Vec3> edge_a;      // lap: top edge; may be empty
  std::vector<double> gap_mm;    // per seam point; may be empty
  Vec3 start = Vec3::Zero(), end = Vec3::Zero();
  std::optional<Vec3> top_start, top_end;
};

struct Accuracy {
  Stats seam_mm;        // model path points to the true seam
  Stats edge_a_mm;      // lap: top edge path to the true top edge
  double start_mm = 0, end_mm = 0;
  std::optional<double> top_start_mm, top_end_mm;
  Stats gap_error_mm;   // |gap - true gap|
};

Accuracy evaluate(const SeamModel& m, const Truth& t);
/// Distance from p to the polyline.
double distance_to_polyline(const std::vector<Vec3>& poly, const Vec3& p);

}  // namespace seamtrack::recon
