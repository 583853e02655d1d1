#pragma once
// The bridge between the cell config and the (config-free) extraction library.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/extract/extractor.hpp"
#include "seamtrack/extract/features.hpp"

namespace seamtrack::runtime {

/// The extractor's joint for the cell's joint type.
constexpr extract::Joint to_extract_joint(config::JointType t) {
  switch (t) {
    case config::JointType::v_groove: return extract::Joint::v_groove;
    case config::JointType::fillet: return extract::Joint::fillet;
    case config::JointType::lap: return extract::Joint::lap;
    case config::JointType::butt: return extract::Joint::butt;
  }
  return extract::Joint::v_groove;
}

/// The extractor's parameters for the cell (centre-line method from tracking.extraction; the
/// bevel asymmetry allowed for a laser plane that cuts a curving seam obliquely).
extract::ExtractorParams extractor_params(const config::CellConfig& cell);

}  // namespace seamtrack::runtime
