// seamtrack teach: measures a joint's template on good frames and prints the cell config's
// `joint:` block (issue 20; docs/extraction-features.md, "Templates").
//
// Each image is run through the extractor with the default template, then, when it finds no
// joint, with wider ones up to the widest (a permissive FeatureParams). From every frame's
// joint the template's quantities are measured (fillet: the legs' turn, their lengths, the
// step and the rounding at the root; butt: the gap and the hi-lo step; lap: the step and the
// angle between the sheets; v_groove: the bevels' angles and their asymmetry, the groove's
// width; with a calibration the included angle in the laser plane). Each key's value is the
// measured range widened by a margin (kMargin and the floors below), and the block is checked
// before it is printed: it loads as the joint section of a cell config, and the template it
// describes finds the same joint in every image.
#include "cli.hpp"
#include "gray_image.hpp"
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/extract/extractor.hpp"
#include "seamtrack/runtime/extraction.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace seamtrack::cli {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// The margin around the measured values: the range seen over the images, widened by 30 %
// of its bounds and by a floor (3 px, 3 deg) for the measurement's own noise. The legs'
// lengths, the steps and the image angles change with the torch's standoff and work angle
// along a seam; 30 % covers the poses of a weld taught on frames from along the whole seam.
constexpr double kMargin = 0.3;
constexpr double kFloorPx = 3;
constexpr double kFloorDeg = 3;
// fillet_max_round_px is also the widest hole a leg's stripe may have (spatter, a dropout):
// a larger floor.
constexpr double kFloorRoundPx = 20;
// The butt model accepts a gap within butt_gap_tolerance_px (4 px) of butt_gap_px.
constexpr double kButtGapTolerancePx = 4;

struct Args {
  std::string joint, config;
  std::vector<std::string> images;
};

std::optional<extract::Joint> joint_from(const std::string& s) {
  if (s == "v_groove") return extract::Joint::v_groove;
  if (s == "fillet") return extract::Joint::fillet;
  if (s == "lap") return extract::Joint::lap;
  if (s == "butt") return extract::Joint::butt;
  return std::nullopt;
}

const char* joint_name(extract::Joint j) {
  switch (j) {
    case extract::Joint::v_groove: return "v_groove";
    case extract::Joint::fillet: return "fillet";
    case extract::Joint::lap: return "lap";
    case extract::Joint::butt: return "butt";
  }
  return "?";
}


/// The templates tried on each image, in turn, until one finds the joint: the extractor's
/// defaults, then wider ones (a very wide template lets more stray corners compete, so a
/// clear joint can come out ambiguous there while the defaults take it).
extract::FeatureParams defaults(const extract::FeatureParams& base) {
  extract::FeatureParams f;
  f.depth_aspect = base.depth_aspect;
  f.max_bevel_asymmetry_deg = 8;  // joint.template.v_groove_max_bevel_asymmetry_deg's default
  return f;
}

extract::FeatureParams wider(extract::FeatureParams f) {
  f.deeper = 0;
  f.min_angle_between_lines_deg = 4;
  f.fillet_min_leg_px = 50;
  f.fillet_max_angle_deg = 175;
  f.fillet_max_step_px = 100;
  f.fillet_max_round_px = 300;
  f.butt_gap_px = 0;
  f.butt_min_gap_px = 2;
  f.butt_max_gap_px = 200;
  f.butt_max_hilo_px = 30;
  f.lap_min_step_px = 2;
  f.lap_max_angle_deg = 12;
  f.max_bevel_asymmetry_deg = 15;
  return f;
}

/// The widest template: every search bound of the models opened up (teach measures what the
/// cell's joints look like; the bounds it prints are then checked on the same frames).
extract::FeatureParams widest(extract::FeatureParams f) {
  f.deeper = 0;  // from the calibration when given, else both mountings
  f.min_angle_between_lines_deg = 3;
  f.fillet_min_leg_px = 30;
  f.fillet_max_angle_deg = 179;
  f.fillet_max_step_px = 200;
  f.fillet_max_round_px = 400;
  f.butt_gap_px = 0;
  f.butt_min_gap_px = 1;
  f.butt_max_gap_px = 400;
  f.butt_max_hilo_px = 60;
  f.lap_min_step_px = 2;
  f.lap_max_angle_deg = 20;
  f.max_bevel_asymmetry_deg = 30;
  return f;
}

// ---- geometry on the extractor's output ----

double slope(const extract::FittedLine& l) {
  return std::abs(l.dir.x()) > 1e-9 ? l.dir.y() / l.dir.x() : 1e9;
}
double v_at(const extract::FittedLine& l, double u) { return l.point.y() + slope(l) * (u - l.point.x()); }
double image_angle_deg(const extract::FittedLine& l) { return std::atan2(l.dir.y(), l.dir.x()) / kDeg; }
/// Angle between two lines in the image, 0 … 90 deg.
double angle_between_deg(const extract::FittedLine& a, const extract::FittedLine& b) {
  double d = std::abs(image_angle_deg(a) - image_angle_deg(b));
  if (d > 90) d = 180 - d;
  return d;
}

/// The column's centre when the stripe is there.
std::optional<double> centre(const extract::CenterLine& c, int u) {
  if (u < 0 || u >= c.width || !c.ok(u)) return std::nullopt;
  return static_cast<double>(c.v[static_cast<std::size_t>(u)]);
}

bool explained(const extract::CenterLine& c, const extract::FittedLine& l, int u, double x0) {
  const auto v = centre(c, u);
  // The extractor's explain tolerance (3 px, growing 0.01 px per px from the joint).
  return v && std::abs(*v - v_at(l, u)) <= 3.0 + 0.01 * std::abs(u - x0);
}

/// From column u0 walking in direction dir: the last column line l explains before 12
/// unexplained stripe columns in a row or a hole wider than max_hole columns (the fillet
/// model's leg extent). widest_hole: the most columns between two explained ones on the way.
int leg_end(const extract::CenterLine& c, const extract::FittedLine& l, int u0, int dir, double x0, double max_hole,
            double& widest_hole) {
  int last = u0, miss = 0;
  for (int u = u0; u >= 0 && u < c.width; u += dir) {
    if (!centre(c, u)) {
      if (std::abs(u - last) > max_hole + miss) break;
      continue;
    }
    if (explained(c, l, u, x0)) {
      widest_hole = std::max(widest_hole, static_cast<double>(std::abs(u - last) - 1 - miss));
      last = u;
      miss = 0;
    } else if (++miss >= 12) {
      break;
    }
  }
  return last;
}

/// The first column from u0 in direction dir (at most `reach` columns) that line l explains.
std::optional<int> first_explained(const extract::CenterLine& c, const extract::FittedLine& l, int u0, int dir,
                                   double x0, int reach) {
  for (int k = 0; k <= reach; ++k) {
    const int u = u0 + dir * k;
    if (u < 0 || u >= c.width) break;
    if (explained(c, l, u, x0)) return u;
  }
  return std::nullopt;
}

/// The direction of a line's stripe in the laser plane at column u (with a sensor), else in
/// the image with the plates' normal scaled by depth_aspect (as the V-groove model does).
Vec3 metric_dir(const extract::FittedLine& l, double u, const SensorModel* s, double depth_aspect) {
  if (s != nullptr) {
    const auto a = s->pixel_to_camera(Vec2(u - 10, v_at(l, u - 10)));
    const auto b = s->pixel_to_camera(Vec2(u + 10, v_at(l, u + 10)));
    if (a.ok() && b.ok() && (b.p - a.p).norm() > 1e-12) return (b.p - a.p).normalized();
  }
  return Vec3(1.0, slope(l) / (depth_aspect > 0 ? depth_aspect : 1.0), 0.0).normalized();
}

double angle_of(const Vec3& a, const Vec3& b) { return std::acos(std::clamp(a.dot(b), -1.0, 1.0)) / kDeg; }

/// The included angle (deg) at corner c between the rays to a and b, in the laser plane.
std::optional<double> plane_angle(const SensorModel& s, const Vec2& c, const Vec2& a, const Vec2& b) {
  const auto pc = s.pixel_to_camera(c), pa = s.pixel_to_camera(a), pb = s.pixel_to_camera(b);
  if (!pc.ok() || !pa.ok() || !pb.ok()) return std::nullopt;
  const Vec3 da = pa.p - pc.p, db = pb.p - pc.p;
  if (da.norm() < 1e-9 || db.norm() < 1e-9) return std::nullopt;
  return angle_of(da.normalized(), db.normalized());
}

// ---- the measurements ----

/// The range of one quantity over the images.
struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  int n = 0;
  void add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    ++n;
  }
  bool any() const { return n > 0; }
};

struct Measured {
  int frames = 0;
  int deeper_down = 0, deeper_up = 0;  // frames whose joint was found with each mounting
  // fillet
  Range turn_deg, leg_px, step_px, round_px, leg_hole_px;
  // butt
  Range gap_px, hilo_px;
  int no_gap = 0;  // butt frames read as a hi-lo step without a gap
  // lap
  Range lap_step_px, lap_angle_deg;
  // v_groove
  Range bevel_l_deg, bevel_r_deg, asym_deg, line_angle_deg, width_px;
  bool metric = false;  // bevel angles in the laser plane (sensor model), else in the image
  // v_groove, fillet, with the sensor model: the included angle in the laser plane
  Range groove_deg;
};

const extract::FittedLine* line_of(const extract::JointFeatures& f, const char* name) { return f.lines.find(name); }
const Vec2* point_of(const extract::JointFeatures& f, const char* name) { return f.points.find(name); }

/// Measures one valid frame; false (with why) when the extractor's output lacks a piece.
bool measure(extract::Joint joint, const extract::ExtractResult& r, const SensorModel* sensor, double depth_aspect,
             Measured& m, std::string& why) {
  const extract::JointFeatures& f = r.features;
  const extract::CenterLine& c = *r.line;
  if (f.deeper > 0) ++m.deeper_down;
  if (f.deeper < 0) ++m.deeper_up;
  switch (joint) {
    case extract::Joint::fillet: {
      const auto* L = line_of(f, "left");
      const auto* R = line_of(f, "right");
      const Vec2* p0 = point_of(f, "p0");
      if (!L || !R || !p0) break;
      const int dir = f.deeper < 0 ? -1 : 1;
      m.turn_deg.add(dir * (image_angle_deg(*L) - image_angle_deg(*R)));
      const double x0 = p0->x();
      const int u0 = static_cast<int>(std::lround(x0));
      // The step at the root: the two legs' lines at the root's column (0 at a clean corner).
      const double step = std::abs(v_at(*L, x0) - v_at(*R, x0));
      m.step_px.add(step);
      const double hole = 400;
      // Each leg: from a column it explains next to the corner, inward to its end at the
      // corner, outward to its far end.
      const auto sl = first_explained(c, *L, u0 - 20, -1, x0, 200);
      const auto sr = first_explained(c, *R, u0 + 20, +1, x0, 200);
      if (!sl || !sr) {
        why = "a leg's stripe not found next to the corner";
        return false;
      }
      double leg_hole = 0, corner_hole = 0;
      const int l_far = leg_end(c, *L, *sl, -1, x0, hole, leg_hole);
      const int r_far = leg_end(c, *R, *sr, +1, x0, hole, leg_hole);
      const int l_end = leg_end(c, *L, *sl, +1, x0, hole, corner_hole);
      const int r_start = leg_end(c, *R, *sr, -1, x0, hole, corner_hole);
      m.leg_px.add(std::min(std::min<double>(l_end, x0) - l_far, r_far - std::max<double>(r_start, x0)));
      m.leg_hole_px.add(leg_hole);
      // A rounded root: the columns between the legs' ends (none at a step: the root is the
      // deeper leg's end).
      m.round_px.add(step > kFloorPx ? 0.0 : std::max(0, r_start - l_end));
      if (sensor != nullptr) {
        // The included angle between the plates: of the legs' directions in the laser plane
        // (both taken toward +u), a little away from the root (a step's legs do not meet).
        const Vec3 dl = metric_dir(*L, x0 - 60, sensor, depth_aspect);
        const Vec3 dr = metric_dir(*R, x0 + 60, sensor, depth_aspect);
        m.groove_deg.add(180.0 - angle_of(dl, dr));
      }
      return true;
    }
    case extract::Joint::butt: {
      const auto* L = line_of(f, "left");
      const auto* R = line_of(f, "right");
      const Vec2* el = point_of(f, "edge_l");
      const Vec2* er = point_of(f, "edge_r");
      const Vec2* p0 = point_of(f, "p0");
      if (!L || !R || !el || !er || !p0) break;
      const double width = er->x() - el->x();
      if (width < 2) {
        ++m.no_gap;
      } else {
        m.gap_px.add(width);
      }
      m.hilo_px.add(std::abs(v_at(*L, p0->x()) - v_at(*R, p0->x())));
      return true;
    }
    case extract::Joint::lap: {
      const auto* up = line_of(f, "upper");
      const auto* lo = line_of(f, "lower");
      const Vec2* edge = point_of(f, "edge");
      if (!up || !lo || !edge) break;
      m.lap_step_px.add(std::abs(v_at(*lo, edge->x()) - v_at(*up, edge->x())));
      m.lap_angle_deg.add(angle_between_deg(*up, *lo));
      return true;
    }
    case extract::Joint::v_groove: {
      const auto* f1 = line_of(f, "f1");
      const auto* f2 = line_of(f, "f2");
      const auto* f3 = line_of(f, "f3");
      const auto* f4 = line_of(f, "f4");
      const Vec2* tl = point_of(f, "Te_l");
      const Vec2* tr = point_of(f, "Te_r");
      const Vec2* tb = point_of(f, "Te_b");
      if (!f1 || !f2 || !f3 || !f4 || !tl || !tr || !tb) break;
      // As the model checks them: the bevel's angle to the top line at each top corner.
      const double bl = angle_of(metric_dir(*f1, tl->x(), sensor, depth_aspect), metric_dir(*f2, tl->x(), sensor, depth_aspect));
      const double br = angle_of(metric_dir(*f4, tr->x(), sensor, depth_aspect), metric_dir(*f3, tr->x(), sensor, depth_aspect));
      m.metric = sensor != nullptr;
      m.bevel_l_deg.add(bl);
      m.bevel_r_deg.add(br);
      m.asym_deg.add(std::abs(bl - br));
      m.line_angle_deg.add(std::min({angle_between_deg(*f1, *f2), angle_between_deg(*f4, *f3), angle_between_deg(*f2, *f3)}));
      m.width_px.add(tr->x() - tl->x());
      if (sensor != nullptr) {
        if (const auto a = plane_angle(*sensor, *tb, *tl, *tr)) m.groove_deg.add(*a);
      }
      return true;
    }
  }
  why = "the extractor's output lacks the model's lines or points";
  return false;
}

// ---- the template ----

/// One key of the printed template: its value and what was measured.
struct Key {
  std::string name, value, comment;
};

std::string fmt(double v, int decimals) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  std::string s = b;
  if (s.find('.') != std::string::npos) {
    while (!s.empty() && s.back() == '0') s.pop_back();
    if (!s.empty() && s.back() == '.') s.pop_back();
  }
  return s == "-0" ? "0" : s;
}
std::string range_text(const Range& r, int decimals, const char* unit) {
  std::string s = fmt(r.lo, decimals);
  if (fmt(r.hi, decimals) != s) s += " … " + fmt(r.hi, decimals);
  return s + (unit[0] != '\0' ? std::string(" ") + unit : "");
}
double lower(double v, double floor_, double lo_bound) { return std::max(lo_bound, (1.0 - kMargin) * v - floor_); }
double upper(double v, double floor_, double hi_bound) { return std::min(hi_bound, (1.0 + kMargin) * v + floor_); }

struct Taught {
  std::vector<Key> keys;      // joint.template
  std::optional<double> groove_angle_deg;
  std::string groove_comment;
  std::vector<std::string> notes;  // measured, not a key (comment lines)
};

Taught teach(extract::Joint joint, const Measured& m, int images) {
  Taught t;
  const std::string of = " over " + std::to_string(images) + (images == 1 ? " image" : " images");
  auto add = [&](const char* name, const std::string& value, const std::string& comment) {
    t.keys.push_back({name, value, comment});
  };
  if (joint == extract::Joint::fillet || joint == extract::Joint::butt) {
    const int decided = m.deeper_down + m.deeper_up;
    if (decided == images && (m.deeper_down == 0 || m.deeper_up == 0)) {
      const bool down = m.deeper_down > 0;
      add("deeper", down ? "down" : "up",
          std::string("the joint is deeper (farther from the sensor) toward ") + (down ? "larger" : "smaller") + " rows in " +
              std::to_string(decided) + " of " + std::to_string(images) + (images == 1 ? " image" : " images"));
    } else if (decided > 0) {
      add("deeper", "auto",
          "the images disagree or some did not decide (" + std::to_string(m.deeper_down) + " down, " +
              std::to_string(m.deeper_up) + " up): from the calibration, else both");
    }
  }
  switch (joint) {
    case extract::Joint::fillet: {
      const double min_ang = std::min(45.0, lower(m.turn_deg.lo, kFloorDeg, 1.0));
      const double max_ang = std::max(min_ang + 1, upper(m.turn_deg.hi, kFloorDeg, 179.0));
      add("min_angle_deg", fmt(std::floor(min_ang * 10) / 10, 1),
          "the legs turn by " + range_text(m.turn_deg, 1, "deg") + " in the image" + of);
      add("fillet_max_angle_deg", fmt(std::ceil(max_ang * 10) / 10, 1), "the same turn, its upper bound");
      add("fillet_min_leg_px", fmt(std::floor(lower(m.leg_px.lo, kFloorPx, 10.0)), 0),
          "the shorter leg is seen over " + range_text(m.leg_px, 0, "columns"));
      add("fillet_max_step_px", fmt(std::round(upper(m.step_px.hi, kFloorPx, 1000.0)), 0),
          "step at the root " + range_text(m.step_px, 1, "px") + " (0: a clean corner)");
      add("fillet_max_round_px",
          fmt(std::round(upper(std::max(m.round_px.hi, m.leg_hole_px.hi), kFloorRoundPx, 5000.0)), 0),
          "rounded root " + range_text(m.round_px, 0, "columns") + " between the legs' ends; also the widest "
          "hole a leg may have: " + range_text(m.leg_hole_px, 0, "columns") + " (+" + fmt(kFloorRoundPx, 0) + ")");
      break;
    }
    case extract::Joint::butt: {
      if (m.gap_px.any()) {
        const double lo = lower(m.gap_px.lo, kFloorPx, 1.0);
        const double hi = std::max(lo, upper(m.gap_px.hi, kFloorPx, 1000.0));
        const double mid = 0.5 * (m.gap_px.lo + m.gap_px.hi);
        if (m.no_gap == 0 && m.gap_px.hi - m.gap_px.lo <= 2 * (kButtGapTolerancePx - 1)) {
          add("butt_gap_px", fmt(mid, 1),
              "gap " + range_text(m.gap_px, 1, "px") + of + " (the model accepts ±" + fmt(kButtGapTolerancePx, 0) +
                  " px around it, and then a gap seen as a hole)");
        } else {
          add("butt_gap_px", "0",
              "gap " + range_text(m.gap_px, 1, "px") +
                  (m.no_gap > 0 ? " and " + std::to_string(m.no_gap) + " frame(s) without a gap" : std::string()) +
                  ": more than the model's ±" + fmt(kButtGapTolerancePx, 0) + " px, left unknown");
        }
        add("butt_min_gap_px", fmt(std::floor(lo), 0), "the same gap, its lower bound");
        add("butt_max_gap_px", fmt(std::round(hi), 0), "the same gap, its upper bound");
      }
      add("butt_max_hilo_px", fmt(std::round(upper(m.hilo_px.hi, kFloorPx, 500.0)), 0),
          "hi-lo step between the plates " + range_text(m.hilo_px, 1, "px") + of);
      if (m.no_gap > 0 && !m.gap_px.any())
        t.notes.push_back("no gap seen: every frame is a hi-lo step between the plates");
      break;
    }
    case extract::Joint::lap: {
      add("lap_min_step_px", fmt(std::floor(lower(m.lap_step_px.lo, kFloorPx, 1.0)), 0),
          "step from the top sheet to the lower plate " + range_text(m.lap_step_px, 1, "px") + of);
      add("lap_max_angle_deg", fmt(std::ceil(std::max(0.5, upper(m.lap_angle_deg.hi, kFloorDeg, 45.0)) * 10) / 10, 1),
          "angle between the sheets' lines " + range_text(m.lap_angle_deg, 1, "deg") + " in the image");
      break;
    }
    case extract::Joint::v_groove: {
      // Without the calibration the angles come through depth_aspect only (up to ~7 deg off the
      // laser plane's, which the daemon checks): never tighter than the cell's default then.
      double asym = std::ceil(upper(m.asym_deg.hi, kFloorDeg, 45.0) * 10) / 10;
      if (!m.metric) asym = std::max(asym, 8.0);
      add("v_groove_max_bevel_asymmetry_deg", fmt(asym, 1),
          std::string("bevels at ") + range_text(m.bevel_l_deg, 1, "") + " (left) and " +
              range_text(m.bevel_r_deg, 1, "deg") + " (right) to the top surface " +
              (m.metric ? "in the laser plane" : "in the image through depth_aspect") + ", asymmetry " +
              range_text(m.asym_deg, 1, "deg") + of +
              (m.metric ? std::string(" (a curving seam cuts the groove obliquely)")
                        : std::string(" (no calibration: at least the default 8; teach with --config)")));
      if (m.line_angle_deg.lo < 5 + kFloorDeg) {
        add("min_angle_deg", fmt(std::floor(lower(m.line_angle_deg.lo, kFloorDeg, 1.0) * 10) / 10, 1),
            "smallest angle between two of the groove's lines " + range_text(m.line_angle_deg, 1, "deg") + " in the image");
      }
      t.notes.push_back("groove width " + range_text(m.width_px, 0, "px") + " (Te_l to Te_r, not a key)");
      break;
    }
  }
  if ((joint == extract::Joint::v_groove || joint == extract::Joint::fillet) && m.groove_deg.any()) {
    const double mid = std::clamp(0.5 * (m.groove_deg.lo + m.groove_deg.hi), 10.0, 170.0);
    t.groove_angle_deg = std::round(mid * 10) / 10;
    t.groove_comment = "included angle in the laser plane " + range_text(m.groove_deg, 1, "deg") + of;
  }
  return t;
}

std::string joint_block(extract::Joint joint, const Taught& t, const config::CellConfig* cell, const std::string& cell_file,
                        int images) {
  std::ostringstream o;
  o << "# seamtrack teach --joint " << joint_name(joint) << ": " << images << (images == 1 ? " image" : " images")
    << (images == 1 ? ", with a joint" : ", all with a joint") << ". Paste this as the cell config's joint section.\n"
    << "# Tolerances: the range measured over the images widened by " << fmt(kMargin * 100, 0) << " % and by "
    << fmt(kFloorPx, 0) << " px or " << fmt(kFloorDeg, 0) << " deg (noise):\n"
    << "# lengths, steps and image angles change with the torch's standoff and work angle, so teach on\n"
    << "# frames from along the whole seam. Keys not listed keep their defaults.\n";
  for (const std::string& n : t.notes) o << "# " << n << "\n";
  o << "joint:\n  type: " << joint_name(joint) << "\n";
  if (t.groove_angle_deg) {
    o << "  # " << t.groove_comment << "\n  groove_angle_deg: " << fmt(*t.groove_angle_deg, 1) << "\n";
  } else if (cell && (joint == extract::Joint::v_groove || joint == extract::Joint::fillet) &&
             runtime::to_extract_joint(cell->joint.type) == joint) {
    o << "  # from " << cell_file << " (not measured)\n  groove_angle_deg: " << fmt(cell->joint.groove_angle_rad / kDeg, 1) << "\n";
  }
  if (cell) {
    o << "  # from " << cell_file << " (not measured)\n  root_gap_mm: " << fmt(cell->joint.root_gap_mm, 3) << "\n";
    o << "  # from " << cell_file << " (not measured)\n  thickness_mm: " << fmt(cell->joint.thickness_mm, 3) << "\n";
  }
  o << "  template:\n";
  for (const Key& k : t.keys) o << "    # " << k.comment << "\n    " << k.name << ": " << k.value << "\n";
  return o.str();
}

// A cell config to check the block against when none is given (the minimal file of
// docs/config.md).
constexpr const char* kMinimalCell = R"(cell:
  name: teach
camera:
  backend: sim
  width_px: 1536
  height_px: 1024
calibration:
  intrinsics: {fx_px: 3000, fy_px: 3000, cx_px: 768, cy_px: 512}
  laser_plane: {a: 0, b: 0.906308, c: 0.422618, d_mm: -63.39}
  hand_eye:
    tool_T_camera: {xyz_mm: [50, 0, 120], rpy_deg: [0, 25, 90]}
joint:
  type: v_groove
tracking:
  travel_speed_mm_s: 8
robot:
  backend: sim
welder:
  backend: sim
)";

/// The config text with its top-level joint section replaced by block (appended when none).
std::string with_joint(const std::string& text, const std::string& block) {
  std::istringstream in(text);
  std::string out, line;
  bool in_joint = false, done = false;
  while (std::getline(in, line)) {
    const bool top = !line.empty() && line[0] != ' ' && line[0] != '\t' && line[0] != '#';
    if (top) {
      if (in_joint) in_joint = false;
      if (!done && line.rfind("joint:", 0) == 0) {
        in_joint = true;
        done = true;
        out += block;
        continue;
      }
    }
    if (!in_joint) out += line + "\n";
  }
  if (!done) out += block;
  return out;
}

bool read_file(const std::string& path, std::string& out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return false;
  std::ostringstream ss;
  ss << f.rdbuf();
  out = ss.str();
  return true;
}

struct Frame {
  std::string file;
  cv::Mat gray;
  Vec2 seam = Vec2::Zero();
};

int run(const Args& a) {
  const auto joint = joint_from(a.joint);
  if (!joint) {
    std::cerr << "seamtrack teach: --joint: unknown joint type '" << a.joint
              << "' (expected one of: v_groove, fillet, lap, butt)\n";
    return kBadInput;
  }
  std::optional<config::CellConfig> cell;
  std::string cell_text;
  if (!a.config.empty()) {
    auto loaded = config::load_cell_config(a.config);
    if (!loaded.ok()) {
      for (const auto& e : loaded.errors) std::cerr << e.to_string() << '\n';
      return loaded.unreadable ? kFailed : kBadInput;
    }
    cell = std::move(*loaded.config);
    if (!read_file(a.config, cell_text)) {
      std::cerr << "seamtrack teach: " << a.config << ": cannot read the file\n";
      return kFailed;
    }
  }
  std::optional<SensorModel> sensor;
  if (cell) sensor = cell->calibration.sensor_model();

  extract::ExtractorParams base;
  if (cell) base = runtime::extractor_params(*cell);
  const char* ladder_names[3] = {"the default template", "a wider template", "the widest template"};
  extract::ExtractorParams ladder[3] = {base, base, base};
  ladder[0].features = defaults(base.features);
  ladder[1].features = wider(ladder[0].features);
  ladder[2].features = widest(ladder[0].features);
  int found_with[3] = {0, 0, 0};

  // The frames, each with the ladder's templates in turn.
  std::vector<Frame> frames;
  Measured m;
  int refused = 0;
  std::unique_ptr<extract::Extractor> x;
  for (const std::string& file : a.images) {
    Frame fr;
    fr.file = file;
    std::string why;
    if (!read_gray(file, fr.gray, why)) {
      std::cerr << "seamtrack teach: " << file << ": " << why << '\n';
      ++refused;
      continue;
    }
    // Cold extractors (independent frames), the templates in turn.
    const GrayView view{fr.gray.data, fr.gray.cols, fr.gray.rows, static_cast<int>(fr.gray.step)};
    const char* reason = "";
    int used = -1;
    const extract::ExtractResult* res = nullptr;  // the extractor x's result
    for (int k = 0; k < 3 && used < 0; ++k) {
      x = std::make_unique<extract::Extractor>(*joint, fr.gray.cols, fr.gray.rows, ladder[k], sensor);
      res = &x->process(view);
      if (res->valid) {
        used = k;
      } else if (k == 0) {
        reason = res->reason;  // the defaults' reason: the one `seamtrack extract` gives
      }
    }
    if (used < 0) {
      std::cerr << "seamtrack teach: " << file << ": no " << joint_name(*joint) << " joint in this image (" << reason
                << "); leave it out, or check --joint\n";
      ++refused;
      continue;
    }
    ++found_with[used];
    const extract::ExtractResult& r = *res;
    if (!measure(*joint, r, sensor ? &*sensor : nullptr, static_cast<double>(base.features.depth_aspect), m, why)) {
      std::cerr << "seamtrack teach: " << file << ": cannot measure the joint (" << why << ")\n";
      ++refused;
      continue;
    }
    ++m.frames;
    fr.seam = r.seam_px;
    frames.push_back(std::move(fr));
  }
  if (refused > 0) {
    std::cerr << "seamtrack teach: " << refused << " of " << a.images.size()
              << " image(s) could not be read or show no joint: no template printed (teach needs every image to show "
                 "the joint)\n";
    return kFailed;
  }

  Taught t = teach(*joint, m, m.frames);
  {
    std::string found = "found with";
    for (int k = 0; k < 3; ++k) {
      if (found_with[k] == 0) continue;
      found += std::string(found != "found with" ? "," : "") + " " + ladder_names[k] + " in " +
               std::to_string(found_with[k]) + " of " + std::to_string(m.frames);
    }
    t.notes.insert(t.notes.begin(), found);
  }
  // The block must load as the cell's joint section, and its template find the same joint
  // in every image. A key that makes it refuse a frame is left at its default (noted), the
  // one whose removal leaves the fewest frames refused first.
  const std::string base_text = cell ? cell_text : std::string(kMinimalCell);
  const std::string file_name = cell ? a.config : std::string("teach");
  std::string first_failure;
  auto verify = [&](const Taught& cand, std::string& load_errors) -> int {
    const std::string block = joint_block(*joint, cand, cell ? &*cell : nullptr, a.config, m.frames);
    const config::LoadResult check = config::parse_cell_config(with_joint(base_text, block), file_name);
    if (!check.ok()) {
      for (const auto& e : check.errors) load_errors += "  " + e.to_string() + "\n";
      return -1;
    }
    extract::ExtractorParams taught = runtime::extractor_params(*check.config);
    if (!cell) taught.line = base.line;
    int refused_now = 0;
    first_failure.clear();
    for (const Frame& fr : frames) {
      extract::Extractor xt(*joint, fr.gray.cols, fr.gray.rows, taught, sensor);
      const GrayView view{fr.gray.data, fr.gray.cols, fr.gray.rows, static_cast<int>(fr.gray.step)};
      const extract::ExtractResult& r = xt.process(view);
      if (!r.valid || (r.seam_px - fr.seam).norm() > 2.0) {
        if (refused_now++ == 0)
          first_failure = std::filesystem::path(fr.file).filename().string() +
                          (r.valid ? ": another joint found (" + fmt((r.seam_px - fr.seam).norm(), 1) + " px away)"
                                   : std::string(": ") + r.reason);
      }
    }
    return refused_now;
  };
  std::string load_errors;
  int failing = verify(t, load_errors);
  while (failing > 0 && !t.keys.empty()) {
    const std::string why = first_failure;
    std::size_t best = 0;
    int best_failing = std::numeric_limits<int>::max();
    for (std::size_t i = 0; i < t.keys.size(); ++i) {
      Taught c = t;
      c.keys.erase(c.keys.begin() + static_cast<std::ptrdiff_t>(i));
      std::string errs;
      const int f = verify(c, errs);
      if (f >= 0 && f < best_failing) {
        best_failing = f;
        best = i;
      }
    }
    const Key k = t.keys[best];
    t.notes.push_back(k.name + " left at its default: the measured " + k.value + " refused " + why + " (" + k.comment + ")");
    t.keys.erase(t.keys.begin() + static_cast<std::ptrdiff_t>(best));
    failing = verify(t, load_errors);
  }
  const std::string block = joint_block(*joint, t, cell ? &*cell : nullptr, a.config, m.frames);
  if (failing < 0) {
    std::cerr << "seamtrack teach: internal error: the taught joint section does not load:\n" << load_errors << block;
    return kFailed;
  }
  if (failing > 0) {
    std::cerr << "seamtrack teach: even the default template does not find the joint in " << failing
              << " image(s) (" << first_failure << "): no template printed\n";
    return kFailed;
  }
  std::cout << block;
  return kOk;
}

}  // namespace

Run add_teach(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "teach", "Measure a joint's template on good frames and print the cell config's joint: block");
  auto a = std::make_shared<Args>();
  sub->add_option("--joint,-j", a->joint, "Joint type: v_groove | fillet | lap | butt")->required();
  sub->add_option("--config,-c", a->config,
                  "Cell config: its calibration (angles in the laser plane, the deeper side) and its "
                  "joint keys (root_gap_mm, thickness_mm)")
      ->type_name("CELL");
  sub->add_option("IMAGE", a->images, "Good frames of the joint (8-bit mono; colour is converted)")->required();
  return [a] { return run(*a); };
}

}  // namespace seamtrack::cli
