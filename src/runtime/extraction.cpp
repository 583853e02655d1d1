#include "seamtrack/runtime/extraction.hpp"

#include <algorithm>

namespace seamtrack::runtime {

extract::ExtractorParams extractor_params(const config::CellConfig& cell) {
  extract::ExtractorParams p;
  p.line.method = cell.tracking.extraction == config::ExtractionMethod::steger ? extract::CenterMethod::steger
                                                                               : extract::CenterMethod::barycentre;
  // The laser plane stands look_ahead_mm ahead of the torch: on a curving seam it cuts the
  // groove obliquely and the two bevels' angles in the plane differ by several degrees
  // (measured: up to ~6 deg on config/scenarios/v-groove-spatial.yaml with the torch on its
  // true target). The extractor's default (3 deg, for a sensor square to the seam) would
  // refuse those frames; 8 deg still refuses a false groove (docs/pipeline.md).
  p.features.max_bevel_asymmetry_deg = std::max(p.features.max_bevel_asymmetry_deg, 8.0f);
  return p;
}

}  // namespace seamtrack::runtime
