// seamtrack extract: joint feature points from laser-stripe images, one JSON line per image.
#include "cli.hpp"
#include "gray_image.hpp"
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/extract/extractor.hpp"
#include "seamtrack/runtime/extraction.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <vector>

namespace seamtrack::cli {
namespace {

struct Args {
  std::string joint, config, draw, line_csv, method = "barycentre";
  bool sequence = false;
  std::vector<std::string> images;
};

std::optional<extract::Joint> joint_from(const std::string& s) {
  if (s == "v_groove") return extract::Joint::v_groove;
  if (s == "fillet") return extract::Joint::fillet;
  if (s == "lap") return extract::Joint::lap;
  if (s == "butt") return extract::Joint::butt;
  return std::nullopt;
}

nlohmann::json px(const Vec2& p) { return {p.x(), p.y()}; }


// One row per column: u, v (sub-pixel, empty when no stripe), the column's state, its peak
// gray and the stripe's width there.
bool write_line_csv(const std::string& dir, const std::string& file, const extract::CenterLine& line) {
  const std::string out = (std::filesystem::path(dir) / std::filesystem::path(file).stem()).string() + ".csv";
  std::ofstream f(out);
  if (!f) return false;
  f << "u,v,state,peak,width_px\n";
  for (int u = 0; u < line.width; ++u) {
    const auto i = static_cast<std::size_t>(u);
    const bool ok = line.state[i] == extract::ColumnState::ok;
    f << u << ',';
    if (line.state[i] != extract::ColumnState::none) f << line.v[i];
    f << ',' << extract::to_string(line.state[i]) << ',' << line.peak[i] << ',' << (ok ? line.stripe_width[i] : 0.f) << '\n';
  }
  return static_cast<bool>(f);
}

void draw(const std::string& dir, const std::string& file, const cv::Mat& gray, const extract::ExtractResult& r) {
  cv::Mat c;
  cv::cvtColor(gray, c, cv::COLOR_GRAY2BGR);
  const extract::CenterLine& l = *r.line;
  for (int u = 0; u < l.width; ++u) {
    if (l.ok(u)) {
      const int v = static_cast<int>(std::lround(l.v[static_cast<std::size_t>(u)]));
      if (v >= 0 && v < c.rows) c.at<cv::Vec3b>(v, u) = cv::Vec3b(0, 255, 0);
    }
  }
  for (const auto& line : r.features.lines) {
    const extract::FittedLine& fl = line.value;
    if (std::abs(fl.dir.x()) < 1e-6) continue;  // a vertical line has no column range to draw over
    const auto at = [&](int u) { return Vec2(fl.point + fl.dir * ((u - fl.point.x()) / fl.dir.x())); };
    const Vec2 a = at(fl.u0), b = at(fl.u1);
    cv::line(c, cv::Point2d(a.x(), a.y()), cv::Point2d(b.x(), b.y()), cv::Scalar(255, 128, 0), 1, cv::LINE_AA);
  }
  for (const auto& p : r.features.points) {
    cv::circle(c, cv::Point2d(p.value.x(), p.value.y()), 6, cv::Scalar(0, 0, 255), 1, cv::LINE_AA);
    cv::putText(c, std::string(p.name), cv::Point2d(p.value.x() + 8, p.value.y() - 8), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(0, 0, 255), 1, cv::LINE_AA);
  }
  if (r.valid) {
    cv::drawMarker(c, cv::Point2d(r.seam_px.x(), r.seam_px.y()), cv::Scalar(0, 255, 255), cv::MARKER_CROSS, 24, 2);
  } else {
    cv::putText(c, std::string("not valid: ") + r.reason, cv::Point(20, 40), cv::FONT_HERSHEY_SIMPLEX, 1.0,
                cv::Scalar(0, 0, 255), 2, cv::LINE_AA);
  }
  const std::filesystem::path out = std::filesystem::path(dir) / (std::filesystem::path(file).stem().string() + ".png");
  if (!cv::imwrite(out.string(), c)) std::cerr << "seamtrack extract: cannot write " << out.string() << '\n';
}

int run(const Args& a) {
  std::optional<config::CellConfig> cell;
  if (!a.config.empty()) {
    auto loaded = config::load_cell_config(a.config);
    if (!loaded.ok()) {
      for (const auto& e : loaded.errors) std::cerr << e.to_string() << '\n';
      return loaded.unreadable ? kFailed : kBadInput;
    }
    cell = std::move(*loaded.config);
  }
  extract::Joint joint{};
  if (!a.joint.empty()) {
    const auto j = joint_from(a.joint);
    if (!j) {
      std::cerr << "seamtrack extract: --joint: unknown joint type '" << a.joint
                << "' (expected one of: v_groove, fillet, lap, butt)\n";
      return kBadInput;
    }
    joint = *j;
  } else if (cell) {
    joint = runtime::to_extract_joint(cell->joint.type);
  } else {
    std::cerr << "seamtrack extract: --joint is required without --config\n";
    return kBadInput;
  }
  // With a cell config: its joint template and extraction settings, as the daemon runs them.
  extract::ExtractorParams params = cell ? runtime::extractor_params(*cell) : extract::ExtractorParams{};
  if (a.method == "steger") {
    params.line.method = extract::CenterMethod::steger;
  } else if (a.method != "barycentre") {
    std::cerr << "seamtrack extract: --method: unknown method '" << a.method << "' (expected barycentre or steger)\n";
    return kBadInput;
  }
  if (!a.line_csv.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.line_csv, ec);
    if (ec) {
      std::cerr << "seamtrack extract: --line-csv " << a.line_csv << ": " << ec.message() << '\n';
      return kFailed;
    }
  }
  if (!a.draw.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.draw, ec);
    if (ec) {
      std::cerr << "seamtrack extract: --draw " << a.draw << ": " << ec.message() << '\n';
      return kFailed;
    }
  }
  std::optional<SensorModel> sensor;
  if (cell) sensor = cell->calibration.sensor_model();

  std::unique_ptr<extract::Extractor> x;
  int x_w = 0, x_h = 0;
  int unreadable = 0;
  for (const std::string& file : a.images) {
    nlohmann::json j;
    j["file"] = file;
    cv::Mat gray;
    std::string why;
    if (!read_gray(file, gray, why)) {
      j["valid"] = false;
      j["reason"] = why;
      std::cout << j.dump() << std::endl;
      ++unreadable;
      continue;
    }
    if (!x || gray.cols != x_w || gray.rows != x_h) {
      // A new image size: a new extractor (start-up work, outside the timed call).
      x = std::make_unique<extract::Extractor>(joint, gray.cols, gray.rows, params, sensor);
      x_w = gray.cols;
      x_h = gray.rows;
    } else if (!a.sequence) {
      x->reset();
    }
    const GrayView view{gray.data, gray.cols, gray.rows, static_cast<int>(gray.step)};
    const auto t0 = std::chrono::steady_clock::now();
    const extract::ExtractResult& r = x->process(view);
    const auto t1 = std::chrono::steady_clock::now();
    j["valid"] = r.valid;
    if (!r.valid) j["reason"] = r.reason;
    if (r.valid) j["seam_px"] = px(r.seam_px);
    nlohmann::json feats = nlohmann::json::object();
    for (const auto& p : r.features.points) feats[std::string(p.name)] = px(p.value);
    j["features_px"] = feats;
    if (r.valid && sensor) {
      if (r.has_3d) {
        j["seam_cam_mm"] = {r.seam_cam_mm.x(), r.seam_cam_mm.y(), r.seam_cam_mm.z()};
      } else {
        j["seam_cam_mm"] = nullptr;
      }
    }
    j["confidence"] = r.features.confidence;
    j["candidates"] = r.features.candidates;
    if (r.features.candidates > 1) {
      j["runner_up"] = {{"seam_px", px(r.features.runner_up_px)}, {"score", r.features.runner_up_score}};
    }
    if (r.features.deeper != 0) j["deeper"] = r.features.deeper > 0 ? "+v" : "-v";
    nlohmann::json segs = nlohmann::json::array();
    for (int i = 0; i < r.features.segment_count; ++i) segs.push_back(r.features.segment_length_px[static_cast<std::size_t>(i)]);
    j["segments_px"] = segs;
    j["stripe_columns"] = r.line->valid_count;
    j["time_ms"] = std::chrono::duration<double, std::milli>(t1 - t0).count();
    std::cout << j.dump() << std::endl;
    if (!a.draw.empty()) draw(a.draw, file, gray, r);
    if (!a.line_csv.empty() && !write_line_csv(a.line_csv, file, *r.line)) {
      std::cerr << "seamtrack extract: --line-csv " << a.line_csv << ": cannot write\n";
      return kFailed;
    }
  }
  return unreadable == 0 ? kOk : kFailed;
}

}  // namespace

Run add_extract(CLI::App& app) {
  auto* sub = app.add_subcommand("extract", "Joint feature points from laser-stripe images (one JSON line per image)");
  auto a = std::make_shared<Args>();
  sub->add_option("--joint,-j", a->joint, "Joint type: v_groove | fillet | lap | butt (default: the cell's joint.type)");
  sub->add_option("--config,-c", a->config, "Cell config: adds the seam point in the camera frame (seam_cam_mm)")
      ->type_name("CELL");
  sub->add_option("--draw", a->draw, "Write each image with the stripe, lines and points drawn over it")->type_name("DIR");
  sub->add_option("--line-csv", a->line_csv,
                  "Write each image's centre line as CSV (u, v, state, peak, width per column): "
                  "why a stretch of stripe was left out")
      ->type_name("DIR");
  sub->add_flag("--sequence", a->sequence, "Treat the images as consecutive frames (ROI tracking and Kalman)");
  sub->add_option("--method", a->method, "Centre-line method: barycentre | steger")->capture_default_str();
  sub->add_option("IMAGE", a->images, "Images (8-bit mono; colour is converted)")->required();
  return [a] { return run(*a); };
}

}  // namespace seamtrack::cli
