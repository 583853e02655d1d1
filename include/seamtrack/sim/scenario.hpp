#pragma once
// A simulation scenario: the workpiece the simulated cell welds, how its images are
// disturbed, where the torch starts and which faults are scripted. YAML, validated with the
// same clear errors as a cell config ("file:line: key.path: what is wrong (expected ...)").
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/config/schema_reader.hpp"
#include "seamtrack/core/pose.hpp"
#include "seamtrack/sim/faults.hpp"
#include "seamtrack/sim/renderer.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace seamtrack::sim {

struct WorkpieceSpec {
  config::JointType joint = config::JointType::v_groove;
  double groove_angle_rad = 0;  // v_groove: included groove angle; fillet: angle between the plates
  double root_gap_mm = 0;       // v_groove, butt
  double thickness_mm = 0;      // v_groove, butt: plate; lap: top plate
  double hi_lo_mm = 0;          // v_groove: the +B plate this much higher (JointSpec::hi_lo_mm)
  double plate_width_mm = 40;   // half-width of the plates either side of the seam
  Vec3 up{0, 0, 1};             // base-frame direction out of the material, toward the torch
  std::vector<Vec3> seam_points_mm;  // base frame, >= 2 points, a cubic spline through them
};

/// imaging.realism: a set of defaults for the imaging keys (keys given in the file win).
enum class ImagingPreset {
  none,         // the defaults below
  real_sensor,  // stripes whose statistics match the real sensor's images (docs/simulator.md)
};
const char* to_string(ImagingPreset p);

/// When the arc's light (glare and spatter) is in the images: only while the simulated
/// welder's arc burns (as on a real cell: before ignition the camera sees the laser alone), or
/// in every frame (the arc's light without an arc, e.g. to test the eye while approaching).
enum class ArcLight { with_arc, always };
const char* to_string(ArcLight a);

struct ImagingSpec {
  ImagingPreset realism = ImagingPreset::none;
  double spatter = 0;              // 0 none .. 1 heavy
  double arc_glare = 0;            // 0 .. 1
  ArcLight arc_light = ArcLight::with_arc;  // when glare and spatter are seen
  double corrupt_frame_ratio = 0;  // probability that a frame is garbage
  double pixel_noise = 0;          // additive gray-level std
  double speckle = 0.1;            // multiplicative laser speckle along the stripe, 0 .. 1
  double reflections = 0;          // ghost lines in the groove, 0 .. 1
  double holes = 0;                // probability per frame of a missing stretch of stripe
  double jumps = 0;                // probability per frame of a shifted stretch of stripe
  double stripe_width_px = 0;      // FWHM of the stripe; 0 = the cell's camera.sim.stripe_width_px
  double peak_gray = 320;          // above 255 saturates the stripe's core
  double background_gray = 6;      // mean gray of the unlit plates
  // The real sensor's look (off by default; see ImagingParams).
  StripeProfile stripe_profile = StripeProfile::gaussian;
  double stripe_halo = 0;          // share of the peak in a skirt 3x as wide, 0 .. 0.5
  double stripe_width_variation = 0;  // log-std of the width along the stripe, 0 .. 0.5
  double stripe_skew = 0;          // half-widths (1 - k) above, (1 + k) below the ridge, -0.5 .. 0.5
  double speckle_contrast = 0;     // std/mean of the brightness along the stripe, 0 .. 1
  double speckle_length_px = 6;    // its correlation length along the stripe
  double speckle_grain = 0;        // per-pixel multiplicative grain std inside the stripe, 0 .. 1
  double ghost_line = 0;           // relative brightness of a faint second line, 0 .. 1
  double ghost_offset_px = -17;    // its offset in v (negative: above the stripe)
  double ghost_width_px = 0;       // its FWHM; 0 = 1.6x the stripe's
};

/// The imaging keys' values of a preset (ImagingSpec{} for none).
ImagingSpec imaging_preset(ImagingPreset p);

/// How far before the point where the camera first sees the seam's start the torch is placed
/// by default: room for the pipeline's latency (Pauta's half window, the path fit) at any
/// frame rate the cell accepts, at the travel speed.
inline constexpr double kStartMarginMm = 35.0;

struct StartSpec {
  Vec3 start_offset_mm = Vec3::Zero();  // torch start error relative to the true seam start (base frame)
  /// Arc length along the seam where the torch starts; empty: before the seam's start by the
  /// laser's look-ahead at the working pitch plus kStartMarginMm (SimCell::start_pose), so the
  /// camera sees the start before the torch reaches it and the arc goes on there.
  std::optional<double> start_s_mm;
};

struct Scenario {
  std::string source_file;
  std::uint64_t seed = 1;
  double duration_s = 20;  // simulated time limit
  WorkpieceSpec workpiece;
  /// More seams in the same cell (a multi-weld workpiece: a stiffened panel's fillet welds).
  /// The camera sees the one whose seam is nearest the laser line; the torch starts on
  /// `workpiece`. Scenario key more_workpieces (each with workpiece's keys and joint).
  std::vector<WorkpieceSpec> more_workpieces;
  ImagingSpec imaging;
  StartSpec robot;
  std::vector<Fault> faults;
};

struct ScenarioLoad {
  std::optional<Scenario> scenario;          // set only when errors is empty
  std::vector<config::ConfigError> errors;   // every error of the file
  bool unreadable = false;                   // missing or unreadable file
  bool ok() const { return scenario.has_value() && errors.empty(); }
};

/// Every key a scenario file may hold (the loader reads through it; docs are checked against it).
const config::Schema& scenario_schema();

/// Never throws for bad content.
ScenarioLoad load_scenario(const std::string& path);
ScenarioLoad parse_scenario(const std::string& yaml_text, const std::string& file_name);

}  // namespace seamtrack::sim
