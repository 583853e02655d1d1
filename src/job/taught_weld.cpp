// Taught single seams (seamtrackd --weld): YAML -> job::TaughtWeld through the shared schema
// reader, every problem at once.
#include "seamtrack/job/taught_weld.hpp"

#include <cmath>

namespace seamtrack::job {

namespace {

config::Schema build_schema() {
  config::SchemaBuilder t;
  t.top_level_expectation("a mapping with start_mm and direction");
  t.str("name", "Name of the seam (for messages and reports).").def("\"\"");
  t.choice("joint", config::names_of(config::all_joint_types),
           "Joint type; must be the cell's joint.type (a check, nothing more).")
      .def_note("the cell's")
      .noun("joint type");
  t.vec3("start_mm", "mm", -100000, 100000, "Start point as taught, robot base frame (the search finds it exactly).")
      .required();
  t.vec3("direction", "", "The seam's direction at the start, base frame (any length, non-zero).").required();
  t.vec3("normal", "",
         "Out of the joint, base frame: a V-groove's or lap's plate normal, a fillet's bisector; made square to "
         "direction.")
      .def("[0, 0, 1]");
  t.vec3("end_mm", "mm", -100000, 100000,
         "End point: the arc goes off where the seam crosses the plane through it square to the direction.")
      .def_note("none: where the plates end");
  t.number("length_mm", "mm", 1, 100000, "Instead of end_mm: the end this far from start_mm along the direction.")
      .def_note("none");
  t.boolean("search", "Search the exact start along the direction before tracking (false: track from the start "
                      "as taught, the arc on at the measured start).")
      .def("true");
  t.number("clearance_mm", "mm", 0, 1000, "The move to the scan pose lifts and comes down from this high above the start.")
      .def("30");
  return std::move(t).build("taught weld");
}

}  // namespace

Mat3 TaughtWeld::start_posture() const {
  Mat3 r;
  r.col(0) = direction;
  r.col(2) = -normal;
  r.col(1) = r.col(2).cross(r.col(0));
  return r;
}

const config::Schema& taught_weld_schema() {
  static const config::Schema schema = build_schema();
  return schema;
}

TaughtWeldLoad parse_taught_weld(const std::string& yaml_text, const std::string& file_name) {
  TaughtWeldLoad out;
  TaughtWeld w;
  out.errors = config::read_document(taught_weld_schema(), yaml_text, file_name, [&](config::MapReader& r) {
    if (auto n = r.text("name")) w.name = *n;
    if (r.has("joint")) {
      if (auto j = r.choice("joint", config::all_joint_types)) w.joint = *j;
    } else {
      (void)r.choice("joint", config::all_joint_types);
    }
    const auto x0 = r.vec3("start_mm");
    if (x0) w.start_mm = *x0;
    const auto dir = r.vec3("direction");
    bool dir_ok = false;
    if (dir) {
      if (!(dir->norm() > 1e-9)) {
        r.error("direction", config::format_vec3(*dir) + " is not a direction (expected a non-zero vector)");
      } else {
        w.direction = dir->normalized();
        dir_ok = true;
      }
    }
    if (auto n = r.vec3("normal")) {
      const Vec3 sq = *n - n->dot(w.direction) * w.direction;
      if (dir_ok && !(sq.norm() > 1e-6 * std::max(1.0, n->norm()))) {
        r.error("normal", config::format_vec3(*n) +
                              " is not a direction square to the seam's (expected a non-zero vector not along direction)");
      } else if (dir_ok) {
        w.normal = sq.normalized();
      }
    }
    const bool has_end = r.has("end_mm"), has_length = r.has("length_mm");
    const auto x1 = r.vec3("end_mm");
    const auto len = r.number("length_mm");
    if (has_end && has_length) {
      r.error("length_mm", "is given with end_mm (expected one of them, or neither)");
    } else if (x1 && x0) {
      if (!((*x1 - *x0).dot(w.direction) >= 1.0))
        r.error("end_mm", config::format_vec3(*x1) +
                              " is not ahead of start_mm along direction (expected at least 1 mm ahead)");
      else
        w.end_mm = *x1;
    } else if (len && x0 && dir_ok) {
      w.end_mm = *x0 + *len * w.direction;
    }
    if (auto s = r.boolean("search")) w.search = *s;
    if (auto c = r.number("clearance_mm")) w.clearance_mm = *c;
  });
  if (out.errors.empty()) {
    w.source_file = file_name;
    out.weld = std::move(w);
  }
  return out;
}

TaughtWeldLoad load_taught_weld(const std::string& path) {
  return config::load_text_file<TaughtWeldLoad>(path, taught_weld_schema(),
                                                [&](const std::string& text) { return parse_taught_weld(text, path); });
}

}  // namespace seamtrack::job
