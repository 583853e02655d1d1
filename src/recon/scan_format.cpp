// The scan directory's text formats: scan.yaml and the per-segment profile CSV.
#include "seamtrack/recon/scan.hpp"

#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cstdio>
#include <cmath>
#include <numbers>
#include <sstream>

namespace seamtrack::recon {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

std::string fmt_num(double v) {
  std::ostringstream o;
  o.precision(10);
  o << v;
  return o.str();
}

struct Reader {
  const std::string& file;
  std::vector<ParseError>& errors;
  void err(const YAML::Node& n, const std::string& msg) {
    errors.push_back({file, n.IsDefined() ? n.Mark().line + 1 : 0, msg});
  }
  void err_at(int line, const std::string& msg) { errors.push_back({file, line, msg}); }

  bool number(const YAML::Node& n, const std::string& key, double& out) {
    if (!n.IsScalar()) {
      err(n, key + ": expected a number");
      return false;
    }
    const std::string s = n.Scalar();
    const char* b = s.data();
    const char* e = s.data() + s.size();
    double v = 0;
    const auto r = std::from_chars(b, e, v);
    if (r.ec != std::errc() || r.ptr != e || !std::isfinite(v)) {
      err(n, key + ": '" + s + "' is not a finite number");
      return false;
    }
    out = v;
    return true;
  }
  bool vec3(const YAML::Node& n, const std::string& key, Vec3& out) {
    if (!n.IsSequence() || n.size() != 3) {
      err(n, key + ": expected a list of 3 numbers");
      return false;
    }
    bool ok = true;
    for (std::size_t i = 0; i < 3; ++i) ok = number(n[i], key + "[" + std::to_string(i) + "]", out[static_cast<Eigen::Index>(i)]) && ok;
    return ok;
  }
  bool pose(const YAML::Node& n, const std::string& key, Transform& out) {
    if (!n.IsMap()) {
      err(n, key + ": expected a map with xyz_mm and rpy_deg");
      return false;
    }
    for (const auto& kv : n) {
      const std::string k = kv.first.Scalar();
      if (k != "xyz_mm" && k != "rpy_deg") err(kv.first, key + "." + k + ": unknown key (expected xyz_mm, rpy_deg)");
    }
    if (!n["xyz_mm"] || !n["rpy_deg"]) {
      err(n, key + ": needs both xyz_mm and rpy_deg");
      return false;
    }
    Vec3 t, r;
    const bool a = vec3(n["xyz_mm"], key + ".xyz_mm", t);
    const bool b = vec3(n["rpy_deg"], key + ".rpy_deg", r);
    if (!a || !b) return false;
    out = transform_from_xyzrpy({t.x(), t.y(), t.z(), r.x() * kDeg, r.y() * kDeg, r.z() * kDeg});
    return true;
  }
};

}  // namespace

const char* to_string(ProfileFrame f) { return f == ProfileFrame::camera ? "camera" : "tool"; }

std::string ParseError::to_string() const {
  return line > 0 ? file + ":" + std::to_string(line) + ": " + message : file + ": " + message;
}

std::size_t Scan::profile_count() const {
  std::size_t n = 0;
  for (const Segment& s : segments) n += s.profiles.size();
  return n;
}

std::size_t Scan::point_count() const {
  std::size_t n = 0;
  for (const Segment& s : segments) {
    for (const Profile& p : s.profiles) n += p.points.size();
  }
  return n;
}

bool parse_scan_index(std::string_view yaml_text, const std::string& file_name, ScanIndex& out,
                      std::vector<ParseError>& errors) {
  const std::size_t before = errors.size();
  Reader r{file_name, errors};
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml_text));
  } catch (const YAML::Exception& e) {
    r.err_at(e.mark.line + 1, "not valid YAML: " + e.msg);
    return false;
  }
  if (!root.IsMap()) {
    r.err_at(1, "expected a map with format, segments, ...");
    return false;
  }
  out = ScanIndex{};
  for (const auto& kv : root) {
    const std::string k = kv.first.Scalar();
    if (k != "format" && k != "profile_frame" && k != "joint" && k != "up" && k != "segments" && k != "truth") {
      r.err(kv.first, k + ": unknown key (expected format, profile_frame, joint, up, segments, truth)");
    }
  }
  if (!root["format"] || !root["format"].IsScalar() || root["format"].Scalar() != "seamtrack-scan-1") {
    r.err(root["format"].IsDefined() ? root["format"] : root, "format: expected 'seamtrack-scan-1'");
  }
  if (const YAML::Node f = root["profile_frame"]) {
    const std::string s = f.IsScalar() ? f.Scalar() : "";
    if (s == "camera") {
      out.frame = ProfileFrame::camera;
    } else if (s == "tool") {
      out.frame = ProfileFrame::tool;
    } else {
      r.err(f, "profile_frame: '" + s + "' is not one of camera, tool");
    }
  }
  if (const YAML::Node u = root["up"]) {
    Vec3 up;
    if (r.vec3(u, "up", up)) {
      if (up.norm() < 1e-9) {
        r.err(u, "up: must not be the zero vector");
      } else {
        out.up = up.normalized();
      }
    }
  }
  if (const YAML::Node j = root["joint"]) {
    ScanJoint sj;
    if (!j.IsMap()) {
      r.err(j, "joint: expected a map with type, thickness_mm, groove_angle_deg");
    } else {
      for (const auto& kv : j) {
        const std::string k = kv.first.Scalar();
        if (k != "type" && k != "thickness_mm" && k != "groove_angle_deg") {
          r.err(kv.first, "joint." + k + ": unknown key (expected type, thickness_mm, groove_angle_deg)");
        }
      }
      const std::string t = j["type"] && j["type"].IsScalar() ? j["type"].Scalar() : "";
      if (t == "lap") {
        sj.type = config::JointType::lap;
      } else if (t == "v_groove") {
        sj.type = config::JointType::v_groove;
      } else {
        r.err(j["type"].IsDefined() ? j["type"] : j, "joint.type: '" + t + "' is not one of lap, v_groove");
      }
      if (j["thickness_mm"]) {
        if (r.number(j["thickness_mm"], "joint.thickness_mm", sj.thickness_mm) && !(sj.thickness_mm > 0)) {
          r.err(j["thickness_mm"], "joint.thickness_mm: must be > 0");
        }
      } else {
        r.err(j, "joint: thickness_mm is required");
      }
      double deg = 60;
      if (j["groove_angle_deg"] && r.number(j["groove_angle_deg"], "joint.groove_angle_deg", deg) &&
          !(deg > 0 && deg < 170)) {
        r.err(j["groove_angle_deg"], "joint.groove_angle_deg: must be in (0, 170)");
      }
      sj.groove_angle_rad = deg * kDeg;
      out.joint = sj;
    }
  }
  if (const YAML::Node t = root["truth"]) {
    if (t.IsScalar()) {
      out.truth_file = t.Scalar();
    } else {
      r.err(t, "truth: expected a file name");
    }
  }
  const YAML::Node segs = root["segments"];
  if (!segs || !segs.IsSequence() || segs.size() == 0) {
    r.err(segs.IsDefined() ? segs : root, "segments: expected a non-empty list of segments");
  } else {
    for (std::size_t i = 0; i < segs.size(); ++i) {
      const YAML::Node s = segs[i];
      const std::string key = "segments[" + std::to_string(i) + "]";
      if (!s.IsMap()) {
        r.err(s, key + ": expected a map with start_pose, end_pose, profiles, file");
        continue;
      }
      for (const auto& kv : s) {
        const std::string k = kv.first.Scalar();
        if (k != "start_pose" && k != "end_pose" && k != "profiles" && k != "file") {
          r.err(kv.first, key + "." + k + ": unknown key (expected start_pose, end_pose, profiles, file)");
        }
      }
      ScanIndexEntry e;
      bool ok = true;
      for (const char* need : {"start_pose", "end_pose", "profiles", "file"}) {
        if (!s[need]) {
          r.err(s, key + ": " + need + " is required");
          ok = false;
        }
      }
      if (!ok) continue;
      r.pose(s["start_pose"], key + ".start_pose", e.start_pose);
      r.pose(s["end_pose"], key + ".end_pose", e.end_pose);
      double n = 0;
      if (r.number(s["profiles"], key + ".profiles", n)) {
        if (!(n >= 2 && n <= 1e6 && std::floor(n) == n)) {
          r.err(s["profiles"], key + ".profiles: expected a whole number >= 2");
        } else {
          e.profiles = static_cast<int>(n);
        }
      }
      if (s["file"].IsScalar() && !s["file"].Scalar().empty()) {
        e.file = s["file"].Scalar();
      } else {
        r.err(s["file"], key + ".file: expected a file name");
      }
      out.segments.push_back(e);
    }
  }
  return errors.size() == before;
}

bool parse_profiles_csv(std::string_view text, const std::string& file_name, int profiles,
                        std::vector<Profile>& out, std::vector<ParseError>& errors) {
  const std::size_t before = errors.size();
  auto err = [&](int line, const std::string& m) { errors.push_back({file_name, line, m}); };
  out.assign(static_cast<std::size_t>(std::max(profiles, 0)), Profile{});
  std::size_t pos = 0;
  int line = 0;
  bool header = false;
  static constexpr const char* kCols[] = {"profile", "column", "x_mm", "y_mm", "z_mm"};
  while (pos < text.size() && errors.size() - before < 20) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    std::string_view l = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line;
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    if (l.empty() || l.front() == '#') continue;
    // Split on commas.
    std::string_view f[6];
    int nf = 0;
    std::size_t a = 0;
    while (nf < 6) {
      const std::size_t c = l.find(',', a);
      f[nf++] = l.substr(a, c == std::string_view::npos ? std::string_view::npos : c - a);
      if (c == std::string_view::npos) break;
      a = c + 1;
    }
    if (!header) {
      header = true;
      bool good = nf == 5;
      for (int k = 0; good && k < 5; ++k) good = f[k] == kCols[k];
      if (!good) {
        err(line, "expected the header 'profile,column,x_mm,y_mm,z_mm', got '" + std::string(l) + "'");
        return false;
      }
      continue;
    }
    if (nf != 5) {
      err(line, "expected 5 fields (profile,column,x_mm,y_mm,z_mm), got " + std::to_string(nf) +
                    (nf == 6 ? " or more" : ""));
      continue;
    }
    long long idx[2] = {0, 0};
    double xyz[3] = {0, 0, 0};
    bool ok = true;
    for (int k = 0; k < 2 && ok; ++k) {
      const auto r = std::from_chars(f[k].data(), f[k].data() + f[k].size(), idx[k]);
      if (r.ec != std::errc() || r.ptr != f[k].data() + f[k].size()) {
        err(line, std::string(kCols[k]) + ": '" + std::string(f[k]) + "' is not a whole number");
        ok = false;
      }
    }
    for (int k = 0; k < 3 && ok; ++k) {
      const std::string_view s = f[k + 2];
      const auto r = std::from_chars(s.data(), s.data() + s.size(), xyz[k]);
      if (r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(xyz[k])) {
        err(line, std::string(kCols[k + 2]) + ": '" + std::string(s) + "' is not a finite number");
        ok = false;
      }
    }
    if (!ok) continue;
    if (idx[0] < 0 || idx[0] >= profiles) {
      err(line, "profile: " + std::to_string(idx[0]) + " is outside 0.." + std::to_string(profiles - 1) +
                    " (scan.yaml gives " + std::to_string(profiles) + " profiles for this segment)");
      continue;
    }
    if (idx[1] < 0 || idx[1] > 100000) {
      err(line, "column: " + std::to_string(idx[1]) + " is outside 0..100000");
      continue;
    }
    Profile& p = out[static_cast<std::size_t>(idx[0])];
    const int col = static_cast<int>(idx[1]);
    if (!p.points.empty() && col <= p.points.back().column) {
      err(line, "column: " + std::to_string(col) + " does not increase within profile " + std::to_string(idx[0]));
      continue;
    }
    p.points.push_back({col, Vec3(xyz[0], xyz[1], xyz[2])});
  }
  if (!header && errors.size() == before) err(0, "empty file (expected the header 'profile,column,x_mm,y_mm,z_mm')");
  return errors.size() == before;
}

std::string format_scan_index(const ScanIndex& index) {
  std::ostringstream o;
  o << "# seamtrack segmented scan (docs/reconstruction.md)\nformat: seamtrack-scan-1\n";
  o << "profile_frame: " << to_string(index.frame) << '\n';
  o << "up: [" << fmt_num(index.up.x()) << ", " << fmt_num(index.up.y()) << ", " << fmt_num(index.up.z()) << "]\n";
  if (index.joint) {
    o << "joint:\n  type: " << (index.joint->type == config::JointType::lap ? "lap" : "v_groove") << '\n';
    o << "  thickness_mm: " << fmt_num(index.joint->thickness_mm) << '\n';
    if (index.joint->type == config::JointType::v_groove) {
      o << "  groove_angle_deg: " << fmt_num(index.joint->groove_angle_rad / kDeg) << '\n';
    }
  }
  if (!index.truth_file.empty()) o << "truth: " << index.truth_file << '\n';
  o << "segments:\n";
  auto pose = [&](const Transform& t) {
    const XyzRxRyRz x = xyzrpy_from_transform(t);
    return "{xyz_mm: [" + fmt_num(x.x_mm) + ", " + fmt_num(x.y_mm) + ", " + fmt_num(x.z_mm) + "], rpy_deg: [" +
           fmt_num(x.rx_rad / kDeg) + ", " + fmt_num(x.ry_rad / kDeg) + ", " + fmt_num(x.rz_rad / kDeg) + "]}";
  };
  for (const ScanIndexEntry& e : index.segments) {
    o << "  - file: " << e.file << "\n    profiles: " << e.profiles << "\n    start_pose: " << pose(e.start_pose)
      << "\n    end_pose: " << pose(e.end_pose) << '\n';
  }
  return o.str();
}

std::string format_profiles_csv(const std::vector<Profile>& profiles) {
  std::string s = "profile,column,x_mm,y_mm,z_mm\n";
  s.reserve(profiles.size() * 800 * 32);
  char buf[160];
  for (std::size_t k = 0; k < profiles.size(); ++k) {
    for (const ProfilePoint& p : profiles[k].points) {
      const int n = std::snprintf(buf, sizeof buf, "%zu,%d,%.4f,%.4f,%.4f\n", k, p.column, p.p.x(), p.p.y(), p.p.z());
      s.append(buf, static_cast<std::size_t>(n));
    }
  }
  return s;
}

}  // namespace seamtrack::recon
