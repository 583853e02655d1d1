#pragma once
// StripeRenderer: what the laser camera sees of a Stripe, rendered into a preallocated
// hal::Image8, with the frame's ground truth.
//
// Pixel convention: integer (u, v) is the centre of pixel column u, row v (OpenCV's).
// The stripe is the 3D polyline sampled densely (projected samples < 0.5 px apart),
// projected with the lens distortion, and drawn with a Gaussian cross-section: each pixel
// takes the max over nearby polyline segments of peak * exp(-d^2 / 2 sigma^2), d = its
// distance to the segment, so the intensity ridge lies on the projected curve. Values
// above 255 saturate (flat top); ImagingParams::stripe_profile / stripe_halo change the
// cross-section (same FWHM) for the real sensor's look. Only the parts the camera sees are drawn (back-facing
// surfaces and parts behind another plate surface, with the workpiece taken locally as the
// profile extruded along the seam tangent at the seam point).
//
// Construct once at start-up: every buffer and random table is allocated there. render()
// does not allocate, is deterministic for (seed, frame index) and independent of the order
// frames are rendered in. Each effect draws from its own random stream, so turning one
// effect on does not change the others.
#include "seamtrack/core/camera_model.hpp"
#include "seamtrack/core/pose.hpp"
#include "seamtrack/hal/image.hpp"
#include "seamtrack/sim/workpiece.hpp"

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

namespace seamtrack::sim {

/// Cross-section of the stripe (the core; ImagingParams::stripe_halo adds a wide skirt).
enum class StripeProfile {
  gaussian,  // exp(-d^2 / 2 sigma^2)
  flat_top,  // super-Gaussian exp(-ln2 (d / (FWHM/2))^4): a flat core with steep flanks
};
const char* to_string(StripeProfile p);

/// Imaging parameters. Effects are 0 (off) upward; negative values count as 0.
struct ImagingParams {
  std::uint64_t seed = 1;

  // The stripe.
  double stripe_fwhm_px = 6.0;  // full width at half maximum of the Gaussian cross-section
  double peak_gray = 700.0;     // Gaussian peak in gray levels; > 255 gives a saturated top
  double background_gray = 1.0;

  // Effects.
  double pixel_noise = 0;   // std of additive Gaussian gray-level noise, every pixel
  double speckle = 0;       // log-std of the stripe's multiplicative speckle along it (0.3 ~ 30 %),
                            // plus per-pixel grain of half that inside the stripe
  double arc_glare = 0;     // 0..1: bright blob with falloff on the torch side of the image
  std::optional<Vec2> glare_center_px;  // default: the projected torch tip
  double spatter = 0;       // 0..1: ~40 blobs and ~12 streaks per frame at 1
  double reflections = 0;   // 0..1: faint ghost stripe mirrored in a groove wall / plate
  double hole_probability = 0;  // per frame: 1 or 2 missing stretches of stripe
  double hole_length_px = 60;   // mean length of a hole along the stripe (0.5x .. 1.5x)
  double jump_probability = 0;  // per frame: a stretch of stripe shifted in v
  double jump_px = 12;          // shift (0.7x .. 1.3x, either sign)
  double jump_length_px = 80;   // length of the shifted stretch along the stripe
  double corrupt_frame_ratio = 0;  // probability that the frame is garbage

  // The real sensor's look (docs/simulator.md, "What real stripes look like"). All off by
  // default: with these defaults a frame is bit-for-bit what it was without them.
  StripeProfile stripe_profile = StripeProfile::gaussian;
  double stripe_halo = 0;          // 0..0.5: share of the peak in a skirt 3x as wide (the FWHM stays stripe_fwhm_px)
  double speckle_contrast = 0;     // std/mean of the stripe's brightness along it (log-normal), on top of `speckle`
  double speckle_length_px = 6;    // its correlation length along the stripe (px)
  double speckle_grain = 0;        // std of the per-pixel multiplicative grain inside the stripe (with speckle/2 in quadrature)
  double stripe_width_variation = 0;  // log-std of the stripe's width along it, correlated over ~kWidthLengthPx
  double stripe_skew = 0;          // -0.5..0.5: half-widths (1 - k) toward -v and (1 + k) toward +v (same FWHM, the ridge stays)
  double ghost_line = 0;           // 0..1: brightness of a faint second line relative to the stripe
  double ghost_offset_px = -17;    // its offset in v from the stripe (negative: above it in the image)
  double ghost_width_px = 0;       // its FWHM; 0 = 1.6x the stripe's
};

enum class CorruptKind { none, noise, white, torn };
const char* to_string(CorruptKind k);

inline constexpr int kMaxSpatter = 96;
inline constexpr double kWidthLengthPx = 100;  // correlation length of stripe_width_variation
inline constexpr int kMaxHoles = 2;

struct SpatterMark {
  Vec2 from_px = Vec2::Zero();  // blob centre, or streak start
  Vec2 to_px = Vec2::Zero();    // streak end (= from_px for a blob)
  double radius_px = 0;         // blob radius (sigma * 2) or streak sigma
  double peak_gray = 0;         // unclipped peak; > ImagingParams::peak_gray: brighter than the stripe
  bool streak = false;
};

/// A stretch of the stripe an effect changed, by its first and last affected sample.
struct StripeStretch {
  Vec2 from_px = Vec2::Zero();
  Vec2 to_px = Vec2::Zero();
};

struct AppliedEffects {
  bool pixel_noise = false;
  bool speckle = false;
  bool arc_glare = false;
  bool reflections = false;  // a ghost line was drawn (some mirrored part was visible)
  bool ghost_line = false;   // the faint second line (ImagingParams::ghost_line) was drawn
  int spatter_blobs = 0;
  int spatter_streaks = 0;
  int holes = 0;
  bool jump = false;
};

/// Ground truth of one frame. seam_px and features_px are pure projections (with
/// distortion) of the 3D truth, also where the stripe is hidden or the frame corrupt.
struct FrameTruth {
  std::uint64_t frame_index = 0;
  /// Which of the cell's workpieces the frame shows (0: Scenario::workpiece, k: more_workpieces[k - 1]).
  int workpiece = 0;
  /// The laser plane crosses the seam within [0, length] and seam_px lies in the image.
  bool visible = false;
  StripeStatus stripe_status = StripeStatus::no_intersection;
  bool seam_projects = false;  // the seam point is in front of the camera
  Vec2 seam_px = Vec2::Zero();
  Vec3 seam_base_mm = Vec3::Zero();
  double s_mm = 0;  // arc length at the seam point
  Features2 features_px;
  Features3 features_base_mm;
  bool corrupt = false;
  CorruptKind corrupt_kind = CorruptKind::none;
  AppliedEffects effects;
  int stripe_samples_drawn = 0;    // visible stripe samples drawn
  int stripe_samples_hidden = 0;   // samples hidden by occlusion, back faces or the field of view
  std::array<SpatterMark, kMaxSpatter> spatter{};
  int spatter_count = 0;
  std::array<StripeStretch, kMaxHoles> holes{};
  StripeStretch jump{};
  double jump_shift_px = 0;  // v shift of the jumped stretch
  Vec2 glare_center_px = Vec2::Zero();
};

class StripeRenderer {
 public:
  /// Allocates everything (about 14 MB of tables and buffers for 1536x1024).
  StripeRenderer(const CameraModel& camera, int width_px, int height_px,
                 const ImagingParams& params = {});

  /// Replaces the parameters (rescales the noise tables; no allocation).
  void set_params(const ImagingParams& params);
  const ImagingParams& params() const { return p_; }

  /// Whether the arc's light (arc_glare and spatter) is drawn in the next frames: a simulated
  /// cell turns it off while its welder's arc is off (default on).
  void set_arc_light(bool on) noexcept { arc_light_ = on; }
  bool arc_light() const noexcept { return arc_light_; }
  /// The exposure relative to the one the scenario's gray levels are for (1): every light in
  /// the frame (the stripe, the plates' background, glare, spatter, reflections) scales with
  /// it before the 8-bit clip; the pixel noise (read noise) does not. 1 renders exactly what
  /// it rendered without it. Clamped to [1/64, 16].
  void set_light_gain(double gain) noexcept;
  double light_gain() const noexcept { return gain_; }
  /// Only rows [first_row, first_row + rows) of the image are written (the simulated camera's
  /// ROI band: a 1536x256 ROI at 1000 frames/s composes a quarter of the pixels); the others
  /// keep what they held. rows <= 0: every row (the default). The truth is unchanged.
  void set_row_window(int first_row, int rows) noexcept;
  const CameraModel& camera() const { return cam_; }
  int width() const { return w_; }
  int height() const { return h_; }

  /// Renders frame `frame_index` of the stripe seen from base_T_camera into out, which
  /// must be width() x height() (throws std::invalid_argument otherwise: a programming
  /// error). torch_tip_base_mm places the arc glare and spatter (default: 50 mm behind the
  /// seam point along -T).
  void render(const Stripe& stripe, const Transform& base_T_camera, std::uint64_t frame_index,
              hal::Image8& out, FrameTruth& truth,
              const std::optional<Vec3>& torch_tip_base_mm = std::nullopt);

  /// The truth part of render() alone (projections of the 3D truth), no image.
  void project_truth(const Stripe& stripe, const Transform& base_T_camera,
                     std::uint64_t frame_index, FrameTruth& truth) const;

  /// Overwrites `out` (the sensor size) with a garbage frame (the corrupt-frame noise kind).
  void garbage_frame(std::uint64_t frame_index, hal::Image8& out) { corrupt_frame(CorruptKind::noise, frame_index, out); }

 private:
  struct Sample {
    float u, v, amp, arc;
    std::uint32_t flags;
    float wf;  // the stripe's width here relative to the polyline's (stripe_width_variation)
  };
  int build_stripe_samples(const Stripe& stripe, const Transform& camera_T_base,
                           const Vec2& cam_section, FrameTruth& truth);
  int build_ghost_samples(const Stripe& stripe, const MirrorPair& m,
                          const Transform& camera_T_base, const Vec2& cam_section);
  bool project_sample(const Transform& camera_T_base, const Vec3& p_base, Vec2& uv) const;
  void raster_polyline(const Sample* s, int n, float sigma);
  void use_stripe_profile(bool on);  // raster with the stripe's profile (on) or the Gaussian (off)
  void rebuild_profile_table();
  void raster_segment(const Sample& a, const Sample& b, float inv2s2, float radius);
  void raster_disk(float u, float v, float amp, float inv2s2, float radius);
  void draw_spatter(const Vec2& glare_center, FrameTruth& truth);
  void compose(std::uint64_t frame_index, hal::Image8& out, bool glare);
  void corrupt_frame(CorruptKind kind, std::uint64_t frame_index, hal::Image8& out);
  void rebuild_scaled_tables();

  CameraModel cam_;
  int w_ = 0, h_ = 0;
  ImagingParams p_{};
  double max_r2_ = 0;  // undistorted normalized r^2 beyond which samples are not projected

  std::vector<float> unit_noise_;     // N(0, 1), fixed seed
  std::vector<std::int16_t> noise_;   // unit_noise_ * pixel_noise, in 1/32 gray
  std::vector<std::int16_t> grain_;   // unit_noise_ * speckle / 2, in 1/1024
  std::vector<float> speckle_table_;  // smoothed N(0, 1) along the stripe
  std::vector<std::uint8_t> garbage_;  // uniform bytes (corrupt frames)
  std::vector<float> lut_;             // exp(-q), q in [0, kLutQMax)
  std::vector<float> profile_lut_;     // the stripe's profile (flat top, halo) by q = d^2 / 2 sigma^2
  float profile_qmax_ = 0;             // profile_lut_ covers q in [0, profile_qmax_)
  bool custom_profile_ = false;        // the stripe is drawn with profile_lut_, not lut_
  const float* cur_lut_ = nullptr;     // the table raster_* use now (lut_ or profile_lut_)
  float cur_qmax_ = 0, cur_lut_scale_ = 0;
  float cur_fa_ = 1, cur_fb_ = 1;      // factors on 1 / 2 sigma^2 toward -v and +v (stripe_skew)
  int cur_lut_n_ = 0;
  bool arc_light_ = true;
  double gain_ = 1.0;
  int win_lo_ = 0, win_hi_ = 1 << 30;  // rows composed (set_row_window)
  std::int32_t gain_q10_ = 1024;  // gain_ in 1/1024
  std::vector<std::uint16_t> sig_;     // stripe + spatter signal, 1/32 gray
  std::vector<int> row_lo_, row_hi_;   // per row: the columns sig_ holds non-zero values in
  std::vector<std::int32_t> acc_;      // one row of the composition
  std::vector<float> glare_col_a_, glare_col_b_, glare_row_a_, glare_row_b_;
  std::vector<Sample> samples_;
  float glare_amp_a_ = 0, glare_amp_b_ = 0;
};

}  // namespace seamtrack::sim
