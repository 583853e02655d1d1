#include "sim_common.hpp"

#include "cli.hpp"

#include <fmt/format.h>

#include <cmath>
#include <iostream>

namespace seamtrack::cli {

std::optional<SimInputs> load_sim_inputs(const std::string& config_path, const std::string& scenario_path,
                                         int& exit_code) {
  const config::LoadResult c = config::load_cell_config(config_path);
  const sim::ScenarioLoad s = sim::load_scenario(scenario_path);
  for (const auto& e : c.errors) std::cerr << e.to_string() << '\n';
  for (const auto& e : s.errors) std::cerr << e.to_string() << '\n';
  if (c.ok() && s.ok()) return SimInputs{*c.config, *s.scenario};
  // A missing or unreadable file is exit 1 only when nothing else is wrong: a bad scenario
  // or config is bad input (2).
  const bool bad = (!c.ok() && !c.unreadable) || (!s.ok() && !s.unreadable);
  exit_code = bad ? kBadInput : kFailed;
  return std::nullopt;
}

namespace {
nlohmann::json vec(const Vec2& v) { return {v.x(), v.y()}; }
nlohmann::json vec(const Vec3& v) { return {v.x(), v.y(), v.z()}; }
}  // namespace

nlohmann::ordered_json weld_json(const std::optional<simrun::SimReport::Weld>& w) {
  if (!w) return nullptr;
  auto r4 = [](double x) { return std::isfinite(x) ? std::round(x * 1e4) / 1e4 : 0.0; };
  nlohmann::ordered_json j;
  j["start_gap_mm"] = r4(w->start_gap_mm);
  j["end_gap_mm"] = r4(w->end_gap_mm);
  j["welded_mm"] = r4(w->welded_mm);
  return j;
}

std::string weld_text(const std::optional<simrun::SimReport::Weld>& w) {
  if (!w) return {};
  return fmt::format("weld: {:.1f} mm welded; the arc went on {:.2f} mm after the seam's start and off {:.2f} mm "
                     "before its end",
                     w->welded_mm, w->start_gap_mm, w->end_gap_mm);
}

nlohmann::json truth_json(const sim::FrameTruth& t) {
  nlohmann::json j;
  j["visible"] = t.visible;
  j["stripe"] = sim::to_string(t.stripe_status);
  j["s_mm"] = t.s_mm;
  j["seam_px"] = vec(t.seam_px);
  j["seam_base_mm"] = vec(t.seam_base_mm);
  nlohmann::json fpx = nlohmann::json::object(), fmm = nlohmann::json::object();
  for (const auto& f : t.features_px) fpx[std::string(f.name)] = vec(f.value);
  for (const auto& f : t.features_base_mm) fmm[std::string(f.name)] = vec(f.value);
  j["features_px"] = fpx;
  j["features_base_mm"] = fmm;
  j["corrupt"] = t.corrupt;
  if (t.corrupt) j["corrupt_kind"] = sim::to_string(t.corrupt_kind);
  const sim::AppliedEffects& e = t.effects;
  j["effects"] = {{"spatter_blobs", e.spatter_blobs}, {"spatter_streaks", e.spatter_streaks},
                  {"holes", e.holes},                 {"jump", e.jump},
                  {"reflections", e.reflections},     {"arc_glare", e.arc_glare}};
  return j;
}

}  // namespace seamtrack::cli
