#pragma once
// One seam taught in the robot's base frame (issue 21: a single seam is a job of one weld):
// where it starts, which way it runs, optionally where it ends. No CAD model, no
// localisation: `seamtrackd --weld FILE` runs it as the job runner runs a job's weld (move
// to the scan pose, search the exact start, back onto it, track with the arc on from the
// start to the end). docs/jobs.md, "A single seam".
//
//   name: root pass                  # optional
//   joint: v_groove                  # optional; must be the cell's joint.type
//   start_mm: [400, -120, 200]       # the start as taught (the search finds it exactly)
//   direction: [0, 1, 0]             # the seam's direction at the start (any length)
//   normal: [0, 0, 1]                # out of the joint: a V-groove's or lap's plate normal,
//                                    #   a fillet's bisector (default +Z of the base)
//   end_mm: [400, 130, 200]          # optional: the arc off where the seam crosses the
//   length_mm: 250                   #   plane through it (or start + length along direction);
//                                    #   neither: where the plates end
//   search: true                     # false: no start search, the arc on at the measured start
//   clearance_mm: 30                 # the move to the scan pose comes down from this high
//
// Loading never throws: every problem is reported at once as "file:line: key: what is wrong
// (expected ...)", through the shared schema reader.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/config/schema_reader.hpp"
#include "seamtrack/core/pose.hpp"

#include <optional>
#include <string>
#include <vector>

namespace seamtrack::job {

struct TaughtWeld {
  std::string name;
  std::optional<config::JointType> joint;
  Vec3 start_mm = Vec3::Zero();
  Vec3 direction = Vec3::UnitX();  // unit
  Vec3 normal = Vec3::UnitZ();     // unit, square to direction
  std::optional<Vec3> end_mm;      // end_mm, or start_mm + length_mm * direction
  bool search = true;
  double clearance_mm = 30;
  std::string source_file;
  /// The torch's attitude on the seam at the start: X along the direction, Z into the joint
  /// (-normal), Y = Z x X (the tracking angles turn it from there).
  Mat3 start_posture() const;
};

struct TaughtWeldLoad {
  std::optional<TaughtWeld> weld;           // set only when errors is empty
  std::vector<config::ConfigError> errors;  // every error of the file, in line order
  bool unreadable = false;
  bool ok() const { return weld.has_value() && errors.empty(); }
};

TaughtWeldLoad load_taught_weld(const std::string& path);
TaughtWeldLoad parse_taught_weld(const std::string& yaml_text, const std::string& file_name);
const config::Schema& taught_weld_schema();

}  // namespace seamtrack::job
