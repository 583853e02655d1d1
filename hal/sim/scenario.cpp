// Simulator scenarios: YAML -> Scenario, read through the shared schema reader
// (seamtrack/config/schema_reader.hpp), so a scenario file gets the same errors as a cell
// config: "file:line: key.path: what is wrong (expected ...)", all of them at once.
//
// The schema below is the documentation: the scenario key tables in docs/simulator.md are
// checked against it by a unit test.
#include "seamtrack/sim/scenario.hpp"

#include "seamtrack/config/schema_reader.hpp"
#include "seamtrack/sim/seam_curve.hpp"
#include "seamtrack/sim/workpiece.hpp"

#include <array>
#include <cmath>
#include <numbers>
#include <string>
#include <utility>

namespace seamtrack::sim {

namespace {

using config::JointType;
using config::MapReader;

constexpr double kDeg = std::numbers::pi / 180.0;

constexpr std::array all_fault_types{FaultType::camera_stall, FaultType::camera_disconnect,
                                     FaultType::robot_deviation, FaultType::robot_link_loss,
                                     FaultType::arc_fault, FaultType::camera_garbage,
                                     FaultType::thread_stall};
constexpr std::array all_stall_threads{StallThread::capture, StallThread::extraction, StallThread::planner,
                                       StallThread::motion, StallThread::supervisor};
constexpr std::array all_presets{ImagingPreset::none, ImagingPreset::real_sensor};
constexpr std::array all_profiles{StripeProfile::gaussian, StripeProfile::flat_top};
constexpr std::array all_arc_lights{ArcLight::with_arc, ArcLight::always};

/// Consecutive seam points closer than this are a mistake (SeamCurve itself needs 1e-6 mm).
constexpr double kMinPointDistanceMm = 1e-3;
/// The seam may not run along "up": sin of the angle between them at least this (the same
/// limit as Workpiece).
constexpr double kMinSinToUp = 0.05;

struct AngleRange {
  double lo_deg, hi_deg, default_deg;
};

/// The groove angle's range and default by joint type; nullopt when it does not apply.
std::optional<AngleRange> groove_angle_range(JointType t) {
  switch (t) {
    case JointType::v_groove: return AngleRange{20, 150, 60};
    case JointType::fillet: return AngleRange{30, 170, 90};
    case JointType::lap:
    case JointType::butt: return std::nullopt;
  }
  return std::nullopt;
}

bool has_root_gap(JointType t) { return t == JointType::v_groove || t == JointType::butt; }
bool has_thickness(JointType t) { return t != JointType::fillet; }
double default_root_gap_mm(JointType t) { return t == JointType::butt ? 1.0 : 0.0; }

config::Schema build_schema() {
  config::SchemaBuilder t;
  t.top_level_expectation("a mapping with at least the section workpiece");

  t.integer("seed", "", 0, 4294967295.0,
            "Seed of every random effect (noise, spatter, corrupt frames, robot pose noise): the "
            "same seed gives the same run.")
      .def("1");
  t.number("duration_s", "s", 0.1, 86400, "Simulated time limit of the run.").def("20");

  // ---- workpiece (and each of more_workpieces) ----
  const auto workpiece_keys = [&t](const std::string& pre) {
    t.choice(pre + "joint", config::names_of(config::all_joint_types),
             "Joint geometry of the two plates.")
        .required()
        .noun("joint type");
    t.number(pre + "groove_angle_deg", "deg", 20, 170,
             "v_groove: included angle of the V; fillet: angle between the two plates. Not for "
             "lap and butt.")
        .def_note("60 (v_groove), 90 (fillet)")
        .range_note("20 … 150 (v_groove), 30 … 170 (fillet)");
    t.number(pre + "root_gap_mm", "mm", 0, 10,
             "Gap between the plates at the root; v_groove and butt only (butt: less than 10).")
        .def_note("0 (v_groove), 1 (butt)");
    t.number(pre + "thickness_mm", "mm", 0.5, 50,
             "Plate thickness (v_groove, butt) or the top sheet's (lap); not for fillet.")
        .def("5");
    t.number(pre + "hi_lo_mm", "mm", -20, 20,
             "v_groove: hi-lo misalignment, the +B plate (the simulator's _r side) this much higher "
             "than the -B plate, each moved by half of it (the seam point stays on the seam); "
             "|hi_lo_mm| less than thickness_mm.")
        .def("0");
    t.number(pre + "plate_width_mm", "mm", 5, 200,
             "Width of each plate either side of the seam; wider than the groove's top half-width "
             "(v_groove), more than 5 (the feature points' distance) otherwise.")
        .def("40");
    t.vec3(pre + "up", "",
           "Base-frame direction out of the material toward the torch; non-zero, not along the "
           "seam (any length).")
        .def("[0, 0, 1]");
    t.map(pre + "seam", "The seam: a cubic spline through the given points.").required();
    t.vec3(pre + "seam.points_mm", "mm", -10000, 10000,
           "Base-frame points [x, y, z] the seam passes through, in order; at least 2, "
           "consecutive points at least 0.001 mm apart.")
        .sequence(2)
        .required();
  };
  t.map("workpiece", "The parts to be welded: the joint and the seam it runs along.").required();
  workpiece_keys("workpiece.");
  t.map("more_workpieces",
        "More seams in the same cell (a multi-weld workpiece, e.g. a stiffened panel's fillet welds), each "
        "with the keys of workpiece and the cell's joint type. The camera sees the seam nearest its laser "
        "line; the torch starts on workpiece.")
      .sequence()
      .def_note("none");
  workpiece_keys("more_workpieces[].");

  // ---- imaging ----
  t.map("imaging", "How the camera's images are disturbed.").def_note("defaults");
  t.number("imaging.spatter", "", 0, 1, "Welding spatter: 0 none … 1 heavy.").def("0");
  t.number("imaging.arc_glare", "", 0, 1, "Glare of the arc: 0 none … 1 strong.").def("0");
  t.choice("imaging.arc_light", config::names_of(all_arc_lights),
           "When spatter and arc_glare are in the images: with_arc, only while the simulated "
           "welder's arc burns (as on a real cell, where the camera sees the laser alone before "
           "ignition), or always, in every frame.")
      .def("with_arc")
      .noun("arc light");
  t.number("imaging.corrupt_frame_ratio", "", 0, 1, "Probability that a frame is garbage.")
      .def("0");
  t.number("imaging.pixel_noise", "", 0, 50, "Standard deviation of the additive gray-level noise.")
      .def("0");
  t.number("imaging.speckle", "", 0, 1, "Multiplicative laser speckle along the stripe.").def("0.1");
  t.number("imaging.reflections", "", 0, 1, "Ghost lines mirrored in the groove's faces.").def("0");
  t.number("imaging.holes", "", 0, 1, "Probability per frame of a missing stretch of stripe.")
      .def("0");
  t.number("imaging.jumps", "", 0, 1, "Probability per frame of a shifted stretch of stripe.")
      .def("0");
  t.number("imaging.stripe_width_px", "px", 0, 40,
           "Width (FWHM) of the stripe; 0 takes the cell's camera.sim.stripe_width_px.")
      .def("0")
      .range_note("0 (the cell's) or 1 … 40");
  t.number("imaging.peak_gray", "", 50, 2000,
           "Gray level of the stripe's core; above 255 it saturates.")
      .def("320");
  // (background_gray stays the last key: the unknown-key message lists them in order.)
  t.choice("imaging.realism", config::names_of(all_presets),
           "A set of defaults for the other imaging keys (keys given in the file win): none, or "
           "real_sensor, stripes whose statistics match the real sensor's images (see \"What real "
           "stripes look like\").")
      .def("none")
      .noun("preset");
  t.choice("imaging.stripe_profile", config::names_of(all_profiles),
           "Cross-section of the stripe's core: gaussian, or flat_top (super-Gaussian of order 4: a "
           "flat core with steep flanks); the FWHM stays stripe_width_px.")
      .def("gaussian")
      .noun("stripe profile");
  t.number("imaging.stripe_halo", "", 0, 0.5,
           "Share of the stripe's peak in a skirt 3 times as wide as the core (scattered light); the "
           "FWHM stays stripe_width_px.")
      .def("0");
  t.number("imaging.stripe_width_variation", "", 0, 0.5,
           "Variation of the stripe's width along it: log-std of a width factor correlated over "
           "about 100 px of stripe.")
      .def("0");
  t.number("imaging.stripe_skew", "", -0.5, 0.5,
           "Asymmetric cross-section: the half-widths are (1 - skew) above the ridge (toward -v) and "
           "(1 + skew) below it (toward +v); the FWHM stays and the ridge stays on the line.")
      .def("0");
  t.number("imaging.speckle_contrast", "", 0, 1,
           "Speckle along the stripe: std / mean of its brightness (log-normal), correlated over "
           "speckle_length_px; on top of speckle.")
      .def("0");
  t.number("imaging.speckle_length_px", "px", 0.5, 200,
           "Correlation length (1/e) of speckle_contrast's speckle along the stripe.")
      .def("6");
  t.number("imaging.speckle_grain", "", 0, 1,
           "Standard deviation of the per-pixel multiplicative grain inside the stripe (adds in "
           "quadrature to the speckle / 2 that speckle gives).")
      .def("0");
  t.number("imaging.ghost_line", "", 0, 1,
           "A faint second line (a reflection): its brightness relative to the stripe; 0 none.")
      .def("0");
  t.number("imaging.ghost_offset_px", "px", -200, 200,
           "Offset of the ghost line from the stripe in v (negative: above it); at least 2 px "
           "either way when ghost_line is on.")
      .def("-17");
  t.number("imaging.ghost_width_px", "px", 0, 60,
           "Width (FWHM) of the ghost line; 0 takes 1.6 times the stripe's.")
      .def("0")
      .range_note("0 (1.6 × the stripe's) or 1 … 60");
  t.number("imaging.background_gray", "", 0, 100, "Mean gray level of the unlit plates.").def("6");

  // ---- robot ----
  t.map("robot", "Where the torch starts.").def_note("defaults");
  t.vec3("robot.start_offset_mm", "mm", -50, 50,
         "Error of the torch's start position, base frame: from the working position (on the seam "
         "normal at tracking.pitch_mm above the seam start).")
      .def("[0, 0, 0]");
  t.number("robot.start_s_mm", "mm", 0, 100000,
           "Arc length along the seam where the torch starts; less than the seam's length. Without "
           "it the torch starts before the seam, by the laser's look-ahead at the working pitch plus "
           "35 mm, and the arc goes on where the torch reaches the seam's start as the camera "
           "measured it.")
      .def_note("before the seam's start");

  // ---- faults ----
  t.map("faults", "Scripted faults, in any order.").sequence().def_note("none");
  t.number("faults[].at_s", "s", 0, 86400, "When the fault starts; at most duration_s.")
      .required();
  t.choice("faults[].type", config::names_of(all_fault_types),
           "camera_stall (frames stop), camera_disconnect, robot_deviation (the pose jumps by "
           "mm), robot_link_loss, arc_fault (the welder reports a fault), camera_garbage (frames "
           "keep coming but are noise), thread_stall (a pipeline thread stops; see thread).")
      .required()
      .noun("fault type");
  t.number("faults[].duration_s", "s", 0, 86400, "How long it lasts; 0 = until the end of the run.")
      .def("0");
  t.number("faults[].mm", "mm", 0.01, 500,
           "Size of the jump off the commanded path; robot_deviation only.")
      .required_when("type is robot_deviation");
  t.choice("faults[].thread", config::names_of(all_stall_threads),
           "The thread that stops; thread_stall only.")
      .required_when("type is thread_stall")
      .noun("thread");

  return std::move(t).build("scenario");
}

class Loader {
 public:
  explicit Loader(config::Context& ctx) : ctx_(&ctx) {}

  Scenario run(MapReader& root) {
    Scenario s;
    if (const auto seed = root.integer64("seed")) s.seed = static_cast<std::uint64_t>(*seed);
    const auto duration = root.number("duration_s");
    if (duration) s.duration_s = *duration;
    std::optional<double> seam_length;
    if (auto w = root.mapping("workpiece")) {
      seam_length = read_workpiece(*w, s.workpiece);
      w->finish();
    }
    for (MapReader& m : root.mappings("more_workpieces")) {
      WorkpieceSpec w;
      if (read_workpiece(m, w)) {
        if (seam_length && w.joint != s.workpiece.joint) {
          m.error("joint", config::quote(config::to_string(w.joint)) + " is not the joint of workpiece (expected " +
                               config::quote(config::to_string(s.workpiece.joint)) +
                               ": the cell's extractor is set for one joint type)");
        } else {
          s.more_workpieces.push_back(std::move(w));
        }
      }
      m.finish();
    }
    if (auto im = root.mapping("imaging")) {
      read_imaging(*im, s.imaging);
      im->finish();
    }
    if (auto r = root.mapping("robot")) {
      read_robot(*r, s.robot, seam_length);
      r->finish();
    }
    for (MapReader& f : root.mappings("faults")) {
      s.faults.push_back(read_fault(f, duration));
      f.finish();
    }
    return s;
  }

 private:
  /// Returns the seam's length when the whole workpiece is valid.
  std::optional<double> read_workpiece(MapReader& r, WorkpieceSpec& w) {
    const std::size_t errors_before = ctx_->error_count();
    const auto joint = r.choice("joint", config::all_joint_types);
    const auto angle = r.number("groove_angle_deg");
    const auto gap = r.number("root_gap_mm");
    const auto thickness = r.number("thickness_mm");
    const auto hi_lo = r.number("hi_lo_mm");
    const auto width = r.number("plate_width_mm");
    auto up = r.vec3("up");
    if (up && !(up->norm() > 1e-9)) {
      r.error("up", config::format_vec3(*up) + " is not a direction (expected a non-zero vector)");
      up.reset();
    }
    if (up) w.up = *up;
    if (width) w.plate_width_mm = *width;

    std::optional<std::vector<Vec3>> points;
    std::string points_path;
    int points_line = 0;
    if (auto seam = r.mapping("seam")) {
      points = seam->vec3_list("points_mm");
      points_path = seam->path("points_mm");
      points_line = seam->line("points_mm");
      if (points && !check_points(*seam, *points, up)) points.reset();
      seam->finish();
    }
    if (points) w.seam_points_mm = *points;

    if (joint) {
      w.joint = *joint;
      const std::string jt = config::quote(config::to_string(*joint));
      if (const auto range = groove_angle_range(*joint)) {
        if (angle) {
          const double deg = *angle / kDeg;
          if (deg < range->lo_deg || deg > range->hi_deg)
            r.error("groove_angle_deg",
                    config::format_short(deg) + " is out of range for joint type " + jt +
                        " (expected " + config::format_number(range->lo_deg) + " … " +
                        config::format_number(range->hi_deg) + ")");
          else
            w.groove_angle_rad = *angle;
        } else if (!r.has("groove_angle_deg")) {
          w.groove_angle_rad = range->default_deg * kDeg;
        }
      } else {
        if (r.has("groove_angle_deg"))
          r.error("groove_angle_deg", "does not apply to joint type " + jt +
                                          " (expected it only with v_groove or fillet)");
        w.groove_angle_rad = 0;
      }
      if (has_root_gap(*joint)) {
        w.root_gap_mm = gap ? *gap : default_root_gap_mm(*joint);
      } else {
        if (r.has("root_gap_mm"))
          r.error("root_gap_mm", "does not apply to joint type " + jt +
                                     " (expected it only with v_groove or butt)");
        w.root_gap_mm = 0;
      }
      if (has_thickness(*joint)) {
        if (thickness) w.thickness_mm = *thickness;
      } else {
        if (r.has("thickness_mm"))
          r.error("thickness_mm", "does not apply to joint type " + jt +
                                      " (expected it only with v_groove, butt or lap)");
        w.thickness_mm = 0;
      }
      if (*joint == JointType::v_groove) {
        if (hi_lo) w.hi_lo_mm = *hi_lo;
      } else if (r.has("hi_lo_mm")) {
        r.error("hi_lo_mm", "does not apply to joint type " + jt + " (expected it only with v_groove)");
      }
    }
    if (ctx_->error_count() != errors_before || !joint || !width || !up || !points)
      return std::nullopt;

    // Checks across keys, on valid values only.
    const double feature_mm = JointSpec{}.feature_distance_mm;
    if (w.joint == JointType::v_groove && !(std::abs(w.hi_lo_mm) < w.thickness_mm))
      r.error("hi_lo_mm", config::format_short(w.hi_lo_mm) +
                              " mm is too large for the plate (expected |hi_lo_mm| less than thickness_mm = " +
                              config::format_short(w.thickness_mm) + " mm)");
    if (w.joint == JointType::v_groove) {
      const double top = w.root_gap_mm / 2 + w.thickness_mm * std::tan(w.groove_angle_rad / 2);
      if (!(w.plate_width_mm > top))
        r.error("plate_width_mm",
                config::format_short(w.plate_width_mm) +
                    " mm is not wider than the groove's half-width at the top (expected more than "
                    "root_gap_mm / 2 + thickness_mm · tan(groove_angle_deg / 2) = " +
                    config::format_short(top) + " mm)");
    } else if (!(w.plate_width_mm > feature_mm)) {
      r.error("plate_width_mm", config::format_short(w.plate_width_mm) +
                                    " mm leaves no room for the feature points (expected more "
                                    "than " + config::format_short(feature_mm) +
                                    " mm: they lie that far from the seam)");
    }
    if (w.joint == JointType::butt && !(w.root_gap_mm / 2 < feature_mm))
      r.error("root_gap_mm", config::format_short(w.root_gap_mm) +
                                 " mm is too wide for a butt joint (expected less than " +
                                 config::format_short(2 * feature_mm) +
                                 " mm: the feature points lie " + config::format_short(feature_mm) +
                                 " mm from the seam, beyond half the gap)");
    if (ctx_->error_count() != errors_before) return std::nullopt;

    // What the simulator will build must build: the spline can still turn along "up".
    SeamCurveResult curve = SeamCurve::create(w.seam_points_mm);
    if (!curve.ok()) {
      ctx_->error(points_line, points_path, curve.error + " (expected points a seam can pass through)");
      return std::nullopt;
    }
    const double length = curve.curve->length();
    JointSpec js;
    js.type = w.joint;
    js.groove_angle_rad = w.groove_angle_rad;
    js.root_gap_mm = w.root_gap_mm;
    js.thickness_mm = w.thickness_mm;
    js.hi_lo_mm = w.hi_lo_mm;
    js.plate_half_width_mm = w.plate_width_mm;
    const WorkpieceResult wp = Workpiece::create(std::move(*curve.curve), js, w.up);
    if (!wp.ok()) {
      ctx_->error(points_line, points_path,
                  "the workpiece cannot be built: " + wp.error +
                      " (expected a seam and workpiece.up the simulator can use)");
      return std::nullopt;
    }
    return length;
  }

  /// Consecutive points apart, no segment along "up". False after reporting a problem.
  bool check_points(MapReader& seam, const std::vector<Vec3>& pts, const std::optional<Vec3>& up) {
    bool ok = true;
    for (std::size_t i = 1; i < pts.size(); ++i) {
      const Vec3 d = pts[i] - pts[i - 1];
      const double dist = d.norm();
      const std::string before = seam.item_path("points_mm", i - 1);
      if (dist < kMinPointDistanceMm) {
        seam.item_error("points_mm", i,
                        config::format_vec3(pts[i]) +
                            (dist == 0 ? " repeats " + before
                                       : " is only " + config::format_short(dist) + " mm from " +
                                             before) +
                            " (expected consecutive points at least 0.001 mm apart)");
        ok = false;
        continue;
      }
      if (up && d.cross(up->normalized()).norm() / dist < kMinSinToUp) {
        seam.item_error("points_mm", i,
                        "the seam from " + before + " to here runs along workpiece.up = " +
                            config::format_vec3(*up) +
                            " (expected a seam across the up vector; the plates' normal is "
                            "taken from it)");
        ok = false;
      }
    }
    return ok;
  }

  void read_imaging(MapReader& r, ImagingSpec& im) {
    // The preset first: it sets the defaults the other keys override (then a key counts only
    // when it is in the file: the reader gives the schema's default for a missing one).
    const bool preset_given = r.has("realism");
    if (const auto preset = r.choice("realism", all_presets)) im = imaging_preset(*preset);
    const auto given = [&](const char* key) { return !preset_given || r.has(key); };
    const auto number = [&](const char* key) {
      const auto v = r.number(key);  // every key is read, given or not
      return given(key) ? v : std::nullopt;
    };
    if (const auto prof = r.choice("stripe_profile", all_profiles); prof && given("stripe_profile"))
      im.stripe_profile = *prof;
    if (const auto light = r.choice("arc_light", all_arc_lights); light && given("arc_light"))
      im.arc_light = *light;
    const std::pair<const char*, double*> fields[] = {
        {"spatter", &im.spatter},
        {"arc_glare", &im.arc_glare},
        {"corrupt_frame_ratio", &im.corrupt_frame_ratio},
        {"pixel_noise", &im.pixel_noise},
        {"speckle", &im.speckle},
        {"reflections", &im.reflections},
        {"holes", &im.holes},
        {"jumps", &im.jumps},
        {"peak_gray", &im.peak_gray},
        {"background_gray", &im.background_gray},
        {"stripe_halo", &im.stripe_halo},
        {"stripe_width_variation", &im.stripe_width_variation},
        {"stripe_skew", &im.stripe_skew},
        {"speckle_contrast", &im.speckle_contrast},
        {"speckle_length_px", &im.speckle_length_px},
        {"speckle_grain", &im.speckle_grain},
    };
    for (const auto& [key, field] : fields)
      if (const auto v = number(key)) *field = *v;
    if (const auto ghost = number("ghost_line")) im.ghost_line = *ghost;
    if (const auto off = number("ghost_offset_px")) {
      if (im.ghost_line > 0 && std::abs(*off) < 2)
        r.error("ghost_offset_px", config::format_short(*off) +
                                       " px puts the ghost line on the stripe (expected at least 2 px "
                                       "either way when ghost_line is on)");
      else
        im.ghost_offset_px = *off;
    }
    if (const auto gw = number("ghost_width_px")) {
      if (*gw > 0 && *gw < 1)
        r.error("ghost_width_px", config::format_short(*gw) +
                                      " is out of range (expected 0 (1.6 × the stripe's) or 1 … 60)");
      else
        im.ghost_width_px = *gw;
    }
    if (const auto w = number("stripe_width_px")) {
      if (*w > 0 && *w < 1)
        r.error("stripe_width_px", config::format_short(*w) +
                                       " is out of range (expected 0 (the cell's) or 1 … 40)");
      else
        im.stripe_width_px = *w;
    }
  }

  void read_robot(MapReader& r, StartSpec& st, const std::optional<double>& seam_length) {
    if (const auto off = r.vec3("start_offset_mm")) st.start_offset_mm = *off;
    if (const auto s = r.number("start_s_mm")) {
      if (seam_length && *s >= *seam_length)
        r.error("start_s_mm", config::format_short(*s) +
                                  " mm is not before the end of the seam (expected less than its "
                                  "length, " + config::format_short(*seam_length) + " mm)");
      else
        st.start_s_mm = *s;
    }
  }

  Fault read_fault(MapReader& f, const std::optional<double>& run_duration) {
    Fault x;
    const auto type = f.choice("type", all_fault_types);
    const auto at = f.number("at_s");
    const auto duration = f.number("duration_s");
    const auto mm = f.number("mm");
    const auto thread = f.choice("thread", all_stall_threads);
    if (type) x.type = *type;
    if (at) {
      x.at_s = *at;
      if (run_duration && *at > *run_duration)
        f.error("at_s", config::format_short(*at) +
                            " s is after the end of the run (expected at most duration_s = " +
                            config::format_short(*run_duration) + " s)");
    }
    if (duration) x.duration_s = *duration;
    if (type) {
      if (*type == FaultType::robot_deviation) {
        if (!f.has("mm"))
          f.missing("mm");
        else if (mm)
          x.mm = *mm;
      } else if (f.has("mm")) {
        f.error("mm", std::string("does not apply to fault type ") +
                          config::quote(to_string(*type)) +
                          " (expected it only with type robot_deviation)");
      }
      if (*type == FaultType::thread_stall) {
        if (!f.has("thread"))
          f.missing("thread");
        else if (thread)
          x.thread = *thread;
      } else if (f.has("thread")) {
        f.error("thread", std::string("does not apply to fault type ") +
                              config::quote(to_string(*type)) +
                              " (expected it only with type thread_stall)");
      }
    }
    return x;
  }

  config::Context* ctx_;
};

}  // namespace

const char* to_string(ImagingPreset p) {
  switch (p) {
    case ImagingPreset::none: return "none";
    case ImagingPreset::real_sensor: return "real_sensor";
  }
  return "?";
}

const char* to_string(ArcLight a) {
  switch (a) {
    case ArcLight::with_arc: return "with_arc";
    case ArcLight::always: return "always";
  }
  return "?";
}

ImagingSpec imaging_preset(ImagingPreset p) {
  ImagingSpec im;
  im.realism = p;
  if (p == ImagingPreset::real_sensor) {
    // Fitted to the 13 real images (docs/simulator.md, "What real stripes look like";
    // tests/unit/test_sim_realism.cpp checks the rendered statistics against them).
    im.stripe_width_px = 10.5;
    im.peak_gray = 200;  // with the grain about 40 % of the columns touch 255, in short stretches
    im.background_gray = 0.3;
    im.pixel_noise = 0.6;
    im.speckle = 0;
    im.stripe_profile = StripeProfile::flat_top;
    im.stripe_halo = 0.08;
    im.stripe_width_variation = 0.15;
    im.stripe_skew = 0.4;
    im.speckle_contrast = 0.2;
    im.speckle_length_px = 20;
    im.speckle_grain = 0.25;
    im.ghost_line = 0.12;
    im.ghost_offset_px = -35;
    im.ghost_width_px = 6;
  }
  return im;
}

const config::Schema& scenario_schema() {
  static const config::Schema schema = build_schema();
  return schema;
}

ScenarioLoad parse_scenario(const std::string& yaml_text, const std::string& file_name) {
  ScenarioLoad out;
  Scenario scenario;
  out.errors = config::read_document(scenario_schema(), yaml_text, file_name,
                                     [&](MapReader& root) {
                                       Loader loader(root.context());
                                       scenario = loader.run(root);
                                     });
  if (out.errors.empty()) {
    scenario.source_file = file_name;
    out.scenario = std::move(scenario);
  }
  return out;
}

ScenarioLoad load_scenario(const std::string& path) {
  return config::load_text_file<ScenarioLoad>(path, scenario_schema(),
                                              [&](const std::string& text) { return parse_scenario(text, path); });
}

}  // namespace seamtrack::sim
