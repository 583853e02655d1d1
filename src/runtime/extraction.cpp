#include "seamtrack/runtime/extraction.hpp"

namespace seamtrack::runtime {

namespace {
constexpr double kRadToDeg = 57.29577951308232;
float deg(double rad) { return static_cast<float>(rad * kRadToDeg); }
float px(double v) { return static_cast<float>(v); }
}  // namespace

extract::ExtractorParams extractor_params(const config::CellConfig& cell) {
  extract::ExtractorParams p;
  p.line.method = cell.tracking.extraction == config::ExtractionMethod::steger ? extract::CenterMethod::steger
                                                                               : extract::CenterMethod::barycentre;
  // joint.template (docs/config.md): the keys of the other joint types stay at their
  // defaults (the loader refuses them), which are FeatureParams' own.
  const config::JointTemplate& t = cell.joint.tmpl;
  extract::FeatureParams& f = p.features;
  f.deeper = t.deeper == config::DeeperDirection::down ? 1 : t.deeper == config::DeeperDirection::up ? -1 : 0;
  f.min_angle_between_lines_deg = deg(t.min_angle_rad);
  f.min_score_margin = px(t.min_score_margin);
  f.fillet_min_leg_px = px(t.fillet_min_leg_px);
  f.fillet_max_angle_deg = deg(t.fillet_max_angle_rad);
  f.fillet_max_step_px = px(t.fillet_max_step_px);
  f.fillet_max_round_px = px(t.fillet_max_round_px);
  f.butt_gap_px = px(t.butt_gap_px);
  f.butt_min_gap_px = px(t.butt_min_gap_px);
  f.butt_max_gap_px = px(t.butt_max_gap_px);
  f.butt_max_hilo_px = px(t.butt_max_hilo_px);
  f.lap_min_step_px = px(t.lap_min_step_px);
  f.lap_max_angle_deg = deg(t.lap_max_angle_rad);
  // The laser plane stands look_ahead_mm ahead of the torch: on a curving seam it cuts the
  // groove obliquely and the two bevels' angles in the plane differ by several degrees
  // (measured: up to ~6 deg on config/scenarios/v-groove-spatial.yaml with the torch on its
  // true target). The extractor's default (3 deg, for a sensor square to the seam) would
  // refuse those frames; the key's default, 8 deg, still refuses a false groove
  // (docs/pipeline.md).
  f.max_bevel_asymmetry_deg = deg(t.v_groove_max_bevel_asymmetry_rad);
  return p;
}

}  // namespace seamtrack::runtime
