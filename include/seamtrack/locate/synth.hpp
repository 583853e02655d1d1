#pragma once
// Synthetic workpieces and RGB-D clouds for localisation (tests, `seamtrack cloud`).
//
// The workpiece is a stiffened panel: a base plate with flat-bar stiffeners on it, each a
// separate part, with a fillet weld along each side of each stiffener's foot. The design is
// deliberately not symmetric (stiffeners at uneven spacing, of different heights and lengths)
// so that its pose is unique. The RGB-D cloud is a pinhole depth image of the scene (the
// workpiece at its placement with per-part assembly variations, a floor, random boxes),
// rendered with a z-buffer (only the surfaces facing the camera are seen), with depth noise
// growing with the square of the depth and flying-pixel outliers, back-projected to points in
// the camera frame. Pure Eigen; no Open3D.
#include "seamtrack/core/pose.hpp"
#include "seamtrack/job/job.hpp"
#include "seamtrack/locate/locate.hpp"

#include <cstdint>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace seamtrack::locate {

/// A closed box [lo, hi] (axis-aligned in its own frame), outward triangles.
Mesh box_mesh(const Vec3& lo, const Vec3& hi);
Mesh transformed(const Mesh& m, const Transform& t);
void append(Mesh& to, const Mesh& m);

struct Panel {
  std::vector<PartModel> parts;  // "plate" first (the reference), then "stiffener_1", ...
  std::vector<job::Weld> welds;  // two fillet welds per stiffener, CAD frame
};
/// The example stiffened panel: plate 600 x 400 x 10 mm, three stiffeners 10 mm thick.
Panel stiffened_panel();

/// Writes the panel's meshes (PART.stl) and a job file JOB_NAME.yaml into dir. Returns "" or
/// the error.
std::string write_panel_job(const std::string& dir, const std::string& job_name, const Panel& panel);

struct ScanSpec;
/// The scene's truth in the form of a localisation result (welds_in_base takes it): the
/// true placement, every part at its true variation (none: at its CAD place), status ok.
Result true_result(const job::Job& job, const Transform& base_T_cad, const std::map<std::string, Transform>& variations);

struct ScanSpec {
  Transform base_T_cad = Transform::Identity();   // the workpiece's true placement
  std::map<std::string, Transform> variations;    // true T_AV per part (CAD frame)
  Transform base_T_camera = Transform::Identity();
  int width_px = 640, height_px = 480;
  double focal_px = 525;                // pinhole, principal point at the centre
  double depth_noise_mm = 0.5;          // sigma at 1 m depth, grows with depth^2
  double outlier_ratio = 0.003;         // share of pixels turned into flying pixels
  bool floor = true;                    // a floor 30 mm below the workpiece's lowest point
  int boxes = 3;                        // clutter boxes on the floor around the workpiece
  std::uint64_t seed = 1;
};

/// The camera-frame cloud (mm) of the scene.
Cloud synthetic_scan(const std::vector<PartModel>& parts, const ScanSpec& spec);

/// A random placement of a workpiece and of the RGB-D camera looking at it (tests, `seamtrack
/// sim --job`): yaw over the full circle, the workpiece's centre at centre_base plus up to
/// ±xy_mm in x and y and z in [z_lo_mm, z_hi_mm], tilt up to ±tilt about x and y; the camera
/// aimed at the centre plus up to ±target_off_mm in x and y, from any side, cam_tilt off the
/// vertical, dist away. Angles in radians.
struct PlacementRange {
  Vec3 centre_base = Vec3(800, 0, 0);
  double xy_mm = 600, z_lo_mm = -150, z_hi_mm = 150;
  double tilt_rad = 4 * 3.14159265358979323846 / 180;
  double target_off_mm = 40;
  double cam_tilt_lo_rad = 20 * 3.14159265358979323846 / 180, cam_tilt_hi_rad = 35 * 3.14159265358979323846 / 180;
  double dist_lo_mm = 1000, dist_hi_mm = 1200;
};
struct Placement {
  Transform base_T_cad = Transform::Identity();
  Transform base_T_camera = Transform::Identity();
};
/// centre_cad: the workpiece's centre in the CAD frame (placed at the random point).
Placement random_placement(std::mt19937_64& rng, const Vec3& centre_cad, const PlacementRange& range = {});

/// The scene of `seamtrack sim --job` (and the test that checks it): the workpiece's centre
/// within ±250 mm in x and y of (700, 0), 100–250 mm up, tilt up to ±3°, the camera aimed
/// within ±30 mm of it (the other ranges PlacementRange's); each part of moving_parts, in
/// order, tacked off its CAD place by up to ±max_variation_mm in x and y (its z stays: it
/// stands on the plate) and turned by up to ±0.5° about the CAD z. The same seed gives the
/// same scene.
struct JobScene {
  Placement placement;
  std::map<std::string, Transform> variations;  // true T_AV per moving part
};
JobScene random_job_scene(std::uint64_t seed, const Vec3& centre_cad, const std::vector<std::string>& moving_parts,
                          double max_variation_mm);

/// A camera pose looking from eye at target (camera z toward target, x roughly along the
/// cross product of up and z).
Transform look_at(const Vec3& eye, const Vec3& target, const Vec3& up = Vec3::UnitZ());

}  // namespace seamtrack::locate
