// seamtrack reconstruct: the 3D seam model (path, start and end points, gap along the seam)
// from a segmented laser scan (docs/reconstruction.md); seamtrack scan-sim: simulated scans.
#include "cli.hpp"
#include "sim_common.hpp"
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/recon/recon.hpp"
#include "seamtrack/recon/scan.hpp"
#include "seamtrack/recon/scan_sim.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <numbers>
#include <sstream>

namespace seamtrack::cli {
namespace {

namespace fs = std::filesystem;
using recon::ParseError;
constexpr double kDeg = std::numbers::pi / 180.0;

double r4(double x) { return std::isfinite(x) ? std::round(x * 1e4) / 1e4 : 0.0; }
nlohmann::ordered_json v3(const Vec3& v) { return {r4(v.x()), r4(v.y()), r4(v.z())}; }

bool read_text(const fs::path& p, std::string& out) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  out = ss.str();
  return static_cast<bool>(in) || in.eof();
}

// ---- truth.json ----

nlohmann::json truth_to_json(const recon::Truth& t) {
  nlohmann::json j;
  auto pts = [](const std::vector<Vec3>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const Vec3& p : v) a.push_back({p.x(), p.y(), p.z()});
    return a;
  };
  j["seam_mm"] = pts(t.seam);
  j["edge_a_mm"] = pts(t.edge_a);
  j["gap_mm"] = t.gap_mm;
  j["start_mm"] = {t.start.x(), t.start.y(), t.start.z()};
  j["end_mm"] = {t.end.x(), t.end.y(), t.end.z()};
  if (t.top_start) j["top_start_mm"] = {t.top_start->x(), t.top_start->y(), t.top_start->z()};
  if (t.top_end) j["top_end_mm"] = {t.top_end->x(), t.top_end->y(), t.top_end->z()};
  return j;
}

bool truth_from_json(const std::string& text, recon::Truth& t, std::string& why) {
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    auto v = [](const nlohmann::json& a) { return Vec3(a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>()); };
    for (const auto& p : j.at("seam_mm")) t.seam.push_back(v(p));
    if (j.contains("edge_a_mm")) {
      for (const auto& p : j.at("edge_a_mm")) t.edge_a.push_back(v(p));
    }
    if (j.contains("gap_mm")) t.gap_mm = j.at("gap_mm").get<std::vector<double>>();
    t.start = v(j.at("start_mm"));
    t.end = v(j.at("end_mm"));
    if (j.contains("top_start_mm")) t.top_start = v(j.at("top_start_mm"));
    if (j.contains("top_end_mm")) t.top_end = v(j.at("top_end_mm"));
    if (t.seam.size() < 2) {
      why = "seam_mm needs at least 2 points";
      return false;
    }
    return true;
  } catch (const std::exception& e) {
    why = e.what();
    return false;
  }
}

// ---- the scan directory ----

/// Reads DIR/scan.yaml and every segment's CSV. Prints each error to stderr.
bool load_scan(const std::string& dir, recon::Scan& scan, int& code) {
  code = kBadInput;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    std::cerr << "seamtrack reconstruct: --scan " << dir << ": no such directory\n";
    return false;
  }
  const fs::path index_path = fs::path(dir) / "scan.yaml";
  std::string text;
  if (!fs::is_regular_file(index_path, ec) || !read_text(index_path, text)) {
    std::cerr << index_path.string() << ": cannot read (a scan directory holds scan.yaml; docs/reconstruction.md)\n";
    return false;
  }
  recon::ScanIndex index;
  std::vector<ParseError> errors;
  if (!recon::parse_scan_index(text, index_path.string(), index, errors)) {
    for (const ParseError& e : errors) std::cerr << e.to_string() << '\n';
    return false;
  }
  scan = recon::Scan{};
  scan.frame = index.frame;
  scan.joint = index.joint;
  scan.up = index.up;
  if (!index.truth_file.empty()) scan.truth_file = (fs::path(dir) / index.truth_file).string();
  for (const recon::ScanIndexEntry& e : index.segments) {
    const fs::path p = fs::path(dir) / e.file;
    std::string csv;
    if (!fs::is_regular_file(p, ec) || !read_text(p, csv)) {
      errors.push_back({index_path.string(), 0, "segment file " + p.string() + ": cannot read (no such file?)"});
      continue;
    }
    recon::Segment s;
    s.start_pose = e.start_pose;
    s.end_pose = e.end_pose;
    s.file = p.string();
    recon::parse_profiles_csv(csv, p.string(), e.profiles, s.profiles, errors);
    scan.segments.push_back(std::move(s));
  }
  for (const ParseError& e : errors) std::cerr << e.to_string() << '\n';
  return errors.empty();
}

// ---- outputs ----

bool write_path_csv(const std::string& file, const recon::SeamModel& m) {
  std::ofstream out(file);
  if (!out) return false;
  out << "# seamtrack nominal seam path (seamtrack reconstruct; docs/reconstruction.md): base frame, mm;\n"
         "# s_mm = arc length from the start point, t = unit tangent, gap_mm = gap along the seam\n";
  out << "s_mm,x_mm,y_mm,z_mm,tx,ty,tz,curvature_per_mm,gap_mm\n";
  for (std::size_t i = 0; i < m.path.size(); ++i) {
    const recon::PathPoint& p = m.path[i];
    const double g = i < m.gap.size() ? m.gap[i].gap_mm : 0.0;
    out << fmt::format("{:.3f},{:.4f},{:.4f},{:.4f},{:.6f},{:.6f},{:.6f},{:.6f},{:.4f}\n", p.s_mm, p.p.x(), p.p.y(),
                       p.p.z(), p.tangent.x(), p.tangent.y(), p.tangent.z(), p.curvature_per_mm, g);
  }
  out.flush();
  return static_cast<bool>(out);
}

/// Top view (base x-y) of the edge points, the fitted curves, the truth, the start/end points
/// and the edge lines; the gap along the seam; with a truth, the error along the seam.
bool write_plot(const std::string& file, const recon::SeamModel& m, const recon::Truth* truth,
                const recon::Accuracy* acc, const std::string& title) {
  std::ofstream out(file);
  if (!out) return false;
  const double W = 960, M = 60, H1 = 620, H2 = 230, H3 = truth ? 230 : 0;
  out << fmt::format("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\" "
                     "font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
                     W, H1 + H2 + H3);
  out << fmt::format("<text x=\"{}\" y=\"18\" font-size=\"14\">{}</text>\n", M, title);
  out << fmt::format("<text x=\"{}\" y=\"36\">top view, base x (right) / y (up): seam edge points (grey), workpiece edge "
                     "points and lines (violet), fitted {} (blue; lap top edge orange),</text>\n",
                     M, recon::to_string(m.kind));
  out << fmt::format("<text x=\"{}\" y=\"52\">truth (green, dashed), start/end (red circles; truth: green crosses); "
                     "right: 8 mm around the start and the end</text>\n",
                     M);
  // A view maps base x-y to pixels: (ox + (x - x0) k, oy - (y - y0) k).
  struct View {
    double ox, oy, x0, y0, k;
    double half_mm = 1e9;  // draw only what lies this close (x and y) to (x0, y0)
  };
  auto fit_view = [](Eigen::Vector2d lo2, Eigen::Vector2d hi2, double left, double top, double w, double h) {
    const Eigen::Vector2d ext = (hi2 - lo2).cwiseMax(1e-3);
    const double k = std::min(w / ext.x(), h / ext.y());
    const Eigen::Vector2d c = 0.5 * (lo2 + hi2);
    return View{left + w / 2, top + h / 2, c.x(), c.y(), k};
  };
  auto scene = [&](const View& v, bool detail) {
    auto X = [&](const Vec3& p) { return v.ox + (p.x() - v.x0) * v.k; };
    auto Y = [&](const Vec3& p) { return v.oy - (p.y() - v.y0) * v.k; };
    auto in = [&](const Vec3& p) { return std::abs(p.x() - v.x0) < v.half_mm && std::abs(p.y() - v.y0) < v.half_mm; };
    auto polyline = [&](auto begin, auto end, auto get, const char* colour, double width, const char* dash) {
      out << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"" << width << "\"" << dash
          << " points=\"";
      // Every point within the view, at most one per pixel.
      double lx = -1e9, ly = -1e9;
      for (auto it = begin; it != end; ++it) {
        if (!in(get(*it))) continue;
        const double x = X(get(*it)), y = Y(get(*it));
        if (std::abs(x - lx) < 1 && std::abs(y - ly) < 1 && std::next(it) != end) continue;
        out << fmt::format("{:.1f},{:.1f} ", x, y);
        lx = x;
        ly = y;
      }
      out << "\"/>\n";
    };
    const std::size_t every = detail ? 1 : 4;
    for (std::size_t i = 0; i < m.edges.seam.size(); i += every) {
      if (!in(m.edges.seam[i])) continue;
      out << fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"{}\" fill=\"#999999\"/>\n", X(m.edges.seam[i]),
                         Y(m.edges.seam[i]), detail ? 1.5 : 1.0);
      if (detail && m.joint == config::JointType::lap) {
        out << fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"1.5\" fill=\"#ffbb78\"/>\n", X(m.edges.a[i]),
                           Y(m.edges.a[i]));
      }
    }
    for (const auto* pts : {&m.start_edge_points, &m.end_edge_points}) {
      for (std::size_t i = 0; i < pts->size(); i += detail ? 1 : 3) {
        if (!in((*pts)[i])) continue;
        out << fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"{}\" fill=\"#c5b0d5\"/>\n", X((*pts)[i]),
                           Y((*pts)[i]), detail ? 1.5 : 0.8);
      }
    }
    const auto pget = [](const recon::PathPoint& p) { return p.p; };
    const auto vget = [](const Vec3& p) { return p; };
    if (truth) {
      polyline(truth->seam.begin(), truth->seam.end(), vget, "#2ca02c", 3, " stroke-dasharray=\"6,4\"");
      if (!truth->edge_a.empty()) {
        polyline(truth->edge_a.begin(), truth->edge_a.end(), vget, "#2ca02c", 2, " stroke-dasharray=\"6,4\"");
      }
    }
    if (m.joint == config::JointType::lap) {
      polyline(m.edge_a_path.begin(), m.edge_a_path.end(), pget, "#ff7f0e", 1.2, "");
    } else {
      polyline(m.edge_a_path.begin(), m.edge_a_path.end(), pget, "#6baed6", 1, "");
      polyline(m.edge_b_path.begin(), m.edge_b_path.end(), pget, "#6baed6", 1, "");
    }
    polyline(m.path.begin(), m.path.end(), pget, "#1f77b4", 1.5, "");
    for (const auto* lines : {&m.start_lines, &m.end_lines}) {
      for (const recon::Line3& l : *lines) {
        const Vec3 a = l.point - 45 * l.dir, b = l.point + 45 * l.dir;
        out << fmt::format("<line x1=\"{:.1f}\" y1=\"{:.1f}\" x2=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"#9467bd\" stroke-width=\"0.8\"/>\n",
                           X(a), Y(a), X(b), Y(b));
      }
    }
    auto mark = [&](const Vec3& p, const char* label) {
      out << fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"6\" fill=\"none\" stroke=\"#d62728\" stroke-width=\"1.5\"/>\n"
                         "<text x=\"{:.1f}\" y=\"{:.1f}\" fill=\"#d62728\">{}</text>\n",
                         X(p), Y(p), X(p) + 9, Y(p) - 9, label);
    };
    auto cross = [&](const Vec3& p) {
      out << fmt::format("<path d=\"M{0:.1f},{1:.1f} l8,8 m-8,0 l8,-8\" transform=\"translate(-4,-4)\" stroke=\"#2ca02c\" stroke-width=\"1.5\"/>\n",
                         X(p), Y(p));
    };
    mark(m.start, "start");
    mark(m.end, "end");
    if (m.top_start) mark(*m.top_start, "top start");
    if (m.top_end) mark(*m.top_end, "top end");
    if (truth) {
      cross(truth->start);
      cross(truth->end);
      if (truth->top_start) cross(*truth->top_start);
      if (truth->top_end) cross(*truth->top_end);
    }
  };
  {
    Eigen::Vector2d lo(std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()), hi = -lo;
    for (const auto& p : m.path) {
      lo = lo.cwiseMin(p.p.head<2>());
      hi = hi.cwiseMax(p.p.head<2>());
    }
    for (const auto* pts : {&m.start_edge_points, &m.end_edge_points}) {
      for (const Vec3& p : *pts) {
        lo = lo.cwiseMin(p.head<2>());
        hi = hi.cwiseMax(p.head<2>());
      }
    }
    const double half = (W - 2 * M) / 2;
    scene(fit_view(lo, hi, M, 70, half - 20, H1 - 100), false);
    // Insets: 8 mm around the start and the end.
    int id = 0;
    const double ih = (H1 - 110) / 2;
    for (const Vec3& c : {truth ? truth->start : m.start, truth ? truth->end : m.end}) {
      const double left = M + half + 20, top = 70 + id * (ih + 30), w = half - 20;
      const Eigen::Vector2d c2 = c.head<2>();
      View v = fit_view(c2 - Eigen::Vector2d(4, 4), c2 + Eigen::Vector2d(4, 4), left, top, w, ih);
      v.half_mm = 7;
      out << fmt::format("<clipPath id=\"inset{0}\"><rect x=\"{1:.1f}\" y=\"{2:.1f}\" width=\"{3:.1f}\" height=\"{4:.1f}\"/></clipPath>\n"
                         "<rect x=\"{1:.1f}\" y=\"{2:.1f}\" width=\"{3:.1f}\" height=\"{4:.1f}\" fill=\"none\" stroke=\"#cccccc\"/>\n"
                         "<text x=\"{1:.1f}\" y=\"{5:.1f}\">{6}: 8 mm x 8 mm, 1 mm = {7:.0f} px</text>\n<g clip-path=\"url(#inset{0})\">\n",
                         id, left, top, w, ih, top - 4, id == 0 ? "start" : "end", v.k);
      scene(v, true);
      out << "</g>\n";
      ++id;
    }
  }
  // Panel 2: the gap along the seam.
  auto axes = [&](double top, double h, const std::string& label, double vmin, double vmax, double smax) {
    const double y0 = top + h - 35, y1 = top + 20;
    out << fmt::format("<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\" stroke=\"black\"/>\n", M, y0, W - M);
    out << fmt::format("<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\" stroke=\"black\"/>\n", M, y0, y1);
    out << fmt::format("<text x=\"{}\" y=\"{}\">{}</text>\n", M + 10, y1 - 4, label);
    out << fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{:.2f}</text>\n", M - 4, y0, vmin);
    out << fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{:.2f}</text>\n", M - 4, y1 + 10, vmax);
    out << fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">s = {:.0f} mm</text>\n", W - M, y0 + 16, smax);
    return std::pair<double, double>(y0, y1);
  };
  const double smax = std::max(1.0, m.length_mm);
  {
    double gmin = std::numeric_limits<double>::infinity(), gmax = -gmin;
    for (const auto& g : m.gap) {
      gmin = std::min(gmin, g.gap_mm);
      gmax = std::max(gmax, g.gap_mm);
    }
    std::vector<double> tg;
    if (truth && truth->gap_mm.size() == truth->seam.size()) {
      for (const auto& g : m.gap) {
        std::size_t bi = 0;
        double bd = std::numeric_limits<double>::infinity();
        for (std::size_t i = 0; i < truth->seam.size(); ++i) {
          const double d = (truth->seam[i] - g.seam).squaredNorm();
          if (d < bd) {
            bd = d;
            bi = i;
          }
        }
        tg.push_back(truth->gap_mm[bi]);
        gmin = std::min(gmin, tg.back());
        gmax = std::max(gmax, tg.back());
      }
    }
    if (!std::isfinite(gmin)) gmin = gmax = 0;
    gmin = std::floor(gmin * 10 - 1) / 10;
    gmax = std::ceil(gmax * 10 + 1) / 10;
    const auto [y0, y1] = axes(H1, H2,
                               m.joint == config::JointType::lap
                                   ? "gap under the sheet (mm) along the seam: reconstructed (blue), truth (green)"
                                   : "root gap estimated from the groove's top width (mm): reconstructed (blue), truth (green)",
                               gmin, gmax, smax);
    auto gy = [&](double g) { return y0 - (g - gmin) / (gmax - gmin) * (y0 - y1); };
    out << "<polyline fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"1.2\" points=\"";
    for (const auto& g : m.gap) out << fmt::format("{:.1f},{:.1f} ", M + g.s_mm / smax * (W - 2 * M), gy(g.gap_mm));
    out << "\"/>\n";
    if (!tg.empty()) {
      out << "<polyline fill=\"none\" stroke=\"#2ca02c\" stroke-width=\"1.2\" stroke-dasharray=\"6,4\" points=\"";
      for (std::size_t i = 0; i < tg.size(); ++i) {
        out << fmt::format("{:.1f},{:.1f} ", M + m.gap[i].s_mm / smax * (W - 2 * M), gy(tg[i]));
      }
      out << "\"/>\n";
    }
  }
  // Panel 3: distance of the model to the true seam.
  if (truth && acc) {
    std::vector<double> d;
    double dmax = 0.05;
    for (const auto& p : m.path) {
      d.push_back(recon::distance_to_polyline(truth->seam, p.p));
      dmax = std::max(dmax, d.back());
    }
    dmax = std::ceil(dmax * 20) / 20;
    const auto [y0, y1] = axes(H1 + H2, H3,
                               fmt::format("distance of the model to the true seam (mm): rms {:.3f}, max {:.3f}; start "
                                           "{:.3f}, end {:.3f}",
                                           acc->seam_mm.rms, acc->seam_mm.max, acc->start_mm, acc->end_mm),
                               0.0, dmax, smax);
    out << "<polyline fill=\"none\" stroke=\"#d62728\" stroke-width=\"1\" points=\"";
    for (std::size_t i = 0; i < d.size(); ++i) {
      out << fmt::format("{:.1f},{:.1f} ", M + m.path[i].s_mm / smax * (W - 2 * M), y0 - d[i] / dmax * (y0 - y1));
    }
    out << "\"/>\n";
  }
  out << "</svg>\n";
  out.flush();
  return static_cast<bool>(out);
}

// ---- reconstruct ----

struct Args {
  std::string scan, config, plot, path, model = "smoothing_spline";
  double p = 0.008, step_mm = 1.0;
  int bspline_m = 5;
  bool json = false;
};

nlohmann::ordered_json stats_json(const recon::Stats& s) {
  nlohmann::ordered_json j;
  j["mean"] = r4(s.mean);
  j["max"] = r4(s.max);
  j["rms"] = r4(s.rms);
  j["n"] = s.n;
  return j;
}

int run_reconstruct(const Args& a) {
  const auto kind = recon::curve_kind_from(a.model);
  if (!kind) {
    std::cerr << "seamtrack reconstruct: --model: unknown curve model '" << a.model
              << "' (expected smoothing_spline or bspline)\n";
    return kBadInput;
  }
  if (!(a.p > 0 && a.p <= 1)) {
    std::cerr << "seamtrack reconstruct: --p: the smoothing parameter must lie in (0, 1] (got " << a.p << ")\n";
    return kBadInput;
  }
  const config::LoadResult cfg = config::load_cell_config(a.config);
  if (!cfg.ok()) {
    for (const auto& e : cfg.errors) std::cerr << e.to_string() << '\n';
    return cfg.unreadable ? kFailed : kBadInput;
  }
  recon::Scan scan;
  int code = 0;
  if (!load_scan(a.scan, scan, code)) return code;
  recon::ReconParams prm;
  prm.curve.kind = *kind;
  prm.curve.p = a.p;
  prm.curve.bspline_m = a.bspline_m;
  prm.path_step_mm = a.step_mm;
  prm.up = scan.up;
  if (scan.joint) {
    prm.joint = scan.joint->type;
    prm.thickness_mm = scan.joint->thickness_mm;
    prm.groove_angle_rad = scan.joint->groove_angle_rad;
  } else {
    const config::JointConfig& j = cfg.config->joint;
    if (j.type != config::JointType::lap && j.type != config::JointType::v_groove) {
      std::cerr << "seamtrack reconstruct: the cell's joint is " << config::to_string(j.type)
                << ": reconstruction handles lap and v_groove (give joint: in scan.yaml)\n";
      return kBadInput;
    }
    prm.joint = j.type;
    prm.thickness_mm = j.thickness_mm;
    prm.groove_angle_rad = j.groove_angle_rad > 0 ? j.groove_angle_rad : 60 * kDeg;
  }
  std::optional<recon::Truth> truth;
  if (!scan.truth_file.empty()) {
    std::string text, why;
    recon::Truth t;
    if (!read_text(scan.truth_file, text) || !truth_from_json(text, t, why)) {
      std::cerr << scan.truth_file << ": cannot read the truth" << (why.empty() ? "" : ": " + why) << '\n';
      return kBadInput;
    }
    truth = std::move(t);
  }
  const recon::Cloud cloud = recon::base_cloud(scan, cfg.config->calibration.tool_T_camera);
  recon::SeamModel m;
  std::string err;
  if (!recon::reconstruct(cloud, prm, m, err)) {
    std::cerr << "seamtrack reconstruct: " << a.scan << ": " << err << '\n';
    return kFailed;
  }
  std::optional<recon::Accuracy> acc;
  if (truth) acc = recon::evaluate(m, *truth);
  int rc = kOk;
  if (!a.path.empty() && !write_path_csv(a.path, m)) {
    std::cerr << "seamtrack reconstruct: cannot write " << a.path << '\n';
    rc = kFailed;
  }
  if (!a.plot.empty()) {
    const std::string title = fmt::format("seamtrack reconstruct {}: {} joint, {} profiles, {} edge points",
                                          fs::path(a.scan).filename().string(), config::to_string(m.joint), m.rows,
                                          m.edges.size());
    if (!write_plot(a.plot, m, truth ? &*truth : nullptr, acc ? &*acc : nullptr, title)) {
      std::cerr << "seamtrack reconstruct: cannot write " << a.plot << '\n';
      rc = kFailed;
    }
  }
  if (a.json) {
    nlohmann::ordered_json j;
    j["joint"] = config::to_string(m.joint);
    j["model"] = recon::to_string(m.kind);
    j["p"] = a.p;
    j["bspline_m"] = a.bspline_m;
    j["profiles"] = m.rows;
    j["columns"] = m.cols;
    j["cloud_points"] = m.cloud_points;
    j["image"] = {{"dz_max_mm", r4(m.dz_max_mm)}, {"otsu_threshold", m.otsu_threshold},
                  {"components_found", m.components_found}, {"components_kept", m.components_kept}};
    j["edge_points"] = m.edges.size();
    j["edge_outliers"] = m.edge_outliers;
    j["start_mm"] = v3(m.start);
    j["end_mm"] = v3(m.end);
    j["top_start_mm"] = m.top_start ? v3(*m.top_start) : nlohmann::ordered_json(nullptr);
    j["top_end_mm"] = m.top_end ? v3(*m.top_end) : nlohmann::ordered_json(nullptr);
    j["length_mm"] = r4(m.length_mm);
    j["fit_deviation_mm"] = stats_json(m.summary.deviation_mm);
    j["curvature_per_mm"] = stats_json(m.summary.curvature);
    nlohmann::ordered_json cmp = nlohmann::ordered_json::object();
    for (const recon::CurveSummary& c : m.compared) {
      cmp[recon::to_string(c.kind)] = {{"fit_deviation_mm", stats_json(c.deviation_mm)},
                                       {"curvature_per_mm", stats_json(c.curvature)},
                                       {"curvature_variation_per_mm2", r4(c.curvature_variation * 1e4) / 1e4}};
    }
    j["models"] = cmp;
    j["gap_mm"] = stats_json(m.gap_stats);
    nlohmann::ordered_json path = nlohmann::ordered_json::array(), gap = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < m.path.size(); ++i) {
      path.push_back({r4(m.path[i].s_mm), r4(m.path[i].p.x()), r4(m.path[i].p.y()), r4(m.path[i].p.z())});
      if (i < m.gap.size()) gap.push_back({r4(m.gap[i].s_mm), r4(m.gap[i].gap_mm)});
    }
    j["path"] = path;  // [s_mm, x_mm, y_mm, z_mm]
    j["gap"] = gap;    // [s_mm, gap_mm]
    if (acc) {
      nlohmann::ordered_json t;
      t["seam_mm"] = stats_json(acc->seam_mm);
      if (m.joint == config::JointType::lap) t["top_edge_mm"] = stats_json(acc->edge_a_mm);
      t["start_mm"] = r4(acc->start_mm);
      t["end_mm"] = r4(acc->end_mm);
      t["top_start_mm"] = acc->top_start_mm ? nlohmann::ordered_json(r4(*acc->top_start_mm)) : nullptr;
      t["top_end_mm"] = acc->top_end_mm ? nlohmann::ordered_json(r4(*acc->top_end_mm)) : nullptr;
      t["gap_error_mm"] = stats_json(acc->gap_error_mm);
      j["truth"] = t;
    }
    std::cout << j.dump() << std::endl;
  } else {
    std::cout << fmt::format("{} joint, {} model: {} profiles x {} columns, {} points; {} seam edge points ({} outliers dropped)\n",
                             config::to_string(m.joint), recon::to_string(m.kind), m.rows, m.cols, m.cloud_points,
                             m.edges.size(), m.edge_outliers);
    std::cout << fmt::format("start  {:.3f} {:.3f} {:.3f} mm\nend    {:.3f} {:.3f} {:.3f} mm\nlength {:.2f} mm\n",
                             m.start.x(), m.start.y(), m.start.z(), m.end.x(), m.end.y(), m.end.z(), m.length_mm);
    if (m.top_start && m.top_end) {
      std::cout << fmt::format("top edge start {:.3f} {:.3f} {:.3f} mm, end {:.3f} {:.3f} {:.3f} mm\n", m.top_start->x(),
                               m.top_start->y(), m.top_start->z(), m.top_end->x(), m.top_end->y(), m.top_end->z());
    }
    for (const recon::CurveSummary& c : m.compared) {
      std::cout << fmt::format("{:17s} fit deviation mean {:.3f} max {:.3f} mm; curvature mean {:.5f} max {:.5f} 1/mm\n",
                               recon::to_string(c.kind), c.deviation_mm.mean, c.deviation_mm.max, c.curvature.mean,
                               c.curvature.max);
    }
    std::cout << fmt::format("{} mean {:.3f} max {:.3f} mm\n",
                             m.joint == config::JointType::lap ? "gap" : "root gap (from the top width)",
                             m.gap_stats.mean, m.gap_stats.max);
    for (std::size_t i = 0; i < m.path.size(); i += 20) {
      std::cout << fmt::format("  s {:7.2f}  {:9.3f} {:9.3f} {:9.3f}  gap {:.3f}\n", m.path[i].s_mm, m.path[i].p.x(),
                               m.path[i].p.y(), m.path[i].p.z(), i < m.gap.size() ? m.gap[i].gap_mm : 0.0);
    }
    if (acc) {
      std::cout << fmt::format("against the truth: seam rms {:.3f} max {:.3f} mm; start {:.3f} mm, end {:.3f} mm; gap error mean {:.3f} max {:.3f} mm\n",
                               acc->seam_mm.rms, acc->seam_mm.max, acc->start_mm, acc->end_mm, acc->gap_error_mm.mean,
                               acc->gap_error_mm.max);
    }
  }
  return rc;
}

// ---- scan-sim ----

struct SimArgs {
  std::string config, scenario, out;
  recon::ScanSimParams p;
};

int run_scan_sim(const SimArgs& a) {
  int code = 0;
  auto in = load_sim_inputs(a.config, a.scenario, code);
  if (!in) return code;
  auto wp = recon::workpiece_from_spec(in->scenario.workpiece);
  if (!wp.ok()) {
    std::cerr << a.scenario << ": " << wp.error << '\n';
    return kBadInput;
  }
  recon::ScanSimParams p = a.p;
  p.width_px = in->cell.camera.width_px;
  p.height_px = in->cell.camera.height_px;
  const recon::ScanSimResult r = recon::simulate_scan(*wp.workpiece, in->cell.calibration.sensor_model(), p);
  if (!r.ok()) {
    std::cerr << a.scenario << ": " << r.error << '\n';
    return kBadInput;
  }
  std::error_code ec;
  fs::create_directories(a.out, ec);
  if (ec) {
    std::cerr << "seamtrack scan-sim: --out " << a.out << ": " << ec.message() << '\n';
    return kFailed;
  }
  recon::ScanIndex index;
  index.frame = r.scan.frame;
  index.joint = r.scan.joint;
  index.up = r.scan.up;
  index.truth_file = "truth.json";
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream f(fs::path(a.out) / name, std::ios::binary);
    f << text;
    f.flush();
    if (!f) std::cerr << "seamtrack scan-sim: cannot write " << (fs::path(a.out) / name).string() << '\n';
    return static_cast<bool>(f);
  };
  for (const recon::Segment& s : r.scan.segments) {
    index.segments.push_back({s.start_pose, s.end_pose, static_cast<int>(s.profiles.size()), s.file});
    if (!write(s.file, recon::format_profiles_csv(s.profiles))) return kFailed;
  }
  if (!write("scan.yaml", recon::format_scan_index(index))) return kFailed;
  if (!write("truth.json", truth_to_json(r.truth).dump() + "\n")) return kFailed;
  std::cout << fmt::format("simulated scan of {} ({} joint): {} segments, {} profiles, {} points, pixel noise {} px -> {}\n",
                           a.scenario, config::to_string(wp.workpiece->joint().type), r.scan.segments.size(),
                           r.scan.profile_count(), r.scan.point_count(), p.noise_px, a.out);
  return kOk;
}

}  // namespace

Run add_reconstruct(CLI::App& app) {
  auto a = std::make_shared<Args>();
  auto* sub = app.add_subcommand(
      "reconstruct", "The 3D seam model (path, start/end points, gap) from a segmented laser scan (docs/reconstruction.md)");
  sub->add_option("--scan", a->scan, "Scan directory (scan.yaml and the segments' profile CSV files)")->required()->type_name("DIR");
  sub->add_option("--config,-c", a->config, "Cell config (the hand-eye transform; the joint unless scan.yaml gives it)")
      ->required()
      ->type_name("CELL");
  sub->add_flag("--json", a->json, "Print the model as one JSON object");
  sub->add_option("--plot", a->plot, "Draw the model (top view, gap profile, error against a truth) into this SVG file")->type_name("FILE.svg");
  sub->add_option("--path", a->path, "Write the seam path (arc length, points, tangents, gap) as CSV: a nominal path")->type_name("FILE.csv");
  sub->add_option("--model", a->model, "Curve model: smoothing_spline (RECON eq. 7-10) or bspline")->capture_default_str();
  sub->add_option("--p", a->p, "Smoothing parameter p of the smoothing spline, in (0, 1]")->capture_default_str();
  sub->add_option("--bspline-m", a->bspline_m, "B-spline: data points per control point")->check(CLI::Range(1, 1000))->capture_default_str();
  sub->add_option("--step-mm", a->step_mm, "Spacing of the output path and gap profile")->check(CLI::Range(0.05, 100.0))->capture_default_str();
  return [a] { return run_reconstruct(*a); };
}

Run add_scan_sim(CLI::App& app) {
  auto a = std::make_shared<SimArgs>();
  auto* sub = app.add_subcommand(
      "scan-sim", "Simulate a segmented laser scan of a scenario's workpiece (lap or v_groove) with pixel noise, for reconstruct");
  sub->add_option("--config,-c", a->config, "Cell config (sensor calibration, image size)")->required()->type_name("CELL");
  sub->add_option("--scenario,-s", a->scenario, "Scenario file (the workpiece)")->required()->type_name("FILE");
  sub->add_option("--out,-o", a->out, "Output scan directory (created)")->required()->type_name("DIR");
  sub->add_option("--noise-px", a->p.noise_px, "Gaussian noise on each column's stripe row (px)")->check(CLI::Range(0.0, 10.0))->capture_default_str();
  sub->add_option("--spacing-mm", a->p.spacing_mm, "Profile spacing along the seam")->check(CLI::Range(0.02, 10.0))->capture_default_str();
  sub->add_option("--segment-mm", a->p.segment_mm, "Length of one straight scan segment")->check(CLI::Range(1.0, 1000.0))->capture_default_str();
  sub->add_option("--overrun-mm", a->p.overrun_mm, "Scan this far past both ends of the workpiece")->check(CLI::Range(0.0, 100.0))->capture_default_str();
  sub->add_option("--yaw-deg", a->p.yaw_deg, "Sensor turned about the torch axis, alternating per segment end")->check(CLI::Range(0.0, 30.0))->capture_default_str();
  sub->add_option("--lap-gap-mm", a->p.lap_gap_mm, "Lap: mean gap under the upper sheet")->check(CLI::Range(0.0, 5.0))->capture_default_str();
  sub->add_option("--lap-gap-wave-mm", a->p.lap_gap_wave_mm, "Lap: amplitude of the gap's variation along the seam")->check(CLI::Range(0.0, 5.0))->capture_default_str();
  sub->add_option("--pose-noise-mm", a->p.pose_noise_mm, "Error (std per axis) of each recorded segment-end position")->check(CLI::Range(0.0, 10.0))->capture_default_str();
  sub->add_option("--pose-noise-deg", a->p.pose_noise_deg, "Error (std per axis) of each recorded segment-end orientation")->check(CLI::Range(0.0, 10.0))->capture_default_str();
  sub->add_option("--seed", a->p.seed, "Noise seed")->capture_default_str();
  return [a] { return run_scan_sim(*a); };
}

}  // namespace seamtrack::cli
