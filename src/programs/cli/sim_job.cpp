// seamtrack sim --job: a multi-weld job in the simulated cell from an unknown placement
// (issue 9): the workpiece put down at random, its RGB-D cloud synthesised (clutter, noise,
// assembly variations), localised, and every weld searched, tracked and left with the arc
// off (simrun/job_sim.hpp).
#include "cli.hpp"
#include "sim_common.hpp"

#include <iostream>

#if SEAMTRACK_HAVE_LOCATE
#include "seamtrack/job/job.hpp"
#include "seamtrack/locate/locate.hpp"
#include "seamtrack/locate/synth.hpp"
#include "seamtrack/simrun/job_sim.hpp"
#include "../job_plan.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <iostream>
#include <map>
#include <numbers>
#include <random>
#endif

namespace seamtrack::cli {

#if !SEAMTRACK_HAVE_LOCATE
int run_sim_job(const SimJobArgs&) {
  std::cerr << "seamtrack sim --job: this build has no localisation (Open3D was not found: apt install libopen3d-dev)\n";
  return kFailed;
}
#else
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

double r4(double x) { return std::isfinite(x) ? std::round(x * 1e4) / 1e4 : 0.0; }
nlohmann::ordered_json vec(const Vec3& v) { return {r4(v.x()), r4(v.y()), r4(v.z())}; }

}  // namespace

int run_sim_job(const SimJobArgs& a) {
  const config::LoadResult c = config::load_cell_config(a.config);
  const job::JobLoad jl = job::load_job(a.job);
  for (const auto& e : c.errors) std::cerr << e.to_string() << '\n';
  for (const auto& e : jl.errors) std::cerr << e.to_string() << '\n';
  if (!c.ok() || !jl.ok()) return ((!c.ok() && !c.unreadable) || (!jl.ok() && !jl.unreadable)) ? kBadInput : kFailed;
  const config::CellConfig& cell = *c.config;
  const job::Job& job = *jl.job;

  auto made = locate::Localiser::from_job(job);
  if (!made.localiser) {
    std::cerr << a.job << ": " << made.error << '\n';
    return kBadInput;
  }
  const locate::Localiser& loc = *made.localiser;

  // The scene: the parts' meshes at the true placement, each with its true variation.
  Vec3 lo = Vec3::Constant(1e18), hi = -lo;
  for (const locate::PartModel& p : loc.parts())
    for (const Vec3& v : p.mesh.vertices) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  // The placement nobody told the controller, every part but the reference tacked off its place.
  std::vector<std::string> moving;
  for (const job::Part& p : job.parts)
    if (p.name != job.reference_part) moving.push_back(p.name);
  const locate::JobScene js = locate::random_job_scene(a.seed, 0.5 * (lo + hi), moving, a.max_variation_mm);
  const locate::Placement& scene = js.placement;
  locate::ScanSpec spec;
  spec.base_T_cad = scene.base_T_cad;
  spec.variations = js.variations;
  spec.base_T_camera = scene.base_T_camera;
  spec.seed = a.seed;
  const locate::Cloud cloud = locate::synthetic_scan(loc.parts(), spec);
  const locate::Result found = loc.locate(cloud, scene.base_T_camera);

  // The truth, in the form welds_in_base() takes.
  const locate::Result truth = locate::true_result(job, scene.base_T_cad, js.variations);

  nlohmann::ordered_json j;
  nlohmann::ordered_json jl_json;
  const Transform err_t = scene.base_T_cad.inverse() * found.base_T_cad;
  jl_json["status"] = locate::to_string(found.status);
  jl_json["reason"] = found.reason;
  jl_json["fitness"] = r4(found.fitness);
  jl_json["rmse_mm"] = r4(found.rmse_mm);
  jl_json["seconds"] = r4(found.seconds);
  jl_json["pose_error_mm"] = r4(err_t.translation().norm());
  jl_json["pose_error_deg"] = r4(rotation_angle_between(Mat3::Identity(), err_t.linear()) / kDeg);
  nlohmann::ordered_json parts = nlohmann::ordered_json::array();
  for (const locate::PartResult& pr : found.parts) {
    if (pr.reference) continue;
    const auto v = js.variations.find(pr.name);
    const Transform tv = v == js.variations.end() ? Transform::Identity() : v->second;
    // Both as the shift of the part's centre (the variation turns the part a little too, so
    // its translation alone is not the centre's shift): the mean of its mesh's vertices.
    Vec3 centre = Vec3::Zero();
    for (const locate::PartModel& pm : loc.parts())
      if (pm.name == pr.name && !pm.mesh.vertices.empty()) {
        for (const Vec3& x : pm.mesh.vertices) centre += x;
        centre /= static_cast<double>(pm.mesh.vertices.size());
      }
    nlohmann::ordered_json pj;
    pj["name"] = pr.name;
    pj["found_shift_mm"] = pr.ok ? vec(pr.centroid_shift_mm) : nlohmann::ordered_json(nullptr);
    pj["true_shift_mm"] = vec(tv * centre - centre);
    pj["ok"] = pr.ok;
    parts.push_back(pj);
  }
  jl_json["parts"] = parts;
  j["localisation"] = jl_json;

  if (!found.ok()) {
    j["completed"] = false;
    j["welds"] = nlohmann::ordered_json::array();
    if (a.json) {
      std::cout << j.dump() << std::endl;
    } else {
      std::cout << "localisation refused: " << found.reason << '\n';
    }
    return kFault;
  }

  const std::vector<locate::WeldInBase> planned = locate::welds_in_base(job, found);
  const std::vector<locate::WeldInBase> real = locate::welds_in_base(job, truth);
  std::vector<simrun::SimJobWeld> welds;
  for (std::size_t i = 0; i < planned.size() && (a.max_welds <= 0 || static_cast<int>(i) < a.max_welds); ++i) {
    const job::Weld& w = job.welds[i];
    simrun::SimJobWeld sw;
    static_cast<runtime::JobWeldPlan&>(sw) = programs::plan_weld(w, planned[i]);
    sw.truth.joint = w.joint;
    sw.truth.groove_angle_rad = 90 * kDeg;  // the simulator's fillet: plates square
    sw.truth.seam_points_mm = {real[i].start_mm, real[i].end_mm};
    sw.truth.up = -real[i].start_posture.col(2);  // out of the corner, toward the torch
    welds.push_back(sw);
  }
  simrun::SimJobOptions opt;
  opt.seed = a.seed;
  // Clearance between welds above the whole workpiece as localised: the top of the model's
  // bounding box along the CAD Z (the tallest stiffener), the CAD Z being the panel's up.
  opt.transit.up = found.base_T_cad.linear().col(2);
  opt.transit.plane_point_mm = found.base_T_cad * Vec3(0, 0, hi.z());
  opt.transit.clearance_mm = 30;
  opt.imaging.pixel_noise = 2;
  simrun::SimJobReport rep;
  std::string err;
  if (!simrun::run_job_sim(cell, welds, opt, rep, err)) {
    std::cerr << a.job << ": " << err << '\n';
    return kBadInput;
  }

  nlohmann::ordered_json jw = nlohmann::ordered_json::array();
  for (const simrun::SimWeldReport& w : rep.welds) {
    nlohmann::ordered_json o;
    o["name"] = w.name;
    o["search"] = to_string(w.search);
    o["search_frames"] = w.search_frames;
    o["planned_start_error_mm"] = r4(w.planned_start_error_mm);
    o["start_error_mm"] = w.search == StartSearchStatus::found ? nlohmann::ordered_json(r4(w.start_error_mm)) : nullptr;
    o["state"] = w.tracked ? w.tracking.state : std::string("NOT_STARTED");
    o["tracking_error_mm"] = {{"mean", r4(w.tracking.tracking_error_mm.mean)},
                              {"max", r4(w.tracking.tracking_error_mm.max)},
                              {"rmse", r4(w.tracking.tracking_error_mm.rmse)}};
    o["arc_burn_s"] = r4(w.tracking.arc_burn_s);
    o["arc_on_at_end"] = w.tracking.arc_on_at_end;
    o["weld"] = weld_json(w.tracked ? w.tracking.weld : std::nullopt);
    o["arc_off_for_transit"] = w.transit.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(w.arc_off_for_transit);
    o["transit_waypoints"] = w.transit.size();
    if (w.transit.empty()) {
      o["transit"] = nullptr;
    } else {
      o["transit"] = {{"reached", w.flight.reached},
                      {"time_s", r4(w.flight.time_s)},
                      {"path_mm", r4(w.flight.path_mm)},
                      {"min_clearance_mm", r4(w.flight.min_clearance_mm)},
                      {"max_speed_mm_s", r4(w.flight.max_speed_mm_s)},
                      {"final_error_mm", r4(w.flight.final_error_mm)}};
    }
    o["posture_change_at_mm"] = w.posture_change_s_mm < 0 ? nlohmann::ordered_json(nullptr)
                                                          : nlohmann::ordered_json(r4(w.posture_change_s_mm));
    jw.push_back(o);
  }
  j["welds"] = jw;
  j["completed"] = rep.completed;
  if (a.json) {
    std::cout << j.dump() << std::endl;
  } else {
    std::cout << fmt::format("localised in {:.2f} s: fitness {:.3f}, rmse {:.3f} mm; pose off by {:.3f} mm, {:.4f} deg\n",
                             found.seconds, found.fitness, found.rmse_mm, err_t.translation().norm(),
                             rotation_angle_between(Mat3::Identity(), err_t.linear()) / kDeg);
    for (const simrun::SimWeldReport& w : rep.welds) {
      std::cout << fmt::format("{}: start {} ({} frames), planned {:.2f} mm off, found {:.3f} mm off; {}, tracking "
                               "error mean {:.3f} max {:.3f} mm; arc {:.1f} s, {} at the end\n",
                               w.name, to_string(w.search), w.search_frames, w.planned_start_error_mm, w.start_error_mm,
                               w.tracked ? w.tracking.state : std::string("not started"),
                               w.tracking.tracking_error_mm.mean, w.tracking.tracking_error_mm.max,
                               w.tracking.arc_burn_s, w.tracking.arc_on_at_end ? "ON" : "off");
      if (w.tracked && w.tracking.weld) std::cout << "  " << weld_text(w.tracking.weld) << '\n';
      if (!w.transit.empty())
        std::cout << fmt::format("  transit to the next weld: {}, {:.1f} s, {:.0f} mm, crossing at least {:.1f} mm "
                                 "above the workpiece's top, {:.2f} mm off at the end\n",
                                 w.flight.reached ? "reached" : "NOT reached", w.flight.time_s, w.flight.path_mm,
                                 w.flight.min_clearance_mm, w.flight.final_error_mm);
    }
    std::cout << (rep.completed ? "job completed\n" : "job NOT completed\n");
  }
  return rep.completed ? kOk : kFault;
}

#endif

}  // namespace seamtrack::cli
