#pragma once
// Laser stripe centre line: for every image column, the sub-pixel row of the stripe's centre
// (or none). The stripe runs across the image (roughly along u), as with every sensor
// seamtrack drives; a column holds at most one accepted stripe point.
//
// Pure code: no threads, clocks or I/O. Everything is allocated at construction; extract()
// does not allocate.
#include "seamtrack/core/gray_view.hpp"

#include <cstdint>
#include <vector>

namespace seamtrack::extract {

enum class CenterMethod : std::uint8_t {
  barycentre,  // gray barycentre of the stripe's cross-section per column (RTTW eq. 12)
  steger,      // Steger: Hessian of the Gaussian-smoothed image, sub-pixel ridge (more precise)
};

/// Why a column has no accepted point (kept per column, for debugging and drawing).
enum class ColumnState : std::uint8_t {
  ok,
  none,        // no stripe found in the column (or outside the ROI)
  weak,        // a peak, but below the intensity / contrast thresholds (also a run's
               // blurred ends: below 70 % of the run's contrast)
  too_wide,    // wider than max_width_px: glare or a blob, not a laser line; or much wider
               // than the stripe around it (two stripes merged, spatter on the stripe)
  prior,       // rejected by the prior model (position or angle off the previous line)
  jump,        // a jumping point (RTTW eq. 13), or a point of a shifted stretch that returns
               // to the line (a detour, RTTW Fig. 2b)
  short_run,   // part of a run shorter than min_run_px, or of a piece shorter than
               // min_piece_px (spatter, streaks)
  ambiguous,   // two ridges in one cross-section: a shifted stretch overlapping the line, or
               // spatter / a reflection touching it
  corrupt,     // the frame (or this column's part of it) looks corrupt: rows of garbage
               // (noise, a torn transfer) or an all-white frame; not searched / withheld
};

/// The state's name as in the enum (for CSV and logs).
constexpr const char* to_string(ColumnState s) {
  switch (s) {
    case ColumnState::ok: return "ok";
    case ColumnState::none: return "none";
    case ColumnState::weak: return "weak";
    case ColumnState::too_wide: return "too_wide";
    case ColumnState::prior: return "prior";
    case ColumnState::jump: return "jump";
    case ColumnState::short_run: return "short_run";
    case ColumnState::ambiguous: return "ambiguous";
    case ColumnState::corrupt: return "corrupt";
  }
  return "?";
}

struct CenterLineParams {
  CenterMethod method = CenterMethod::barycentre;
  // Stripe appearance.
  float min_peak_gray = 40;     // a column's peak must reach this
  float min_contrast = 25;      // peak minus the local background either side
  float max_width_px = 30;      // wider responses are not the laser line
  float expected_fwhm_px = 6;   // typical stripe width (smoothing scale for Steger, matched filter)
  // Robustness.
  int min_run_px = 12;          // shorter runs of consecutive columns are dropped
  float max_step_px = 4;        // |dv| between neighbouring columns inside one run
  // ROI tracking (when a previous line is given).
  int band_half_px = 40;        // search only this far above/below the previous line
  // Prior model (RTTW eq. 16): segments of the previous line, position and angle gates.
  int prior_segments = 4;
  float prior_distance_px = 20;
  float prior_angle_deg = 4;
  // Added with the implementation (defaults suit the reference sensor, 0.1 mm/px).
  int max_hole_px = 100;        // runs are joined across holes up to this long into one piece
  int min_piece_px = 64;        // pieces (runs joined across holes) covering fewer columns are
                                // dropped (a spatter streak is at most ~40 px long, two in line
                                // more); runs are joined across a step (not a smooth
                                // continuation) only when both are at least this long
  int max_detour_px = 200;      // a stretch with a jump at both ends that returns to the line
                                // (RTTW Fig. 2b) no longer than this: its points are jumps
  float steger_sigma_px = 0;    // Gaussian scale for Steger; 0: max(1.5, expected_fwhm_px / 2)
  float garbage_row_diff = 48;  // a row whose mean |I(u+1) - I(u)| (sampled) exceeds this is
                                // garbage (corrupt frames: noise, torn transfers)
};

/// One frame's centre line. Allocated for an image width once; reused every frame.
struct CenterLine {
  void allocate(int width);
  void clear();  // all columns to ColumnState::none, no allocation

  int width = 0;                   // image width (number of columns)
  std::vector<float> v;            // sub-pixel row of the centre, per column (valid when state ok)
  std::vector<float> peak;         // peak gray (saturated stripes: 255) per column
  std::vector<float> stripe_width; // width of the stripe (px) per column
  std::vector<ColumnState> state;  // per column
  int valid_count = 0;             // columns with state ok
  int u_min = 0, u_max = -1;       // first and last column with state ok
  int roi_v0 = 0, roi_v1 = 0;      // rows searched this frame (the ROI band's extent)
  bool from_prior = false;         // searched around the previous line (tracking) or cold
  /// The frame this line was found in (not owned; set by CenterLineExtractor::extract, empty
  /// after clear() and for lines built otherwise). Valid only while that frame's pixels are:
  /// the feature extractor reads it in the same frame for sub-pixel corner measurements
  /// (lap, butt: a face or wall seen across the columns, a segment's blurred end) that the
  /// per-column centres cannot give. Never dereferenced once the frame is gone.
  GrayView image;
  bool ok(int u) const { return state[static_cast<std::size_t>(u)] == ColumnState::ok; }
};

class CenterLineExtractor {
 public:
  /// Allocates every buffer for images up to width x height.
  CenterLineExtractor(int width, int height, const CenterLineParams& params = {});

  const CenterLineParams& params() const { return p_; }
  void set_params(const CenterLineParams& p) { p_ = p; }

  /// Finds the stripe's centre line in img. With prior == nullptr: a cold, whole-frame robust
  /// search (spatter and glare can be brighter than the stripe). With the previous frame's
  /// accepted line: searches only in a band around it and applies the prior model.
  /// Returns the number of valid columns. Never allocates, never throws.
  /// - out is (re)allocated only when out.width != img.width (its first use); pass a line
  ///   allocated for the image width to keep extract() allocation-free.
  /// - A prior of another width, or with fewer than min_piece_px valid columns, is ignored
  ///   (cold search; out.from_prior false).
  /// - An image larger than constructed for, empty, or with stride < width: 0 valid columns.
  /// - Corrupt frames: see ColumnState::corrupt (docs/extraction-centerline.md).
  int extract(const GrayView& img, const CenterLine* prior, CenterLine& out);

 private:
  // Stages (centerline.cpp); all work on the buffers below.
  bool screen_frame(const GrayView& img, int y_end, int& y_cut, bool& all_bad);
  void set_band_from_prior(const CenterLine& prior, int y_cut);
  void set_band_full(int y_cut);
  void find_candidates(const GrayView& img);
  bool best_path();
  int best_chain(int g0, int g1, float& score);
  void path_to_columns();
  void measure_columns(const GrayView& img, CenterLine& out);
  bool steger_refine(const GrayView& img, int u, float& v) const;
  void relative_width_gate(CenterLine& out);
  void prior_distance_gate(const CenterLine& prior, CenterLine& out);
  void filter_runs(const GrayView& img, CenterLine& out);
  bool line_continues(const GrayView& img, int ua, float va, float slope, int u0, int u1) const;
  bool overlapping_step(const GrayView& img, int ua, float va, float sa, int ub, float vb, float sb,
                        float contrast) const;
  void prior_angle_gate(const CenterLine& prior, CenterLine& out) const;
  void finish(CenterLine& out) const;

  CenterLineParams p_;
  int w_ = 0, h_ = 0;
  int ng_ = 0;             // column groups of the coarse search (w_ / 4)
  int ridge_d_ = 0;        // ridge response: background taken this far above and below
  int kernel_r_ = 0;       // Steger kernel radius
  int y_limit_ = 0;        // rows at and below this are not searched (a torn frame's cut)
  // Per column group: search rows [grp_lo_, grp_hi_] (lo > hi: not searched), candidates.
  std::vector<int> grp_lo_, grp_hi_;
  std::vector<int> cand_n_;
  std::vector<float> cand_v_, cand_r_;   // [group * candidates per group + k]
  std::vector<float> dp_score_;
  std::vector<int> dp_back_;
  std::vector<float> path_v_;            // per group: row of the best path, or -1
  // Per column: search rows [col_lo_, col_hi_], the path's row col_c_ (< 0: not searched),
  // the prior line (interpolated across its holes, extended at its ends) col_pv_.
  std::vector<int> col_lo_, col_hi_;
  std::vector<float> col_c_, col_pv_;
  std::vector<float> col_contrast_;      // per column: peak minus local background (fine stage)
  std::vector<int> prior_cnt_;           // prefix counts of the prior's valid columns
  std::vector<float> block_w_, block_med_;  // stripe width medians per block of columns
  std::vector<std::uint8_t> wide_;       // per column: wider than the width gate allows ...
  std::vector<float> limit_;             // ... and that limit
  // Tile buffers of the coarse search: group profiles and ridge responses, h x 16 groups.
  std::vector<std::int32_t> tile_p_, tile_r_;
  std::vector<float> column_, column_max_;  // one column's profile (fine stage), scratch
  std::vector<float> k0_, k1_, k2_;      // Steger: Gaussian, 1st and 2nd derivative kernels
  std::vector<int> run_u0_, run_u1_;     // runs of the run filter
  std::vector<std::uint8_t> run_keep_;
};

}  // namespace seamtrack::extract
