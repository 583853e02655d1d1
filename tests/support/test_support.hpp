#pragma once
// Helpers shared by the unit and allocation tests (header-only; tests/support is on their
// include path). Test set-up that more than one test file needs lives here, once.
#include "seamtrack/config/cell_config.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

namespace seamtrack::test {

/// The real laser-stripe images: ../shared/data/real-stripes beside the source tree, or
/// $SEAMTRACK_REAL_STRIPES (tests/programs/real_images_missing.sh points it at nothing).
inline std::string real_stripes_dir() {
  const char* d = std::getenv("SEAMTRACK_REAL_STRIPES");
  return d != nullptr && *d != '\0' ? std::string(d) : std::string(SEAMTRACK_SOURCE_DIR) + "/../shared/data/real-stripes";
}

/// CI=true: a test that needs data fails when the data is missing.
inline bool on_ci() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

/// Whether the real images are there. If not: the test fails on CI (CI=true) and elsewhere
/// says loudly that `what` is not checked (the caller then returns or skips).
inline bool have_real_stripes(const std::string& what) {
  const std::string d = real_stripes_dir();
  std::error_code ec;
  if (std::filesystem::is_directory(d, ec)) return true;
  if (on_ci()) {
    ADD_FAILURE() << "CI=true and the real images are missing: " << d << " (" << what << ")";
  } else {
    std::fprintf(stderr, "\n*** %s not found: %s is NOT checked (SKIPPED) ***\n\n", d.c_str(), what.c_str());
  }
  return false;
}

/// `text` with the first occurrence of `from` replaced by `to`; a missing `from` is a test bug.
inline std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << "test bug: '" << from << "' not in the text";
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

/// Error messages one per line, indented (for assertion messages).
inline std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& e : v) s += "  " + e + "\n";
  return s;
}

/// The reference simulated cell, config/sim-cell.yaml (fails the test if it does not load).
inline config::CellConfig sim_cell() {
  const auto r = config::load_cell_config(std::string(SEAMTRACK_SOURCE_DIR) + "/config/sim-cell.yaml");
  EXPECT_TRUE(r.ok()) << "config/sim-cell.yaml does not load";
  return r.config.value_or(config::CellConfig{});
}

/// The smallest valid cell config: only the required keys. Tests refer to its line numbers:
/// keep it as it is.
inline const std::string kMinimalCell = R"(cell:
  name: t
camera:
  backend: sim
  width_px: 1536
  height_px: 1024
calibration:
  intrinsics: {fx_px: 3000, fy_px: 3000, cx_px: 768, cy_px: 512}
  laser_plane: {a: 0, b: 0.906308, c: 0.422618, d_mm: -63.39}
  hand_eye:
    tool_T_camera: {xyz_mm: [0, 0, 100], rpy_deg: [0, 0, 0]}
joint:
  type: v_groove
tracking:
  travel_speed_mm_s: 10
robot:
  backend: sim
welder:
  backend: sim
)";

}  // namespace seamtrack::test
