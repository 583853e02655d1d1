// seamtrack sim: runs the daemon's tracking pipeline against the simulated cell in lockstep
// and measures it against the simulator's ground truth (docs/pipeline.md).
#include "cli.hpp"
#include "sim_common.hpp"
#include "seamtrack/simrun/sim_run.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>

namespace seamtrack::cli {
namespace {

struct Args {
  std::string config, scenario, trace, plot;
  bool json = false;
  SimJobArgs job;  // --job: a multi-weld job instead of one scenario
};

double r4(double x) { return std::isfinite(x) ? std::round(x * 1e4) / 1e4 : 0.0; }

bool write_trace(const std::string& file, const simrun::SimReport& r) {
  std::ofstream out(file);
  if (!out) return false;
  out << "t_s,state,status,tracking,s_mm,error_mm,orientation_deg,tool_x_mm,tool_y_mm,tool_z_mm,"
         "truth_x_mm,truth_y_mm,truth_z_mm,speed_mm_s,angular_deg_s,buffer_points,lookahead_mm\n";
  for (const simrun::SimTraceRow& row : r.trace) {
    out << fmt::format("{:.4f},{},{},{},{:.3f},{:.5f},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{},{:.3f}\n",
                       row.t_s, runtime::to_string(row.state), to_string(row.status), row.evaluated ? 1 : 0, row.s_mm,
                       row.error_mm, row.orientation_deg, row.tool_mm.x(), row.tool_mm.y(), row.tool_mm.z(),
                       row.truth_mm.x(), row.truth_mm.y(), row.truth_mm.z(), row.speed_mm_s, row.angular_deg_s,
                       row.buffer, row.lookahead_mm);
  }
  out.flush();
  return static_cast<bool>(out);
}

/// Two panels: the seam, the true target curve and the torch path projected on the two base
/// axes the seam spans most; the tracking error over the distance along the seam.
bool write_plot(const std::string& file, const simrun::SimReport& r) {
  std::ofstream out(file);
  if (!out) return false;
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  auto grow = [&](const Vec3& p) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  for (const Vec3& p : r.seam_mm) grow(p);
  for (const Vec3& p : r.target_mm) grow(p);
  for (const auto& row : r.trace) grow(row.tool_mm);
  const Vec3 ext = hi - lo;
  int ax = 0, ay = 1;
  if (ext.z() > std::min(ext.x(), ext.y())) {
    if (ext.x() < ext.y()) {
      ax = 2;
    } else {
      ay = 2;
    }
  }
  const double W = 900, H1 = 460, H2 = 240, M = 50;
  const double span = std::max({ext[ax], ext[ay], 1.0});
  const double k = std::min((W - 2 * M) / std::max(ext[ax], 1.0), (H1 - 2 * M) / std::max(ext[ay], 1.0));
  (void)span;
  auto px = [&](const Vec3& p) { return M + (p[ax] - lo[ax]) * k; };
  auto py = [&](const Vec3& p) { return H1 - M - (p[ay] - lo[ay]) * k; };
  const char* names = "xyz";
  out << fmt::format("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\" "
                     "font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
                     W, H1 + H2);
  auto polyline = [&](const std::vector<Vec3>& pts, const char* colour, double width) {
    out << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"" << width << "\" points=\"";
    for (const Vec3& p : pts) out << fmt::format("{:.1f},{:.1f} ", px(p), py(p));
    out << "\"/>\n";
  };
  polyline(r.seam_mm, "#999999", 3);
  polyline(r.target_mm, "#1f77b4", 1.5);
  std::vector<Vec3> path;
  for (const auto& row : r.trace) path.push_back(row.tool_mm);
  polyline(path, "#d62728", 1);
  out << fmt::format("<text x=\"{}\" y=\"20\">base {} (mm, horizontal) / {} (vertical): seam (grey), true target "
                     "curve (blue), torch tool point (red)</text>\n",
                     M, names[ax], names[ay]);
  // Error over distance.
  double emax = 0, smax = 1;
  for (const auto& row : r.trace) {
    if (!row.evaluated) continue;
    emax = std::max(emax, row.error_mm);
    smax = std::max(smax, row.s_mm);
  }
  emax = std::max(emax, 0.05);
  const double y0 = H1 + H2 - M, y1 = H1 + 10;
  out << fmt::format("<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\" stroke=\"black\"/>\n", M, y0, W - M);
  out << fmt::format("<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\" stroke=\"black\"/>\n", M, y0, y1);
  out << "<polyline fill=\"none\" stroke=\"#d62728\" stroke-width=\"1\" points=\"";
  for (const auto& row : r.trace) {
    if (!row.evaluated) continue;
    out << fmt::format("{:.1f},{:.1f} ", M + row.s_mm / smax * (W - 2 * M), y0 - row.error_mm / emax * (y0 - y1));
  }
  out << "\"/>\n";
  out << fmt::format("<text x=\"{}\" y=\"{}\">tracking error (mm, 0 … {:.3f}) over the distance along the seam "
                     "(mm, 0 … {:.0f}); mean {:.3f}, max {:.3f}</text>\n",
                     M + 10, y1 + 12, emax, smax, r.tracking_error_mm.mean, r.tracking_error_mm.max);
  out << "</svg>\n";
  out.flush();
  return static_cast<bool>(out);
}

int run(const Args& a) {
  int code = 0;
  auto in = load_sim_inputs(a.config, a.scenario, code);
  if (!in) return kBadInput;
  simrun::SimRunOptions opt;
  opt.keep_trace = !a.trace.empty() || !a.plot.empty();
  simrun::SimReport rep;
  std::string err;
  if (!simrun::run_sim(in->cell, in->scenario, opt, rep, err)) {
    std::cerr << a.scenario << ": " << err << '\n';
    return kBadInput;
  }
  if (!rep.watchdog_report.empty()) std::cerr << "seamtrack sim: " << rep.watchdog_report << '\n';
  int rc = rep.completed ? kOk : kFault;
  if (!a.trace.empty() && !write_trace(a.trace, rep)) {
    std::cerr << "seamtrack sim: cannot write " << a.trace << '\n';
    rc = rc == kOk ? kFailed : rc;
  }
  if (!a.plot.empty() && !write_plot(a.plot, rep)) {
    std::cerr << "seamtrack sim: cannot write " << a.plot << '\n';
    rc = rc == kOk ? kFailed : rc;
  }
  if (!a.json) {
    std::cout << fmt::format(
        "{} after {:.2f} s simulated: {} frames ({} valid), {} outliers rejected, {} queue drops\n"
        "tracking error mean {:.3f} max {:.3f} rmse {:.3f} mm; orientation error mean {:.2f} max {:.2f} deg\n"
        "tracked {:.1f} of {:.1f} mm; frame -> command processing p50 {:.3f} ms, p99 {:.3f} ms\n",
        rep.state, rep.sim_time_s, rep.frames, rep.frames_valid, rep.outliers_rejected, rep.queue_drops,
        rep.tracking_error_mm.mean, rep.tracking_error_mm.max, rep.tracking_error_mm.rmse,
        rep.orientation_error_deg.mean, rep.orientation_error_deg.max, rep.tracked_length_mm, rep.seam_length_mm,
        rep.latency_p50_ms, rep.latency_p99_ms);
    for (const simrun::FaultRecord& f : rep.fault_records) {
      std::cout << "fault: " << f.type;
      if (!f.cause.empty()) std::cout << fmt::format(" (scripted {} at {:.3f} s)", f.cause, f.at_s);
      std::cout << fmt::format(" latched at {:.3f} s", f.detected_s);
      if (f.detected_after_ms) std::cout << fmt::format(", detected after {:.1f} ms", *f.detected_after_ms);
      if (f.arc_off_after_ms) std::cout << fmt::format(", arc-off command {:.4f} ms after detection", *f.arc_off_after_ms);
      std::cout << '\n';
    }
    std::cout << fmt::format("arc: {}; burned {:.2f} s; {} at the end", rep.arc_on_s >= 0 ? fmt::format("on at {:.3f} s", rep.arc_on_s) : std::string("never on"),
                             rep.arc_burn_s, rep.arc_on_at_end ? "ON" : "off");
    if (rep.robot_stopped_after_ms) std::cout << fmt::format("; robot stopped {:.0f} ms after the end", *rep.robot_stopped_after_ms);
    std::cout << '\n';
    if (rep.metrics.exposure_changes > 0 || rep.metrics.exposure_errors > 0)
      std::cout << fmt::format("exposure: {} changes, shortest {:.0f} us; {} refused by the camera\n",
                               rep.metrics.exposure_changes, rep.metrics.exposure_min_s * 1e6,
                               rep.metrics.exposure_errors);
    if (rep.weld) std::cout << weld_text(rep.weld) << '\n';
  } else {
    nlohmann::ordered_json j;
    j["completed"] = rep.completed;
    j["state"] = rep.state;
    j["sim_time_s"] = r4(rep.sim_time_s);
    j["frames"] = rep.frames;
    j["frames_valid"] = rep.frames_valid;
    j["outliers_rejected"] = rep.outliers_rejected;
    j["queue_drops"] = rep.queue_drops;
    j["tracking_error_mm"] = {{"mean", r4(rep.tracking_error_mm.mean)},
                              {"max", r4(rep.tracking_error_mm.max)},
                              {"rmse", r4(rep.tracking_error_mm.rmse)}};
    nlohmann::ordered_json o;
    o["mean"] = r4(rep.orientation_error_deg.mean);
    o["max"] = r4(rep.orientation_error_deg.max);
    j["orientation_error_deg"] = o;
    j["seam_length_mm"] = r4(rep.seam_length_mm);
    j["tracked_length_mm"] = r4(rep.tracked_length_mm);
    nlohmann::ordered_json l;
    l["frame_to_command_p50"] = r4(rep.latency_p50_ms);
    l["frame_to_command_p99"] = r4(rep.latency_p99_ms);
    j["latency_ms"] = l;
    nlohmann::ordered_json faults = nlohmann::ordered_json::array();
    for (const simrun::FaultRecord& f : rep.fault_records) {
      nlohmann::ordered_json fo;
      fo["type"] = f.type;
      fo["at_s"] = r4(f.at_s);
      fo["detected_after_ms"] = f.detected_after_ms ? nlohmann::ordered_json(r4(*f.detected_after_ms)) : nullptr;
      fo["arc_off_after_ms"] = f.arc_off_after_ms ? nlohmann::ordered_json(r4(*f.arc_off_after_ms)) : nullptr;
      fo["cause"] = f.cause.empty() ? nullptr : nlohmann::ordered_json(f.cause);
      fo["detected_s"] = r4(f.detected_s);
      fo["arc_was_on"] = f.arc_was_on;
      faults.push_back(fo);
    }
    j["faults"] = faults;
    nlohmann::ordered_json arc;
    arc["on_s"] = rep.arc_on_s >= 0 ? nlohmann::ordered_json(r4(rep.arc_on_s)) : nullptr;
    arc["burn_s"] = r4(rep.arc_burn_s);
    arc["on_at_end"] = rep.arc_on_at_end;
    j["arc"] = arc;
    j["robot_stopped_after_ms"] =
        rep.robot_stopped_after_ms ? nlohmann::ordered_json(r4(*rep.robot_stopped_after_ms)) : nullptr;
    // Where the arc burned along the true seam (null: it never went on).
    j["weld"] = weld_json(rep.weld);
    std::cout << j.dump() << std::endl;
  }
  return rc;
}

}  // namespace

Run add_sim(CLI::App& app) {
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("sim", "Run the tracking pipeline against the simulated cell (lockstep) and measure it");
  sub->add_option("--config", args->config, "Cell configuration (YAML)")->required();
  auto* scenario = sub->add_option("--scenario", args->scenario, "Scenario (YAML): workpiece, imaging, start, faults");
  auto* job = sub->add_option("--job", args->job.job,
                              "Job (YAML, docs/localisation.md): run its welds from an unknown placement (docs/jobs.md)");
  scenario->excludes(job);
  sub->add_flag("--json", args->json, "Print the result as one JSON object (the last line of stdout)");
  sub->add_option("--trace", args->trace, "Write one CSV row per control cycle to this file")->excludes(job);
  sub->add_option("--plot", args->plot, "Draw seam, torch path and error over distance into this SVG file")->excludes(job);
  sub->add_option("--seed", args->job.seed, "With --job: the placement, cloud and images (default 1)")->needs(job);
  sub->add_option("--max-variation-mm", args->job.max_variation_mm,
                  "With --job: the parts' assembly variations, up to this (default 4)")->needs(job);
  sub->add_option("--welds", args->job.max_welds, "With --job: only the first N welds (default all)")->needs(job);
  return [args] {
    if (!args->job.job.empty()) {
      args->job.config = args->config;
      args->job.json = args->json;
      return run_sim_job(args->job);
    }
    if (args->scenario.empty()) {
      std::cerr << "seamtrack sim: --scenario FILE or --job FILE is required\n";
      return static_cast<int>(kBadInput);
    }
    return run(*args);
  };
}

}  // namespace seamtrack::cli
