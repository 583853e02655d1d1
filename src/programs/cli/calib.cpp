// seamtrack calib: the engineer's calibration workflow, each step writing the calibration
// section of a cell config (docs/calibration.md):
//   calib camera   checkerboard images -> intrinsics and lens distortion
//   calib plane    board / laser-on image pairs -> laser plane (camera frame)
//   calib handeye  robot poses + board images -> tool_T_camera (or base_T_camera)
//   calib check    squares measured along the laser line (MULTI §4.1) -> mean and range
//   calib render   a simulated calibration set for a cell config, with its true calibration
// The calibration itself is the pure seamtrack_calib library; this file reads the images,
// the poses file and the YAML, prints the summaries and writes the outputs.
#include "cli.hpp"
#include "seamtrack/calib/calib_yaml.hpp"
#include "seamtrack/calib/camera.hpp"
#include "seamtrack/calib/check.hpp"
#include "seamtrack/calib/handeye.hpp"
#include "seamtrack/calib/plane.hpp"
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/sim/calib_render.hpp"
#include "seamtrack/sim/random.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <numbers>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace seamtrack::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr double kDeg = 180.0 / std::numbers::pi;

/// A problem the CLI finds itself (the library throws calib::CalibError).
class CliError : public std::runtime_error {
 public:
  CliError(int code, const std::string& what) : std::runtime_error(what), code_(code) {}
  int code() const { return code_; }

 private:
  int code_;
};

// ---- inputs --------------------------------------------------------------------------------

bool is_image_file(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  static const std::set<std::string> kExt = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".pnm"};
  return kExt.count(e) != 0;
}

/// The image files of a folder (not recursive), sorted by name.
std::vector<fs::path> list_images(const std::string& dir) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) throw CliError(kBadInput, "--images " + dir + ": no such folder");
  if (!fs::is_directory(dir, ec)) throw CliError(kBadInput, "--images " + dir + ": not a folder");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_regular_file() && is_image_file(e.path())) files.push_back(e.path());
  }
  if (ec) throw CliError(kBadInput, "--images " + dir + ": cannot list the folder: " + ec.message());
  std::sort(files.begin(), files.end());
  if (files.empty())
    throw CliError(kBadInput, "--images " + dir + ": no images in the folder (expected .png, .jpg, .bmp, .tif or .pgm files)");
  return files;
}

/// An image as 8-bit mono (8-bit colour is converted); anything else is a bad input.
cv::Mat read_gray(const fs::path& file) {
  const std::string name = file.string();
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw CliError(kBadInput, name + ": cannot read image: no such file");
  const cv::Mat m = cv::imread(name, cv::IMREAD_UNCHANGED);
  if (m.empty()) throw CliError(kBadInput, name + ": cannot read image: not an image format OpenCV can decode");
  if (m.depth() != CV_8U)
    throw CliError(kBadInput, name + ": not an 8-bit image (" + std::to_string(m.elemSize1() * 8) +
                                  "-bit samples; expected 8-bit mono)");
  cv::Mat out;
  switch (m.channels()) {
    case 1: out = m; break;
    case 3: cv::cvtColor(m, out, cv::COLOR_BGR2GRAY); break;
    case 4: cv::cvtColor(m, out, cv::COLOR_BGRA2GRAY); break;
    default:
      throw CliError(kBadInput, name + ": unsupported image with " + std::to_string(m.channels()) +
                                    " channels (expected 8-bit mono)");
  }
  return out.isContinuous() ? out : out.clone();
}

/// Board / laser pairs of a folder: NAME-board.EXT with NAME-laser.EXT (sorted by NAME).
struct NamedPair {
  std::string name;
  fs::path board, laser;
};
std::vector<NamedPair> list_pairs(const std::string& dir, std::vector<std::string>& ignored) {
  std::map<std::string, NamedPair> by;
  for (const fs::path& f : list_images(dir)) {
    const std::string stem = f.stem().string();
    const auto ends = [&](const std::string& s) {
      return stem.size() > s.size() && stem.compare(stem.size() - s.size(), s.size(), s) == 0;
    };
    if (ends("-board")) {
      by[stem.substr(0, stem.size() - 6)].board = f;
    } else if (ends("-laser")) {
      by[stem.substr(0, stem.size() - 6)].laser = f;
    } else {
      ignored.push_back(f.filename().string());
    }
  }
  std::vector<NamedPair> pairs;
  std::vector<std::string> unpaired;
  for (auto& [name, p] : by) {
    p.name = name;
    if (p.board.empty()) unpaired.push_back(p.laser.filename().string() + " has no " + name + "-board image");
    if (p.laser.empty()) unpaired.push_back(p.board.filename().string() + " has no " + name + "-laser image");
    pairs.push_back(p);
  }
  if (!unpaired.empty()) throw CliError(kBadInput, "--images " + dir + ": " + calib::join(unpaired, "; "));
  if (pairs.empty())
    throw CliError(kBadInput, "--images " + dir +
                                  ": no image pairs (expected NAME-board.png, the board, and NAME-laser.png, the same "
                                  "pose with the laser on)");
  return pairs;
}

std::string read_text(const std::string& option, const std::string& file) {
  std::error_code ec;
  if (fs::is_directory(file, ec)) throw CliError(kFailed, option + " " + file + ": is a folder, not a file");
  std::ifstream in(file);
  if (!in) throw CliError(kFailed, option + " " + file + ": cannot read the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

calib::CalibrationSection load_calibration(const std::string& option, const std::string& file) {
  return calib::parse_calibration_yaml(read_text(option, file), file);
}

CameraModel camera_from(const calib::CalibrationSection& c, const std::string& file) {
  if (!c.intrinsics)
    throw CliError(kBadInput, file + ": no calibration.intrinsics (run 'seamtrack calib camera' first, or give a cell config)");
  if (!c.distortion) std::cout << "note: " << file << " has no calibration.distortion: assuming none\n";
  return CameraModel(*c.intrinsics, c.distortion.value_or(Distortion{}));
}

/// Robot poses: one line per image, "IMAGE X Y Z RX RY RZ" (mm; degrees, or radians of a
/// rotation vector with --rotation rotvec); '#' starts a comment; commas count as spaces.
struct PoseLine {
  std::string image;
  Transform base_T_tool = Transform::Identity();
};
std::vector<PoseLine> read_poses(const std::string& file, const std::string& images_dir, bool rotvec) {
  std::istringstream in(read_text("--poses", file));
  std::vector<PoseLine> out;
  std::set<std::string> seen;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ls(line);
    std::vector<std::string> f;
    for (std::string w; ls >> w;) f.push_back(w);
    if (f.empty()) continue;
    const std::string where = file + ":" + std::to_string(n) + ": ";
    if (f.size() != 7)
      throw CliError(kBadInput, where + "expected IMAGE X Y Z RX RY RZ (7 fields), got " + std::to_string(f.size()));
    double v[6];
    for (std::size_t i = 0; i < 6; ++i) {
      std::size_t used = 0;
      bool ok = true;
      try {
        v[i] = std::stod(f[i + 1], &used);
      } catch (const std::exception&) {
        ok = false;
      }
      if (!ok || used != f[i + 1].size() || !std::isfinite(v[i]))
        throw CliError(kBadInput, where + "'" + f[i + 1] + "' is not a number");
    }
    const fs::path img = fs::path(f[0]).is_absolute() ? fs::path(f[0]) : fs::path(images_dir) / f[0];
    std::error_code ec;
    if (!fs::is_regular_file(img, ec)) throw CliError(kBadInput, where + f[0] + ": no such image in " + images_dir);
    if (!seen.insert(img.lexically_normal().string()).second)
      throw CliError(kBadInput, where + f[0] + " appears twice in the poses file");
    PoseLine p;
    p.image = img.string();
    if (rotvec) {
      p.base_T_tool = make_transform(matrix_from_rotation_vector(Vec3(v[3], v[4], v[5])), Vec3(v[0], v[1], v[2]));
    } else {
      p.base_T_tool = transform_from_xyzrpy({v[0], v[1], v[2], v[3] / kDeg, v[4] / kDeg, v[5] / kDeg});
    }
    out.push_back(std::move(p));
  }
  if (out.empty()) throw CliError(kBadInput, "--poses " + file + ": no poses in the file (expected IMAGE X Y Z RX RY RZ lines)");
  return out;
}

// ---- outputs -------------------------------------------------------------------------------

void write_text(const std::string& option, const std::string& file, const std::string& text) {
  const fs::path p(file);
  std::error_code ec;
  if (p.has_parent_path()) fs::create_directories(p.parent_path(), ec);
  std::ofstream out(file);
  if (out) out << text;
  out.flush();
  if (!out) throw CliError(kFailed, option + " " + file + ": cannot write the file");
}

/// The YAML to --out (or after the summary on stdout), the report to --report.
struct Outputs {
  std::string out, report;
};
void emit(const Outputs& o, const calib::CalibrationSection& s, const json& report) {
  const std::string yaml = calib::to_yaml(s);
  if (o.out.empty()) {
    std::cout << "\n" << yaml;
  } else {
    write_text("--out", o.out, yaml);
    std::cout << "wrote the calibration section to " << o.out << "\n";
  }
  if (!o.report.empty()) {
    write_text("--report", o.report, report.dump(2) + "\n");
    std::cout << "wrote the report to " << o.report << "\n";
  }
}

json pose_json(const Transform& t) {
  const XyzRxRyRz p = xyzrpy_from_transform(t);
  return {{"xyz_mm", {p.x_mm, p.y_mm, p.z_mm}}, {"rpy_deg", {p.rx_rad * kDeg, p.ry_rad * kDeg, p.rz_rad * kDeg}}};
}
json intrinsics_json(const Intrinsics& k) {
  return {{"fx_px", k.fx_px}, {"fy_px", k.fy_px}, {"cx_px", k.cx_px}, {"cy_px", k.cy_px}};
}
json distortion_json(const Distortion& d) {
  switch (d.model) {
    case DistortionModel::none: return {{"model", "none"}};
    case DistortionModel::division: return {{"model", "division"}, {"k", d.k}};
    case DistortionModel::brown: break;
  }
  return {{"model", "brown"}, {"k1", d.k1}, {"k2", d.k2}, {"p1", d.p1}, {"p2", d.p2}, {"k3", d.k3}};
}
json plane_json(const LaserPlane& p) {
  return {{"a", p.normal.x()}, {"b", p.normal.y()}, {"c", p.normal.z()}, {"d_mm", p.d_mm}};
}
std::string pose_text(const Transform& t) {
  const XyzRxRyRz p = xyzrpy_from_transform(t);
  return fmt::format("xyz [{:.4f}, {:.4f}, {:.4f}] mm, rpy [{:.5f}, {:.5f}, {:.5f}] deg", p.x_mm, p.y_mm, p.z_mm,
                     p.rx_rad * kDeg, p.ry_rad * kDeg, p.rz_rad * kDeg);
}

void print_warnings(const std::vector<std::string>& w) {
  for (const auto& s : w) std::cout << "warning: " << s << "\n";
}

/// Runs a step, turning its errors into a message and an exit code.
int guarded(const std::string& step, const std::function<int()>& f) {
  try {
    return f();
  } catch (const CliError& e) {
    std::cerr << "seamtrack calib " << step << ": " << e.what() << '\n';
    return e.code();
  } catch (const calib::CalibError& e) {
    std::cerr << "seamtrack calib " << step << ": " << e.what() << '\n';
    return e.kind() == calib::ErrorKind::unreadable ? kFailed : kBadInput;
  } catch (const cv::Exception& e) {
    std::cerr << "seamtrack calib " << step << ": OpenCV failed: " << e.what() << '\n';
    return kFailed;
  }
}

// ---- calib camera --------------------------------------------------------------------------

struct CameraArgs {
  std::string images, board;
  double square_mm = 0;
  int min_views = 6;
  double max_view_rms_px = 1.0;
  bool k3 = false;
  Outputs o;
};

int run_camera(const CameraArgs& a) {
  const calib::BoardSpec b = calib::parse_board(a.board, a.square_mm);
  std::vector<calib::NamedImage> images;
  for (const fs::path& f : list_images(a.images)) images.push_back({f.filename().string(), read_gray(f)});
  calib::CameraCalibOptions o;
  o.min_views = a.min_views;
  o.max_view_rms_px = a.max_view_rms_px;
  o.fix_k3 = !a.k3;
  const calib::CameraCalibResult r = calib::calibrate_camera(images, b, o);

  fmt::print("camera: {} images in {}, board {}x{} inner corners, {} mm squares, image {}x{}\n", images.size(),
             a.images, b.cols, b.rows, b.square_mm, r.image_size.width, r.image_size.height);
  fmt::print("  {:<28} {:>5} {:>4} {:>8} {:>8} {:>8}\n", "image", "board", "used", "rms px", "tilt deg", "dist mm");
  for (const auto& v : r.views) {
    if (v.found && v.distance_mm > 0) {
      fmt::print("  {:<28} {:>5} {:>4} {:>8.4f} {:>8.1f} {:>8.1f}{}\n", v.name, "yes", v.used ? "yes" : "no", v.rms_px,
                 v.tilt_deg, v.distance_mm, v.problem.empty() ? "" : "  " + v.problem);
    } else {
      fmt::print("  {:<28} {:>5} {:>4} {:>8} {:>8} {:>8}  {}\n", v.name, v.found ? "yes" : "no", v.used ? "yes" : "no",
                 "-", "-", "-", v.problem);
    }
  }
  if (!r.rejected.empty()) {
    fmt::print("rejected ({}):\n", r.rejected.size());
    for (const auto& s : r.rejected) fmt::print("  {}\n", s);
  }
  const Intrinsics& k = r.intrinsics;
  const Distortion& d = r.distortion;
  fmt::print("intrinsics: fx {:.3f} px, fy {:.3f} px, cx {:.3f} px, cy {:.3f} px\n", k.fx_px, k.fy_px, k.cx_px, k.cy_px);
  fmt::print("distortion: brown k1 {:.6f}, k2 {:.6f}, p1 {:.6f}, p2 {:.6f}, k3 {:.6f}\n", d.k1, d.k2, d.p1, d.p2, d.k3);
  fmt::print("reprojection error: {:.4f} px RMS over {} views\n", r.rms_px, r.used_views);
  fmt::print("coverage: {:.0f} % of the image (4 x 4 grid), max tilt {:.1f} deg, tilt axes spread {:.0f} deg\n",
             r.coverage * 100, r.max_tilt_deg, r.tilt_axis_spread_deg);
  print_warnings(r.warnings);

  calib::CalibrationSection s;
  s.intrinsics = r.intrinsics;
  s.distortion = r.distortion;
  s.comments = {fmt::format("seamtrack calib camera: {} of {} images of {} ({}x{} inner corners, {} mm), "
                            "reprojection {:.4f} px RMS",
                            r.used_views, images.size(), a.images, b.cols, b.rows, b.square_mm, r.rms_px)};
  json rep;
  rep["step"] = "camera";
  rep["intrinsics"] = intrinsics_json(r.intrinsics);
  rep["distortion"] = distortion_json(r.distortion);
  rep["image_size"] = {r.image_size.width, r.image_size.height};
  rep["rms_px"] = r.rms_px;
  rep["used_views"] = r.used_views;
  rep["coverage"] = r.coverage;
  rep["max_tilt_deg"] = r.max_tilt_deg;
  rep["tilt_axis_spread_deg"] = r.tilt_axis_spread_deg;
  rep["views"] = json::array();
  for (const auto& v : r.views)
    rep["views"].push_back({{"name", v.name}, {"found", v.found}, {"used", v.used}, {"rms_px", v.rms_px},
                            {"tilt_deg", v.tilt_deg}, {"distance_mm", v.distance_mm}, {"problem", v.problem}});
  rep["rejected"] = r.rejected;
  rep["warnings"] = r.warnings;
  emit(a.o, s, rep);
  return kOk;
}

// ---- calib plane ---------------------------------------------------------------------------

struct PlaneArgs {
  std::string intrinsics, images, board;
  double square_mm = 0;
  int min_pairs = 3;
  double ransac_mm = 0.08;
  double stripe_fwhm_px = 5;
  Outputs o;
};

int run_plane(const PlaneArgs& a) {
  const calib::BoardSpec b = calib::parse_board(a.board, a.square_mm);
  const calib::CalibrationSection given = load_calibration("--intrinsics", a.intrinsics);
  const CameraModel cam = camera_from(given, a.intrinsics);
  std::vector<std::string> ignored;
  const std::vector<NamedPair> files = list_pairs(a.images, ignored);
  std::vector<calib::PlanePair> pairs;
  for (const NamedPair& f : files) pairs.push_back({f.name, read_gray(f.board), read_gray(f.laser)});
  calib::PlaneCalibOptions o;
  o.min_pairs = a.min_pairs;
  o.ransac_threshold_mm = a.ransac_mm;
  o.stripe_fwhm_px = a.stripe_fwhm_px;
  const calib::PlaneCalibResult r = calib::calibrate_plane(pairs, cam, b, o);

  fmt::print("laser plane: {} pairs in {}, board {}x{} inner corners, {} mm squares, intrinsics from {}\n", pairs.size(),
             a.images, b.cols, b.rows, b.square_mm, a.intrinsics);
  if (!ignored.empty()) fmt::print("ignored (not NAME-board / NAME-laser): {}\n", calib::join(ignored));
  fmt::print("  {:<24} {:>4} {:>7} {:>7} {:>9} {:>8} {:>8}\n", "pair", "used", "points", "inliers", "board px",
             "dist mm", "tilt deg");
  for (const auto& p : r.pairs)
    fmt::print("  {:<24} {:>4} {:>7} {:>7} {:>9.4f} {:>8.1f} {:>8.1f}{}\n", p.name, p.used ? "yes" : "no",
               p.stripe_points, p.inliers, p.board_rms_px, p.distance_mm, p.tilt_deg,
               p.problem.empty() ? "" : "  " + p.problem);
  const LaserPlane& pl = r.plane;
  fmt::print("plane: a {:.6f}, b {:.6f}, c {:.6f}, d {:.4f} mm (camera frame, a x + b y + c z + d = 0)\n", pl.normal.x(),
             pl.normal.y(), pl.normal.z(), pl.d_mm);
  fmt::print("fit: RMS {:.4f} mm, max {:.4f} mm over {} of {} points (RANSAC {} mm) from {} pairs\n", r.rms_mm, r.max_mm,
             r.inliers, r.points, a.ransac_mm, r.used_pairs);
  fmt::print("poses: {:.1f} .. {:.1f} mm from the camera, tilt {:.1f} .. {:.1f} deg, points span {:.1f} mm in depth\n",
             r.distance_min_mm, r.distance_max_mm, r.tilt_min_deg, r.tilt_max_deg, r.depth_span_mm);
  print_warnings(r.warnings);

  calib::CalibrationSection s;
  s.intrinsics = given.intrinsics;
  s.distortion = given.distortion;
  s.laser_plane = r.plane;
  s.comments = {fmt::format("seamtrack calib plane: {} of {} pairs of {}, {} points, RMS {:.4f} mm; intrinsics from {}",
                            r.used_pairs, pairs.size(), a.images, r.inliers, r.rms_mm, a.intrinsics)};
  json rep;
  rep["step"] = "plane";
  rep["laser_plane"] = plane_json(r.plane);
  rep["rms_mm"] = r.rms_mm;
  rep["max_mm"] = r.max_mm;
  rep["points"] = r.points;
  rep["inliers"] = r.inliers;
  rep["used_pairs"] = r.used_pairs;
  rep["distance_mm"] = {r.distance_min_mm, r.distance_max_mm};
  rep["tilt_deg"] = {r.tilt_min_deg, r.tilt_max_deg};
  rep["depth_span_mm"] = r.depth_span_mm;
  rep["pairs"] = json::array();
  for (const auto& p : r.pairs)
    rep["pairs"].push_back({{"name", p.name}, {"used", p.used}, {"stripe_points", p.stripe_points},
                            {"inliers", p.inliers}, {"board_rms_px", p.board_rms_px}, {"distance_mm", p.distance_mm},
                            {"tilt_deg", p.tilt_deg}, {"problem", p.problem}});
  rep["warnings"] = r.warnings;
  emit(a.o, s, rep);
  return kOk;
}

// ---- calib handeye -------------------------------------------------------------------------

struct HandEyeArgs {
  std::string intrinsics, poses, images, board, mount = "tool", rotation = "rpy";
  double square_mm = 0;
  int min_views = 6;
  bool no_refine = false;
  Outputs o;
};

json errors_json(const calib::HandEyeErrors& e) {
  return {{"mean_t_mm", e.mean_t_mm},     {"max_t_mm", e.max_t_mm},       {"mean_rx_deg", e.mean_rx_deg},
          {"mean_ry_deg", e.mean_ry_deg}, {"mean_rz_deg", e.mean_rz_deg}, {"max_r_deg", e.max_r_deg}};
}
std::string errors_text(const calib::HandEyeErrors& e) {
  return fmt::format("translation mean {:.4f} mm (max {:.4f}), rotation mean about x {:.4f}, y {:.4f}, z {:.4f} deg "
                     "(max {:.4f})",
                     e.mean_t_mm, e.max_t_mm, e.mean_rx_deg, e.mean_ry_deg, e.mean_rz_deg, e.max_r_deg);
}

int run_handeye(const HandEyeArgs& a) {
  const calib::BoardSpec b = calib::parse_board(a.board, a.square_mm);
  calib::HandEyeOptions o;
  if (a.mount == "fixed") {
    o.mount = calib::Mount::fixed;
  } else if (a.mount != "tool") {
    throw CliError(kBadInput, "--mount: unknown mount '" + a.mount + "' (expected tool or fixed)");
  }
  if (a.rotation != "rpy" && a.rotation != "rotvec")
    throw CliError(kBadInput, "--rotation: unknown convention '" + a.rotation + "' (expected rpy or rotvec)");
  o.min_views = a.min_views;
  o.refine = !a.no_refine;
  const calib::CalibrationSection given = load_calibration("--intrinsics", a.intrinsics);
  const CameraModel cam = camera_from(given, a.intrinsics);
  (void)list_images(a.images);  // the folder exists and holds images
  const std::vector<PoseLine> poses = read_poses(a.poses, a.images, a.rotation == "rotvec");
  std::vector<calib::HandEyeView> views;
  for (const PoseLine& p : poses)
    views.push_back({fs::path(p.image).filename().string(), read_gray(p.image), p.base_T_tool});
  const calib::HandEyeResult r = calib::calibrate_hand_eye(views, cam, b, o);

  const bool tool = o.mount == calib::Mount::tool;
  fmt::print("hand-eye ({}): {} robot poses from {}, images in {}, board {}x{} inner corners, {} mm squares\n",
             tool ? "sensor on the tool, AX = XB" : "sensor fixed in the cell, AX = ZB", poses.size(), a.poses,
             a.images, b.cols, b.rows, b.square_mm);
  fmt::print("views used: {} of {}, tool orientations span {:.1f} deg\n", r.used_views, views.size(),
             r.rotation_spread_deg);
  fmt::print("  {:<14} {:>2} {:>12}  {}\n", "method", "ok", "E_T mm", "");
  for (const auto& m : r.methods)
    fmt::print("  {:<14} {:>2} {:>12.4f}{}\n", m.name, m.ok ? "y" : "n", m.errors.mean_t_mm,
               m.name == r.method ? "  <- chosen" : "");
  fmt::print("closed form ({}): {}\n", r.method, errors_text(r.before));
  if (o.refine) fmt::print("refined (LM):  {}\n", errors_text(r.after));
  if (!r.after.t_mm.empty()) {
    std::vector<std::string> per;
    for (std::size_t i = 0; i < r.after.t_mm.size(); ++i) per.push_back(fmt::format("{:.3f}", r.after.t_mm[i]));
    fmt::print("per-view translation error (mm): {}\n", calib::join(per, " "));
  }
  fmt::print("{}: {}\n", tool ? "tool_T_camera" : "base_T_camera", pose_text(r.X));
  fmt::print("{}: {}\n", tool ? "base_T_board " : "tool_T_board ", pose_text(r.Z));
  print_warnings(r.warnings);

  calib::CalibrationSection s;
  s.intrinsics = given.intrinsics;
  s.distortion = given.distortion;
  s.laser_plane = given.laser_plane;
  if (tool) {
    s.tool_T_camera = r.X;
  } else {
    s.base_T_camera = r.X;
  }
  s.comments = {fmt::format("seamtrack calib handeye ({} mount, {}): {} of {} poses of {}, mean errors {:.4f} mm, "
                            "{:.4f} / {:.4f} / {:.4f} deg; intrinsics from {}",
                            a.mount, r.method, r.used_views, poses.size(), a.poses, r.after.mean_t_mm,
                            r.after.mean_rx_deg, r.after.mean_ry_deg, r.after.mean_rz_deg, a.intrinsics)};
  json rep;
  rep["step"] = "handeye";
  rep["mount"] = a.mount;
  rep[tool ? "tool_T_camera" : "base_T_camera"] = pose_json(r.X);
  rep[tool ? "base_T_board" : "tool_T_board"] = pose_json(r.Z);
  rep["method"] = r.method;
  rep["methods"] = json::array();
  for (const auto& m : r.methods)
    rep["methods"].push_back({{"name", m.name}, {"ok", m.ok}, {"errors", errors_json(m.errors)}});
  rep["before"] = errors_json(r.before);
  rep["after"] = errors_json(r.after);
  rep["used_views"] = r.used_views;
  rep["rotation_spread_deg"] = r.rotation_spread_deg;
  rep["rejected"] = r.rejected;
  rep["warnings"] = r.warnings;
  emit(a.o, s, rep);
  return kOk;
}

// ---- calib check ---------------------------------------------------------------------------

struct CheckArgs {
  std::string calibration, images, board;
  double square_mm = 0;
  double max_line_offset_px = 1.5;
  double max_mean_error_mm = 0;  // 0: no limit
  Outputs o;
};

int run_check(const CheckArgs& a) {
  const calib::BoardSpec b = calib::parse_board(a.board, a.square_mm);
  const calib::CalibrationSection given = load_calibration("--calibration", a.calibration);
  const CameraModel cam = camera_from(given, a.calibration);
  if (!given.laser_plane)
    throw CliError(kBadInput, a.calibration + ": no calibration.laser_plane (run 'seamtrack calib plane' first)");
  std::vector<std::string> ignored;
  const std::vector<NamedPair> files = list_pairs(a.images, ignored);
  std::vector<calib::NamedImage> boards, lasers;
  for (const NamedPair& f : files) {
    boards.push_back({f.name, read_gray(f.board)});
    lasers.push_back({f.name + "-laser", read_gray(f.laser)});
  }
  calib::CheckOptions o;
  o.max_line_offset_px = a.max_line_offset_px;
  const SensorModel sensor(cam, *given.laser_plane, Transform::Identity());
  const calib::CheckResult r = calib::square_check(boards, lasers, sensor, b, o);

  fmt::print("square check: {} pairs in {}, board {}x{} inner corners, {} mm squares, calibration from {}\n",
             files.size(), a.images, b.cols, b.rows, b.square_mm, a.calibration);
  if (!ignored.empty()) fmt::print("ignored (not NAME-board / NAME-laser): {}\n", calib::join(ignored));
  for (const auto& p : r.pairs) {
    if (p.used) {
      fmt::print("  {:<24} row {}, laser line {:.3f} px from the corners\n", p.name, p.row, p.line_offset_px);
    } else {
      fmt::print("  {:<24} not measured: {}\n", p.name, p.problem);
    }
  }
  fmt::print("  {:<24} {:>4} {:>6} {:>10} {:>9}\n", "pair", "row", "square", "length mm", "error mm");
  for (const auto& q : r.squares)
    fmt::print("  {:<24} {:>4} {:>6} {:>10.4f} {:>+9.4f}\n", q.pair, q.row, q.index, q.length_mm, q.error_mm);
  fmt::print("squares: {}, mean |e| {:.4f} mm, mean e {:+.4f} mm, range {:+.4f} .. {:+.4f} mm, RMS {:.4f} mm\n",
             r.squares.size(), r.mean_abs_error_mm, r.mean_error_mm, r.min_error_mm, r.max_error_mm, r.rms_error_mm);
  print_warnings(r.warnings);

  calib::CalibrationSection s = given;
  s.comments = {fmt::format("seamtrack calib check: {} squares of {} along the laser line, mean |e| {:.4f} mm, "
                            "e in [{:+.4f}, {:+.4f}] mm; calibration from {}",
                            r.squares.size(), a.images, r.mean_abs_error_mm, r.min_error_mm, r.max_error_mm,
                            a.calibration)};
  json rep;
  rep["step"] = "check";
  rep["mean_abs_error_mm"] = r.mean_abs_error_mm;
  rep["mean_error_mm"] = r.mean_error_mm;
  rep["min_error_mm"] = r.min_error_mm;
  rep["max_error_mm"] = r.max_error_mm;
  rep["rms_error_mm"] = r.rms_error_mm;
  rep["squares"] = json::array();
  for (const auto& q : r.squares)
    rep["squares"].push_back(
        {{"pair", q.pair}, {"row", q.row}, {"index", q.index}, {"length_mm", q.length_mm}, {"error_mm", q.error_mm}});
  rep["pairs"] = json::array();
  for (const auto& p : r.pairs)
    rep["pairs"].push_back({{"name", p.name}, {"used", p.used}, {"row", p.row},
                            {"line_offset_px", p.line_offset_px}, {"problem", p.problem}});
  rep["warnings"] = r.warnings;
  emit(a.o, s, rep);
  if (a.max_mean_error_mm > 0 && r.mean_abs_error_mm > a.max_mean_error_mm) {
    std::cerr << "seamtrack calib check: mean error " << fmt::format("{:.4f}", r.mean_abs_error_mm) << " mm exceeds "
              << "--max-mean-error-mm " << a.max_mean_error_mm << '\n';
    return kFailed;
  }
  return kOk;
}

// ---- calib render --------------------------------------------------------------------------

struct RenderArgs {
  std::string config, out, board = "9x6", mount = "tool";
  double square_mm = 7, margin_mm = 7;
  int views = 15, pairs = 8, poses = 12, checks = 3;
  double pixel_noise = 2.0, robot_noise_mm = 0.01, robot_noise_deg = 0.005;
  std::uint64_t seed = 1;
};

cv::Mat mat_of(const hal::Image8& img) {
  return cv::Mat(img.height, img.width, CV_8UC1, const_cast<std::uint8_t*>(img.data()),
                 static_cast<std::size_t>(img.stride));
}

void write_png(const fs::path& file, const hal::Image8& img) {
  if (!cv::imwrite(file.string(), mat_of(img))) throw CliError(kFailed, "cannot write " + file.string());
}

std::string numbered(const std::string& prefix, std::size_t k, std::size_t n, const std::string& suffix) {
  const int digits = std::max(2, static_cast<int>(std::to_string(std::max<std::size_t>(1, n) - 1).size()));
  return fmt::format("{}-{:0{}}{}", prefix, k, digits, suffix);
}

fs::path make_dir(const fs::path& p) {
  std::error_code ec;
  fs::create_directories(p, ec);
  if (ec) throw CliError(kFailed, "--out " + p.string() + ": " + ec.message());
  return p;
}

int run_render(const RenderArgs& a) {
  const auto loaded = config::load_cell_config(a.config);
  if (!loaded.ok()) {
    for (const auto& e : loaded.errors) std::cerr << e.to_string() << '\n';
    return loaded.unreadable ? kFailed : kBadInput;
  }
  const config::CellConfig& cell = *loaded.config;
  const calib::BoardSpec spec = calib::parse_board(a.board, a.square_mm);
  const bool fixed = a.mount == "fixed";
  if (!fixed && a.mount != "tool")
    throw CliError(kBadInput, "--mount: unknown mount '" + a.mount + "' (expected tool or fixed)");
  sim::Checkerboard board;
  board.cols = spec.cols;
  board.rows = spec.rows;
  board.square_mm = spec.square_mm;
  board.margin_mm = a.margin_mm;
  sim::CalibImaging p;
  p.seed = a.seed;
  p.pixel_noise = a.pixel_noise;
  const sim::CalibRenderer r(cell.calibration.camera_model(), cell.camera.width_px, cell.camera.height_px, p);
  const LaserPlane& plane = cell.calibration.laser_plane;
  const fs::path root = make_dir(a.out);
  hal::Image8 img;
  const std::uint64_t seed = a.seed * 1000;

  // Camera: board views over the whole image, tilted about varying axes.
  const fs::path cam_dir = make_dir(root / "camera");
  const auto cam_views = sim::camera_calibration_views(r, board, a.views, seed + 3);
  for (std::size_t k = 0; k < cam_views.size(); ++k) {
    r.render_board(board, cam_views[k], k, img);
    write_png(cam_dir / numbered("board", k, cam_views.size(), ".png"), img);
  }
  // Laser plane: board, then the same pose with the laser on.
  const fs::path plane_dir = make_dir(root / "plane");
  const auto plane_views = sim::plane_calibration_views(r, board, plane, a.pairs, seed + 5);
  for (std::size_t k = 0; k < plane_views.size(); ++k) {
    r.render_board(board, plane_views[k], 1000 + 2 * k, img);
    write_png(plane_dir / numbered("pair", k, plane_views.size(), "-board.png"), img);
    r.render_laser(board, plane_views[k], plane, 1001 + 2 * k, img);
    write_png(plane_dir / numbered("pair", k, plane_views.size(), "-laser.png"), img);
  }
  // Hand-eye: the robot's reported poses (with the robot's noise) and a board image at each.
  // Tool mount: the board lies on the table, the sensor on the tool looks down at it.
  // Fixed mount: the camera stands in the cell, the robot holds the board.
  const fs::path he_dir = make_dir(root / "handeye");
  const Transform base_T_board = make_transform(rotation_from_rpy(std::numbers::pi, 0, 0.5), Vec3(900, 150, 20));
  const Transform base_T_camera = make_transform(rotation_from_rpy(3.0, 0.1, 0.4), Vec3(700, -200, 600));
  const Transform tool_T_board = make_transform(rotation_from_rpy(0, 0.2, 0), Vec3(0, 10, 80));
  const double noise_rad = a.robot_noise_deg / kDeg;
  sim::HandEyeViews he = sim::hand_eye_views(r, board, base_T_board, cell.calibration.tool_T_camera, a.poses,
                                             a.robot_noise_mm, noise_rad, seed + 11);
  if (fixed) {
    // Same camera_T_board views; the robot poses that give them with the board on the tool.
    for (std::size_t k = 0; k < he.camera_T_board.size(); ++k) {
      const Transform bt = base_T_camera * he.camera_T_board[k] * tool_T_board.inverse();
      const std::uint64_t kv = k;
      const Vec3 dt(sim::gaussian(seed + 12, 1, 3 * kv), sim::gaussian(seed + 12, 1, 3 * kv + 1),
                    sim::gaussian(seed + 12, 1, 3 * kv + 2));
      const Vec3 dr(sim::gaussian(seed + 12, 2, 3 * kv), sim::gaussian(seed + 12, 2, 3 * kv + 1),
                    sim::gaussian(seed + 12, 2, 3 * kv + 2));
      Transform rep = bt;
      rep.translation() += dt * a.robot_noise_mm;
      rep.linear() = matrix_from_rotation_vector(dr * noise_rad) * rep.linear();
      he.base_T_tool[k] = bt;
      he.reported[k] = rep;
    }
  }
  std::string poses_txt =
      "# Robot poses for 'seamtrack calib handeye': IMAGE X Y Z RX RY RZ, the tool pose in the base frame as the\n"
      "# controller reports it: mm and degrees, R = Rz(RZ) * Ry(RY) * Rx(RX) (fixed axes X, then Y, then Z).\n";
  for (std::size_t k = 0; k < he.reported.size(); ++k) {
    const std::string name = numbered("pose", k, he.reported.size(), ".png");
    r.render_board(board, he.camera_T_board[k], 2000 + k, img);
    write_png(he_dir / name, img);
    const XyzRxRyRz x = xyzrpy_from_transform(he.reported[k]);
    poses_txt += fmt::format("{} {:.6f} {:.6f} {:.6f} {:.7f} {:.7f} {:.7f}\n", name, x.x_mm, x.y_mm, x.z_mm,
                             x.rx_rad * kDeg, x.ry_rad * kDeg, x.rz_rad * kDeg);
  }
  write_text("--out", (he_dir / "poses.txt").string(), poses_txt);
  // Square check: a row of corners in the laser plane.
  const fs::path check_dir = make_dir(root / "check");
  const auto chk = sim::check_views(r, board, plane, a.checks, seed + 23);
  for (std::size_t k = 0; k < chk.size(); ++k) {
    r.render_board(board, chk[k], 3000 + 2 * k, img);
    write_png(check_dir / numbered("check", k, chk.size(), "-board.png"), img);
    r.render_laser(board, chk[k], plane, 3001 + 2 * k, img);
    write_png(check_dir / numbered("check", k, chk.size(), "-laser.png"), img);
  }

  // The true calibration, as the steps write it, and everything in JSON for the tests.
  calib::CalibrationSection truth;
  truth.intrinsics = cell.calibration.intrinsics;
  truth.distortion = cell.calibration.distortion;
  truth.laser_plane = plane;
  if (fixed) {
    truth.base_T_camera = base_T_camera;
  } else {
    truth.tool_T_camera = cell.calibration.tool_T_camera;
  }
  truth.comments = {"the true calibration of the set rendered by seamtrack calib render from " + a.config};
  write_text("--out", (root / "truth.yaml").string(), calib::to_yaml(truth));
  json t;
  t["config"] = a.config;
  t["image_size"] = {r.width(), r.height()};
  t["board"] = {{"cols", board.cols}, {"rows", board.rows}, {"square_mm", board.square_mm}, {"margin_mm", board.margin_mm}};
  t["intrinsics"] = intrinsics_json(cell.calibration.intrinsics);
  t["distortion"] = distortion_json(cell.calibration.distortion);
  t["laser_plane"] = plane_json(plane);
  t["mount"] = a.mount;
  if (fixed) {
    t["base_T_camera"] = pose_json(base_T_camera);
    t["tool_T_board"] = pose_json(tool_T_board);
  } else {
    t["tool_T_camera"] = pose_json(cell.calibration.tool_T_camera);
    t["base_T_board"] = pose_json(base_T_board);
  }
  t["pixel_noise"] = a.pixel_noise;
  t["robot_noise_mm"] = a.robot_noise_mm;
  t["robot_noise_deg"] = a.robot_noise_deg;
  t["seed"] = a.seed;
  t["counts"] = {{"camera", cam_views.size()}, {"plane", plane_views.size()}, {"handeye", he.reported.size()},
                 {"check", chk.size()}};
  t["true_base_T_tool"] = json::array();
  for (const auto& bt : he.base_T_tool) t["true_base_T_tool"].push_back(pose_json(bt));
  write_text("--out", (root / "truth.json").string(), t.dump(2) + "\n");

  fmt::print("rendered a calibration set of {} to {} ({}x{} px, pixel noise {} gray levels):\n", a.config, a.out,
             r.width(), r.height(), a.pixel_noise);
  fmt::print("  camera/   {:>3} board views\n", cam_views.size());
  fmt::print("  plane/    {:>3} board / laser pairs\n", plane_views.size());
  fmt::print("  handeye/  {:>3} board views at robot poses (poses.txt; {} mount, robot noise {} mm, {} deg)\n",
             he.reported.size(), a.mount, a.robot_noise_mm, a.robot_noise_deg);
  fmt::print("  check/    {:>3} board / laser pairs with the laser along a row of corners\n", chk.size());
  fmt::print("  truth.yaml, truth.json: the true calibration\n");
  const auto want = [](std::size_t got, int asked, const char* what) {
    if (static_cast<int>(got) < asked)
      fmt::print("note: {} of {} {} fit in the image with this board\n", got, asked, what);
  };
  want(cam_views.size(), a.views, "camera views");
  want(plane_views.size(), a.pairs, "plane pairs");
  want(he.reported.size(), a.poses, "hand-eye views");
  want(chk.size(), a.checks, "check pairs");
  return kOk;
}

// ---- registration --------------------------------------------------------------------------

void add_board(CLI::App* sub, std::string& board, double& square_mm) {
  sub->add_option("--board,-b", board, "Inner corners of the checkerboard, COLSxROWS (squares - 1), e.g. 9x6")
      ->required()
      ->type_name("COLSxROWS");
  sub->add_option("--square-mm", square_mm, "Side of a square (mm)")->required()->type_name("S");
}
void add_outputs(CLI::App* sub, Outputs& o) {
  sub->add_option("--out,-o", o.out, "Write the calibration section here (default: after the summary on stdout)")
      ->type_name("FILE.yaml");
  sub->add_option("--report", o.report, "Write every figure of the summary as JSON")->type_name("FILE.json");
}

}  // namespace

Run add_calib(CLI::App& app) {
  auto* calib = app.add_subcommand(
      "calib", "Sensor calibration: camera, laser plane, hand-eye, square check (docs/calibration.md)");
  calib->require_subcommand(1);
  std::vector<std::pair<CLI::App*, Run>> steps;

  {
    auto* sub = calib->add_subcommand("camera", "Camera intrinsics and lens distortion from checkerboard images");
    auto a = std::make_shared<CameraArgs>();
    sub->add_option("--images,-i", a->images, "Folder of board images")->required()->type_name("DIR");
    add_board(sub, a->board, a->square_mm);
    sub->add_option("--min-views", a->min_views, "Fewest views with the board found")
        ->check(CLI::Range(3, 1000))
        ->capture_default_str();
    sub->add_option("--max-view-rms-px", a->max_view_rms_px, "Reject views reprojecting worse than this")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    sub->add_flag("--k3", a->k3, "Also estimate k3 (wide-angle lenses)");
    add_outputs(sub, a->o);
    steps.emplace_back(sub, [a] { return guarded("camera", [&] { return run_camera(*a); }); });
  }
  {
    auto* sub = calib->add_subcommand("plane", "Laser plane from pairs of board / laser-on images");
    auto a = std::make_shared<PlaneArgs>();
    sub->add_option("--intrinsics", a->intrinsics, "Intrinsics: the camera step's output or a cell config")
        ->required()
        ->type_name("FILE");
    sub->add_option("--images,-i", a->images, "Folder of NAME-board / NAME-laser image pairs")
        ->required()
        ->type_name("DIR");
    add_board(sub, a->board, a->square_mm);
    sub->add_option("--min-pairs", a->min_pairs, "Fewest usable pairs")->check(CLI::Range(2, 1000))->capture_default_str();
    sub->add_option("--ransac-mm", a->ransac_mm, "RANSAC inlier distance to the plane")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    sub->add_option("--stripe-fwhm-px", a->stripe_fwhm_px, "Expected stripe width")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    add_outputs(sub, a->o);
    steps.emplace_back(sub, [a] { return guarded("plane", [&] { return run_plane(*a); }); });
  }
  {
    auto* sub = calib->add_subcommand("handeye", "Hand-eye transform from robot poses and board images");
    auto a = std::make_shared<HandEyeArgs>();
    sub->add_option("--intrinsics", a->intrinsics, "Intrinsics (and plane): an earlier step's output or a cell config")
        ->required()
        ->type_name("FILE");
    sub->add_option("--poses,-p", a->poses, "Robot poses: lines 'IMAGE X Y Z RX RY RZ' (mm, deg, Rz*Ry*Rx)")
        ->required()
        ->type_name("FILE");
    sub->add_option("--images,-i", a->images, "Folder of the board images named in the poses file")
        ->required()
        ->type_name("DIR");
    add_board(sub, a->board, a->square_mm);
    sub->add_option("--mount", a->mount, "tool: sensor on the robot (AX = XB); fixed: sensor in the cell, board on the tool")
        ->capture_default_str();
    sub->add_option("--rotation", a->rotation, "Angles of the poses file: rpy (deg, Rz*Ry*Rx) | rotvec (rad, UR)")
        ->capture_default_str();
    sub->add_option("--min-views", a->min_views, "Fewest views with the board found")
        ->check(CLI::Range(3, 1000))
        ->capture_default_str();
    sub->add_flag("--no-refine", a->no_refine, "Keep the closed-form solution (no Levenberg-Marquardt)");
    add_outputs(sub, a->o);
    steps.emplace_back(sub, [a] { return guarded("handeye", [&] { return run_handeye(*a); }); });
  }
  {
    auto* sub = calib->add_subcommand("check", "Squares measured along the laser line (MULTI §4.1): mean and range");
    auto a = std::make_shared<CheckArgs>();
    sub->add_option("--calibration,-c", a->calibration, "Calibration to check: a step's output or a cell config")
        ->required()
        ->type_name("FILE");
    sub->add_option("--images,-i", a->images, "Folder of NAME-board / NAME-laser pairs, the laser along a row of corners")
        ->required()
        ->type_name("DIR");
    add_board(sub, a->board, a->square_mm);
    sub->add_option("--max-line-offset-px", a->max_line_offset_px, "The laser line must run this close to a row")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    sub->add_option("--max-mean-error-mm", a->max_mean_error_mm, "Exit 1 when the mean |error| exceeds this")
        ->check(CLI::PositiveNumber);
    add_outputs(sub, a->o);
    steps.emplace_back(sub, [a] { return guarded("check", [&] { return run_check(*a); }); });
  }
  {
    auto* sub = calib->add_subcommand(
        "render", "A simulated calibration set (images, robot poses) for a cell config, with its true calibration");
    auto a = std::make_shared<RenderArgs>();
    sub->add_option("--config,-c", a->config, "Cell config (the true calibration)")->required()->type_name("CELL");
    sub->add_option("--out,-o", a->out, "Output folder (created)")->required()->type_name("DIR");
    sub->add_option("--board,-b", a->board, "Inner corners, COLSxROWS")->capture_default_str();
    sub->add_option("--square-mm", a->square_mm, "Side of a square (mm)")->capture_default_str();
    sub->add_option("--views", a->views, "Camera views")->check(CLI::Range(1, 500))->capture_default_str();
    sub->add_option("--pairs", a->pairs, "Laser-plane pairs")->check(CLI::Range(1, 500))->capture_default_str();
    sub->add_option("--poses", a->poses, "Hand-eye robot poses")->check(CLI::Range(1, 500))->capture_default_str();
    sub->add_option("--checks", a->checks, "Square-check pairs")->check(CLI::Range(1, 500))->capture_default_str();
    sub->add_option("--mount", a->mount, "Hand-eye set: tool (sensor on the tool) | fixed (sensor in the cell)")
        ->capture_default_str();
    sub->add_option("--pixel-noise", a->pixel_noise, "Gray-level noise (std)")->check(CLI::Range(0.0, 50.0))->capture_default_str();
    sub->add_option("--robot-noise-mm", a->robot_noise_mm, "Reported robot pose noise, translation (std)")
        ->check(CLI::Range(0.0, 10.0))
        ->capture_default_str();
    sub->add_option("--robot-noise-deg", a->robot_noise_deg, "Reported robot pose noise, rotation (std)")
        ->check(CLI::Range(0.0, 10.0))
        ->capture_default_str();
    sub->add_option("--seed", a->seed, "Random seed (poses and noise)")->capture_default_str();
    steps.emplace_back(sub, [a] { return guarded("render", [&] { return run_render(*a); }); });
  }
  return [steps] {
    for (const auto& [sub, run] : steps)
      if (*sub) return run();
    return static_cast<int>(kBadInput);
  };
}

}  // namespace seamtrack::cli
