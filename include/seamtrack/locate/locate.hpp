#pragma once
// Workpiece localisation (MULTI §3.2.2) and assembly variations (ASSY §3, eq. 1).
//
// The CAD model (one mesh per part) is sampled into a dense cloud (with the triangles'
// normals) and voxel down-sampled; the measured RGB-D cloud is filtered (pass-through on the
// camera's Z up to Z_d, voxel grid, background plane, radius outlier removal). A global
// alignment (plane + principal axes hypotheses screened by a visibility-aware ray fit, or
// FPFH + RANSAC) is refined by point-to-plane
// ICP on the whole model, then by point-to-mesh ICP (exact closest points on the mesh) of the
// reference part alone on the camera's unfiltered points: that is the workpiece pose. Each
// other part is then matched on its own the same way (on the measured points near that part
// that the reference part does not explain), which gives its assembly variation T_AV. Only
// what the camera can see counts in the fitness: each measured point's ray is cast on the posed
// assembly, and a part is judged on the rays that meet it first (on it, or beyond it).
//
// Open3D does the work (in src/locate/*.cpp only); this header uses Eigen types only.
// Units: mm and radians. Nothing here throws.
#include "seamtrack/core/pose.hpp"
#include "seamtrack/job/job.hpp"

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace seamtrack::locate {

using Cloud = std::vector<Vec3>;

/// A triangle mesh; triangles index vertices, counter-clockwise seen from outside.
struct Mesh {
  std::vector<Vec3> vertices;
  std::vector<Eigen::Vector3i> triangles;
  double area_mm2() const;
};

// ---- files (Open3D io) ----
struct MeshRead {
  std::optional<Mesh> mesh;
  std::string error;  // "FILE: ..." when mesh is empty
};
/// STL, PLY or OBJ. An empty or unreadable mesh is an error.
MeshRead read_mesh(const std::string& path);
/// By extension: .stl (binary), .ply, .obj. Returns "" or the error.
std::string write_mesh(const std::string& path, const Mesh& mesh);

struct CloudRead {
  std::optional<Cloud> cloud;
  std::string error;
};
/// PLY, PCD, XYZ (whatever Open3D reads). An empty or unreadable cloud is an error.
CloudRead read_cloud(const std::string& path);
/// By extension (.ply binary, .pcd, .xyz). Returns "" or the error.
std::string write_cloud(const std::string& path, const Cloud& cloud);

// ---- building blocks (exposed for the tests) ----
struct OrientedCloud {
  Cloud points;
  Cloud normals;  // unit, outward (from the mesh's triangles)
};
/// Dense cloud of the mesh's surface: about area / spacing^2 points, Poisson-disk.
OrientedCloud sample_mesh(const Mesh& mesh, double spacing_mm, std::uint32_t seed);
/// Voxel grid (one point per occupied voxel, the mean).
Cloud voxel_down_sample(const Cloud& cloud, double voxel_mm);

struct FilterStats {
  std::size_t input = 0;
  std::size_t after_pass_through = 0;
  std::size_t after_voxel = 0;
  std::size_t after_outliers = 0;
  std::size_t background_plane = 0;  // points removed as the background plane (locate())
};
/// MULTI §3.2.2 filter of a camera-frame cloud: non-finite points dropped, pass-through
/// 0 < z <= max_depth_mm, voxel grid voxel_mm, the background plane (when
/// remove_background_plane and model_area_mm2 > 0: the largest plane if its area is more than
/// half model_area_mm2), radius outlier removal. Camera frame out.
Cloud filter_measured(const Cloud& camera_cloud, const job::LocateParams& p, FilterStats* stats,
                      double model_area_mm2 = 0);

// ---- localisation ----
struct PartModel {
  std::string name;
  Mesh mesh;  // CAD frame, mm
};

enum class Status { ok, poor_match, no_points };
const char* to_string(Status s);

struct PartResult {
  std::string name;
  bool reference = false;
  Transform base_T_part = Transform::Identity();  // where the part's CAD frame is
  /// ASSY eq. 1: base_T_part = base_T_cad * variation (the part's displacement in the CAD
  /// frame from its nominal place). Identity for the reference part.
  Transform variation = Transform::Identity();
  Vec3 centroid_shift_mm = Vec3::Zero();  // variation applied to the part's centroid, CAD frame
  /// Visibility-aware fit: of the camera's measured points whose ray meets the part (at its
  /// pose, in the posed assembly) first, the share that lie on it (within
  /// icp_final_distance_mm, along the ray) rather than beyond it; points in front of it
  /// (something hides it) do not count. What min_fitness judges.
  double fitness = 0;
  std::size_t visible_points = 0;  // the measured points it was judged on (hits + misses)
  double sample_fitness = 0;  // share of its camera-facing, unhidden model samples with a measured point near
  double rmse_mm = 0;
  std::size_t measured_points = 0;  // measured points it was matched on
  bool ok = false;
  std::string reason;  // why not ok
};

struct Result {
  Status status = Status::no_points;
  std::string reason;                             // why not ok; "" when ok
  Transform base_T_cad = Transform::Identity();   // the workpiece pose (its reference part)
  double fitness = 0;      // whole assembly, each part at its own pose (visibility-aware, as a part's)
  std::size_t visible_points = 0;
  double sample_fitness = 0;  // whole assembly, share of the camera-facing model samples matched
  double rmse_mm = 0;
  double global_fitness = 0;  // of the RANSAC alignment (coarse)
  std::vector<PartResult> parts;
  FilterStats filter;
  std::size_t model_points = 0;     // fine model cloud, all parts
  double seconds = 0;               // wall time of locate() (the model is prepared before)
  bool ok() const { return status == Status::ok; }
  const PartResult* part(const std::string& name) const;
};

/// The prepared model of a job (the expensive part that does not depend on the scan).
class Localiser {
 public:
  struct Create;
  /// parts: at least one; reference names one of them.
  static Create create(std::vector<PartModel> parts, const std::string& reference,
                       const job::LocateParams& params);
  /// Reads every part's mesh file of the job.
  static Create from_job(const job::Job& job);

  /// camera_cloud: camera frame (z forward, mm); base_T_camera: where the camera was.
  Result locate(const Cloud& camera_cloud, const Transform& base_T_camera) const;

  const job::LocateParams& params() const { return params_; }
  const std::vector<PartModel>& parts() const { return parts_; }

  struct Model;  // per part: fine and coarse oriented clouds (contact faces removed)

  Localiser(Localiser&&) noexcept;
  Localiser& operator=(Localiser&&) noexcept;
  ~Localiser();

 private:
  Localiser();
  std::vector<PartModel> parts_;
  std::size_t reference_ = 0;
  job::LocateParams params_;
  std::vector<Model> models_;
  double model_area_mm2_ = 0;
  struct Face {
    Vec3 normal, centroid;  // CAD frame
    Vec3 axis;              // the face's principal in-plane direction (CAD frame)
  };
  std::vector<Face> faces_;  // the reference part's largest planar faces
};

struct Localiser::Create {
  std::optional<Localiser> localiser;
  std::string error;
};

// ---- welds in the robot base frame ----
struct WeldInBase {
  std::string name;
  std::string part;
  Vec3 start_mm = Vec3::Zero();
  Vec3 end_mm = Vec3::Zero();
  Mat3 start_posture = Mat3::Identity();
  Vec3 scan_direction = Vec3::UnitX();
  std::optional<Vec3> posture_change_mm;
};
/// Each weld moved with its part (base_T_part of the result; base_T_cad when the part has
/// no result).
std::vector<WeldInBase> welds_in_base(const job::Job& job, const Result& result);

}  // namespace seamtrack::locate
