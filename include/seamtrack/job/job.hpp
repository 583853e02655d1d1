#pragma once
// A multi-seam job: one YAML file per workpiece (MULTI §3.2, ASSY). It names the CAD model
// (one mesh file per part: STL, PLY or OBJ, in mm, all in the same CAD frame), the welds with
// MULTI Table 1's global parameters in the CAD frame, and the localisation parameters.
//
// Keys carry their unit (_mm, _deg); the structs hold mm and radians. Loading never throws:
// every problem of the file is reported at once as "file:line: key.path: what is wrong
// (expected ...)", through the shared schema reader (seamtrack/config/schema_reader.hpp).
// The key tables in docs/localisation.md are the schema below (job_schema()).
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/config/schema_reader.hpp"
#include "seamtrack/core/pose.hpp"

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace seamtrack::job {

/// One part of the CAD model (a mesh file). The reference part's pose is the workpiece
/// pose; the other parts' assembly variations (ASSY eq. 1) are relative to it.
struct Part {
  std::string name;
  std::string file;  // absolute (resolved against the job file's directory)
};

/// What changes at the posture-change point x_m (MULTI Table 1).
struct PostureChange {
  Vec3 at_mm = Vec3::Zero();   // x_m, CAD frame
  double travel_angle_rad = 0;  // alpha after x_m
  double work_angle_rad = 0;    // beta after x_m
  double pitch_mm = 0;          // d after x_m
};

/// One weld, MULTI Table 1's global parameters in the CAD frame.
struct Weld {
  std::string name;
  std::string part;                     // the part it is attached to (moves with it)
  config::JointType joint = config::JointType::fillet;
  Vec3 start_mm = Vec3::Zero();         // x0
  Vec3 end_mm = Vec3::Zero();           // x1
  Mat3 start_posture = Mat3::Identity();  // R_t: the torch's orientation at x0, CAD frame
  Vec3 scan_direction = Vec3::UnitX();  // Gamma, unit vector, CAD frame
  double travel_angle_rad = 0;          // alpha
  double work_angle_rad = 0;            // beta
  double pitch_mm = 0;                  // d: torch-to-seam distance
  std::optional<PostureChange> posture_change;  // x_m and the alpha, beta, d after it
};

/// How the initial pose is found: plane_sweep (the reference part's largest face on the
/// measured cloud's largest plane, yaw swept) or fpfh_ransac (FPFH features + RANSAC).
enum class GlobalAlignment { plane_sweep, fpfh_ransac };
const char* to_string(GlobalAlignment g);
inline constexpr std::array all_global_alignments{GlobalAlignment::plane_sweep, GlobalAlignment::fpfh_ransac};

/// Localisation parameters (MULTI §3.2.2, ASSY §3). Lengths in mm.
struct LocateParams {
  double model_sample_spacing_mm = 2;   // dense CAD cloud: one point per spacing^2 of area
  double voxel_mm = 3;                  // fine voxel grid (model and measured) for ICP
  double coarse_voxel_mm = 6;           // voxel grid for FPFH + RANSAC
  double max_depth_mm = 2500;           // Z_d: pass-through on the camera's Z (0 < z <= Z_d)
  double outlier_radius_mm = 10;        // radius outlier removal
  int outlier_min_neighbours = 4;
  bool remove_background_plane = true;  // drop the largest plane if it is larger than the model could show
  double background_plane_distance_mm = 6;
  GlobalAlignment global_alignment = GlobalAlignment::plane_sweep;
  int yaw_steps = 12;                   // plane_sweep: hypotheses over the full circle
  double feature_radius_mm = 30;        // FPFH radius (coarse voxel)
  double ransac_distance_mm = 9;       // RANSAC inlier distance
  int ransac_iterations = 50000;
  double icp_distance_mm = 10;          // first ICP stage; halved down to icp_final_distance_mm
  double icp_final_distance_mm = 2.5;
  double part_search_mm = 12;           // per-part: largest expected assembly variation
  double min_fitness = 0.6;             // refuse below (visibility-aware: Result::fitness)
  double max_rmse_mm = 2.0;             // refuse above
  std::uint32_t seed = 1;               // RANSAC seed
};

struct Job {
  std::string source_file;
  std::string name;
  std::vector<Part> parts;     // >= 1
  std::string reference_part;  // one of parts
  std::vector<Weld> welds;     // >= 1
  LocateParams locate;

  const Part* find_part(const std::string& part_name) const;
};

struct JobLoad {
  std::optional<Job> job;                   // set only when errors is empty
  std::vector<config::ConfigError> errors;  // every error of the file, in line order
  bool unreadable = false;
  bool ok() const { return job.has_value() && errors.empty(); }
};

/// Reads and validates a job file (mesh files must exist; they are not parsed here). Never throws.
JobLoad load_job(const std::string& path);
/// Same, from text; base_dir resolves relative mesh paths. Never throws.
JobLoad parse_job(const std::string& yaml_text, const std::string& file_name,
                  const std::string& base_dir);

const config::Schema& job_schema();

}  // namespace seamtrack::job
