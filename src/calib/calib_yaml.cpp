#include "seamtrack/calib/calib_yaml.hpp"

#include "seamtrack/calib/board.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <numbers>

namespace seamtrack::calib {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

std::string num(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  std::string s(buf);
  if (s == "-0" || s.find_first_not_of("-0.") == std::string::npos) {
    // all zeros: "0.0"
    return "0.0";
  }
  return s;
}

double get_num(const YAML::Node& n, const std::string& key, const std::string& file, const std::string& path) {
  const YAML::Node v = n[key];
  if (!v) throw CalibError(ErrorKind::bad_input, file + ": " + path + "." + key + " is missing");
  try {
    const double d = v.as<double>();
    if (!std::isfinite(d)) throw YAML::Exception(YAML::Mark(), "not finite");
    return d;
  } catch (const YAML::Exception&) {
    throw CalibError(ErrorKind::bad_input, file + ":" + std::to_string(v.Mark().line + 1) + ": " + path + "." + key +
                                               ": expected a number");
  }
}

Transform get_pose(const YAML::Node& n, const std::string& file, const std::string& path) {
  double xyz[3], rpy[3];
  const std::pair<const char*, double*> parts[] = {{"xyz_mm", xyz}, {"rpy_deg", rpy}};
  for (const auto& [key, out] : parts) {
    const YAML::Node v = n[key];
    if (!v || !v.IsSequence() || v.size() != 3)
      throw CalibError(ErrorKind::bad_input, file + ": " + path + "." + key + ": expected a list of 3 numbers");
    for (std::size_t i = 0; i < 3; ++i) {
      try {
        out[i] = v[i].as<double>();
      } catch (const YAML::Exception&) {
        throw CalibError(ErrorKind::bad_input, file + ": " + path + "." + key + ": expected a list of 3 numbers");
      }
    }
  }
  return transform_from_xyzrpy({xyz[0], xyz[1], xyz[2], rpy[0] / kDeg, rpy[1] / kDeg, rpy[2] / kDeg});
}

void write_pose(std::string& s, const char* indent, const Transform& t) {
  const XyzRxRyRz p = xyzrpy_from_transform(t);
  s += std::string(indent) + "xyz_mm: [" + num(p.x_mm, 5) + ", " + num(p.y_mm, 5) + ", " + num(p.z_mm, 5) + "]\n";
  s += std::string(indent) + "rpy_deg: [" + num(p.rx_rad * kDeg, 6) + ", " + num(p.ry_rad * kDeg, 6) + ", " +
       num(p.rz_rad * kDeg, 6) + "]\n";
}

}  // namespace

std::string to_yaml(const CalibrationSection& c) {
  std::string s;
  for (const auto& line : c.comments) s += "# " + line + "\n";
  s += "calibration:\n";
  if (c.intrinsics) {
    const Intrinsics& k = *c.intrinsics;
    s += "  intrinsics:\n";
    s += "    fx_px: " + num(k.fx_px, 6) + "\n";
    s += "    fy_px: " + num(k.fy_px, 6) + "\n";
    s += "    cx_px: " + num(k.cx_px, 6) + "\n";
    s += "    cy_px: " + num(k.cy_px, 6) + "\n";
  }
  if (c.distortion) {
    const Distortion& d = *c.distortion;
    s += "  distortion:\n";
    switch (d.model) {
      case DistortionModel::none: s += "    model: none\n"; break;
      case DistortionModel::division:
        s += "    model: division\n";
        s += "    k: " + num(d.k, 9) + "\n";
        break;
      case DistortionModel::brown:
        s += "    model: brown\n";
        s += "    k1: " + num(d.k1, 9) + "\n";
        s += "    k2: " + num(d.k2, 9) + "\n";
        s += "    p1: " + num(d.p1, 9) + "\n";
        s += "    p2: " + num(d.p2, 9) + "\n";
        s += "    k3: " + num(d.k3, 9) + "\n";
        break;
    }
  }
  if (c.laser_plane) {
    const LaserPlane& p = *c.laser_plane;
    s += "  laser_plane:           # camera frame: a x + b y + c z + d = 0, unit normal\n";
    s += "    a: " + num(p.normal.x(), 8) + "\n";
    s += "    b: " + num(p.normal.y(), 8) + "\n";
    s += "    c: " + num(p.normal.z(), 8) + "\n";
    s += "    d_mm: " + num(p.d_mm, 5) + "\n";
  }
  if (c.tool_T_camera) {
    s += "  hand_eye:\n";
    s += "    tool_T_camera:\n";
    write_pose(s, "      ", *c.tool_T_camera);
  }
  if (c.base_T_camera) {
    // Not a cell-config key: a sensor fixed in the cell is outside the tracking model.
    std::string block;
    write_pose(block, "", *c.base_T_camera);
    s += "# fixed sensor, camera pose in the robot base frame (not a cell-config key):\n";
    std::size_t start = 0;
    while (start < block.size()) {
      const std::size_t end = block.find('\n', start);
      s += "#   base_T_camera." + block.substr(start, end - start) + "\n";
      start = end + 1;
    }
  }
  return s;
}

CalibrationSection parse_calibration_yaml(const std::string& text, const std::string& file) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw CalibError(ErrorKind::bad_input, file + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  if (!root || !root.IsMap() || !root["calibration"] || !root["calibration"].IsMap())
    throw CalibError(ErrorKind::bad_input, file + ": no 'calibration:' mapping at the top level (expected a cell "
                                                  "config or the output of an earlier 'seamtrack calib' step)");
  const YAML::Node c = root["calibration"];
  CalibrationSection out;
  if (const YAML::Node k = c["intrinsics"]) {
    Intrinsics in;
    in.fx_px = get_num(k, "fx_px", file, "calibration.intrinsics");
    in.fy_px = get_num(k, "fy_px", file, "calibration.intrinsics");
    in.cx_px = get_num(k, "cx_px", file, "calibration.intrinsics");
    in.cy_px = get_num(k, "cy_px", file, "calibration.intrinsics");
    if (!(in.fx_px > 0 && in.fy_px > 0))
      throw CalibError(ErrorKind::bad_input, file + ": calibration.intrinsics: focal lengths must be > 0");
    out.intrinsics = in;
  }
  if (const YAML::Node d = c["distortion"]) {
    Distortion dd;
    const std::string model = d["model"] ? d["model"].as<std::string>("") : "brown";
    if (model == "brown") {
      dd.model = DistortionModel::brown;
      const char* keys[] = {"k1", "k2", "p1", "p2", "k3"};
      double* vals[] = {&dd.k1, &dd.k2, &dd.p1, &dd.p2, &dd.k3};
      for (int i = 0; i < 5; ++i)
        *vals[i] = d[keys[i]] ? get_num(d, keys[i], file, "calibration.distortion") : 0.0;
    } else if (model == "division") {
      dd.model = DistortionModel::division;
      dd.k = get_num(d, "k", file, "calibration.distortion");
    } else if (model == "none") {
      dd.model = DistortionModel::none;
    } else {
      throw CalibError(ErrorKind::bad_input,
                       file + ": calibration.distortion.model: '" + model + "' (expected brown, division or none)");
    }
    out.distortion = dd;
  }
  if (const YAML::Node p = c["laser_plane"]) {
    const auto pl = LaserPlane::from_coefficients(get_num(p, "a", file, "calibration.laser_plane"),
                                                  get_num(p, "b", file, "calibration.laser_plane"),
                                                  get_num(p, "c", file, "calibration.laser_plane"),
                                                  get_num(p, "d_mm", file, "calibration.laser_plane"));
    if (!pl) throw CalibError(ErrorKind::bad_input, file + ": calibration.laser_plane: the normal (a, b, c) is zero");
    out.laser_plane = *pl;
  }
  if (const YAML::Node h = c["hand_eye"]) {
    if (const YAML::Node t = h["tool_T_camera"]) out.tool_T_camera = get_pose(t, file, "calibration.hand_eye.tool_T_camera");
  }
  return out;
}

CalibrationSection merged(const CalibrationSection& a, const CalibrationSection& b) {
  CalibrationSection m = a;
  if (b.intrinsics) m.intrinsics = b.intrinsics;
  if (b.distortion) m.distortion = b.distortion;
  if (b.laser_plane) m.laser_plane = b.laser_plane;
  if (b.tool_T_camera) m.tool_T_camera = b.tool_T_camera;
  if (b.base_T_camera) m.base_T_camera = b.base_T_camera;
  return m;
}

}  // namespace seamtrack::calib
