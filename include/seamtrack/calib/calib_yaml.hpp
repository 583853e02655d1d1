#pragma once
// The YAML each calibration step writes: a `calibration:` mapping with exactly the keys of
// a cell config's calibration section (config/sim-cell.yaml, docs/config.md), so it drops
// into the cell config. Each step writes what it determined plus what it was given (the
// plane step copies the intrinsics it used, the hand-eye step both), so the last file is a
// complete calibration section.
#include "seamtrack/core/camera_model.hpp"
#include "seamtrack/core/pose.hpp"
#include "seamtrack/core/sensor_model.hpp"

#include <optional>
#include <string>
#include <vector>

namespace seamtrack::calib {

struct CalibrationSection {
  std::optional<Intrinsics> intrinsics;
  std::optional<Distortion> distortion;
  std::optional<LaserPlane> laser_plane;
  std::optional<Transform> tool_T_camera;
  std::optional<Transform> base_T_camera;  // fixed sensor: not a cell-config key (written as a comment block)
  std::vector<std::string> comments;       // written as '# ' lines at the top
};

/// "calibration:\n  intrinsics: ...". Numbers with enough digits to round-trip the values
/// that matter (1e-6 px, 1e-7 normalised, 1e-5 mm, 1e-6 deg).
std::string to_yaml(const CalibrationSection& c);

/// Reads the calibration section of a file's text: a cell config or a file written by
/// to_yaml (the `calibration:` mapping at the top level). Missing parts stay nullopt.
/// Throws CalibError(bad_input) "file: what is wrong" on bad YAML or bad values.
CalibrationSection parse_calibration_yaml(const std::string& text, const std::string& file_name);

/// Merges b over a (b's parts win).
CalibrationSection merged(const CalibrationSection& a, const CalibrationSection& b);

}  // namespace seamtrack::calib
