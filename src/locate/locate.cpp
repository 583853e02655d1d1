// Workpiece localisation with Open3D 0.16: see seamtrack/locate/locate.hpp for the method.
// Open3D's headers stay in this file (they are heavy to compile).
#include "seamtrack/locate/locate.hpp"

#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/PointCloudIO.h>
#include <open3d/io/TriangleMeshIO.h>
#include <open3d/pipelines/registration/CorrespondenceChecker.h>
#include <open3d/pipelines/registration/Feature.h>
#include <open3d/pipelines/registration/GeneralizedICP.h>
#include <open3d/pipelines/registration/Registration.h>
#include <open3d/pipelines/registration/TransformationEstimation.h>
#include <open3d/utility/Logging.h>
#include <open3d/utility/Random.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <map>
#include <numbers>
#include <tuple>
#include <utility>

namespace seamtrack::locate {

namespace o3g = open3d::geometry;
namespace reg = open3d::pipelines::registration;

namespace {

/// Open3D logs warnings to stdout (e.g. on a failed read): we report errors ourselves.
void quiet_open3d() {
  static std::once_flag once;
  std::call_once(once, [] { open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Error); });
}

o3g::PointCloud to_o3d(const Cloud& c) {
  o3g::PointCloud pc;
  pc.points_ = c;
  return pc;
}

o3g::PointCloud to_o3d(const OrientedCloud& c) {
  o3g::PointCloud pc;
  pc.points_ = c.points;
  pc.normals_ = c.normals;
  return pc;
}

o3g::TriangleMesh to_o3d(const Mesh& m) {
  o3g::TriangleMesh t;
  t.vertices_ = m.vertices;
  t.triangles_ = m.triangles;
  return t;
}

std::string lower_ext(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
  return e;
}

/// The points whose normal faces the camera (at cam, same frame).
std::vector<std::size_t> facing(const o3g::PointCloud& pc, const Vec3& cam) {
  std::vector<std::size_t> idx;
  idx.reserve(pc.points_.size());
  for (std::size_t i = 0; i < pc.points_.size(); ++i) {
    const Vec3 to_cam = cam - pc.points_[i];
    if (pc.normals_[i].dot(to_cam) > 0.05 * to_cam.norm()) idx.push_back(i);
  }
  return idx;
}

Transform to_iso(const Eigen::Matrix4d& m) {
  Transform t = Transform::Identity();
  t.matrix() = m;
  // Re-orthonormalise (ICP's result is a rotation up to rounding).
  Eigen::JacobiSVD<Mat3> svd(t.linear(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Mat3 u = svd.matrixU();
    u.col(2) *= -1;
    r = u * svd.matrixV().transpose();
  }
  t.linear() = r;
  return t;
}

/// Coarse-to-fine distances: from `first`, halving, down to `last` (both included).
std::vector<double> stages(double first, double last) {
  std::vector<double> d;
  for (double x = first; x > last * 1.001; x *= 0.5) d.push_back(x);
  d.push_back(last);
  return d;
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Files.

MeshRead read_mesh(const std::string& path) {
  quiet_open3d();
  MeshRead out;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    out.error = path + ": no such mesh file";
    return out;
  }
  const std::string ext = lower_ext(path);
  if (ext != ".stl" && ext != ".ply" && ext != ".obj") {
    out.error = path + ": not a mesh file (expected .stl, .ply or .obj)";
    return out;
  }
  o3g::TriangleMesh t;
  if (!open3d::io::ReadTriangleMesh(path, t)) {
    out.error = path + ": cannot read the mesh (not a valid " + ext.substr(1) + " file)";
    return out;
  }
  if (t.vertices_.empty() || t.triangles_.empty()) {
    out.error = path + ": the mesh has no triangles";
    return out;
  }
  Mesh m;
  m.vertices = t.vertices_;
  m.triangles = t.triangles_;
  if (!(m.area_mm2() > 0)) {
    out.error = path + ": the mesh has no area";
    return out;
  }
  out.mesh = std::move(m);
  return out;
}

std::string write_mesh(const std::string& path, const Mesh& mesh) {
  quiet_open3d();
  o3g::TriangleMesh t = to_o3d(mesh);
  t.ComputeTriangleNormals();
  if (!open3d::io::WriteTriangleMesh(path, t, /*write_ascii=*/false, /*compressed=*/false,
                                     /*write_vertex_normals=*/false))
    return path + ": cannot write the mesh";
  return "";
}

CloudRead read_cloud(const std::string& path) {
  quiet_open3d();
  CloudRead out;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    out.error = path + ": no such cloud file";
    return out;
  }
  o3g::PointCloud pc;
  if (!open3d::io::ReadPointCloud(path, pc)) {
    out.error = path + ": cannot read the point cloud (expected a PLY, PCD or XYZ file)";
    return out;
  }
  if (pc.points_.empty()) {
    out.error = path + ": the point cloud has no points";
    return out;
  }
  out.cloud = std::move(pc.points_);
  return out;
}

std::string write_cloud(const std::string& path, const Cloud& cloud) {
  quiet_open3d();
  const o3g::PointCloud pc = to_o3d(cloud);
  if (!open3d::io::WritePointCloud(path, pc)) return path + ": cannot write the point cloud";
  return "";
}

// ---------------------------------------------------------------------------------------
// Building blocks.

OrientedCloud sample_mesh(const Mesh& mesh, double spacing_mm, std::uint32_t seed) {
  quiet_open3d();
  // Uniform area sampling (dense) rather than Poisson-disk: the voxel grid that follows
  // evens the density anyway, and Poisson-disk's elimination (5x oversampling) costs seconds
  // on a ship-section-sized model.
  o3g::TriangleMesh t = to_o3d(mesh);
  t.ComputeTriangleNormals();
  const double n = std::max(100.0, mesh.area_mm2() / (spacing_mm * spacing_mm));
  open3d::utility::random::Seed(static_cast<int>(seed & 0x7fffffff));
  const auto pc = t.SamplePointsUniformly(static_cast<std::size_t>(n), /*use_triangle_normal=*/true);
  OrientedCloud out;
  out.points = pc->points_;
  out.normals = pc->normals_;
  return out;
}

Cloud voxel_down_sample(const Cloud& cloud, double voxel_mm) {
  const o3g::PointCloud pc = to_o3d(cloud);
  return pc.VoxelDownSample(voxel_mm)->points_;
}

namespace {

OrientedCloud voxel_oriented(const OrientedCloud& c, double voxel_mm) {
  const auto pc = to_o3d(c).VoxelDownSample(voxel_mm);
  OrientedCloud out;
  out.points = pc->points_;
  out.normals = pc->normals_;
  for (Vec3& nv : out.normals) {
    const double len = nv.norm();
    nv = len > 1e-9 ? Vec3(nv / len) : Vec3::UnitZ();
  }
  return out;
}

}  // namespace

Cloud filter_measured(const Cloud& camera_cloud, const job::LocateParams& p, FilterStats* stats,
                      double model_area_mm2) {
  quiet_open3d();
  FilterStats s;
  s.input = camera_cloud.size();
  o3g::PointCloud pc;
  pc.points_.reserve(camera_cloud.size());
  for (const Vec3& v : camera_cloud)  // pass-through on Z (also drops non-finite points)
    if (v.allFinite() && v.z() > 0 && v.z() <= p.max_depth_mm) pc.points_.push_back(v);
  s.after_pass_through = pc.points_.size();
  Cloud out;
  if (!pc.points_.empty()) {
    auto vox = pc.VoxelDownSample(p.voxel_mm);
    s.after_voxel = vox->points_.size();
    if (p.remove_background_plane && model_area_mm2 > 0 && vox->points_.size() >= 3) {
      // The floor (or table) around the workpiece: the largest plane, when its area (points
      // times the voxel's area) is more than half the model's surface, which the workpiece
      // itself cannot show to one camera.
      open3d::utility::random::Seed(static_cast<int>(p.seed & 0x7fffffff));
      const auto [plane, inliers] = vox->SegmentPlane(p.background_plane_distance_mm, 3, 300);
      (void)plane;
      const double plane_area = static_cast<double>(inliers.size()) * p.voxel_mm * p.voxel_mm;
      if (plane_area > 0.5 * model_area_mm2) {
        vox = vox->SelectByIndex(inliers, /*invert=*/true);
        s.background_plane = inliers.size();
      }
    }
    if (p.outlier_min_neighbours > 0) {
      auto [kept, idx] = vox->RemoveRadiusOutliers(static_cast<std::size_t>(p.outlier_min_neighbours),
                                                   p.outlier_radius_mm);
      out = std::move(kept->points_);
    } else {
      out = std::move(vox->points_);
    }
  }
  s.after_outliers = out.size();
  if (stats) *stats = s;
  return out;
}

// ---------------------------------------------------------------------------------------
// Localiser.

struct Localiser::Model {
  OrientedCloud fine;    // voxel_mm, contact faces removed
  OrientedCloud coarse;  // coarse_voxel_mm
  Vec3 centroid = Vec3::Zero();
};

Localiser::Localiser() = default;
Localiser::Localiser(Localiser&&) noexcept = default;
Localiser& Localiser::operator=(Localiser&&) noexcept = default;
Localiser::~Localiser() = default;

Localiser::Create Localiser::create(std::vector<PartModel> parts, const std::string& reference,
                                    const job::LocateParams& params) {
  quiet_open3d();
  Create out;
  if (parts.empty()) {
    out.error = "the model has no parts";
    return out;
  }
  Localiser l;
  l.params_ = params;
  bool found = false;
  for (std::size_t i = 0; i < parts.size(); ++i)
    if (parts[i].name == reference) {
      l.reference_ = i;
      found = true;
    }
  if (!found) {
    out.error = "no part is named '" + reference + "'";
    return out;
  }
  // Dense clouds of every part.
  const double spacing = params.model_sample_spacing_mm;
  std::vector<OrientedCloud> dense;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (!(parts[i].mesh.area_mm2() > 0)) {
      out.error = "part '" + parts[i].name + "': the mesh has no area";
      return out;
    }
    dense.push_back(sample_mesh(parts[i].mesh, spacing, params.seed + static_cast<std::uint32_t>(i)));
  }
  // Contact faces: a part's surface that touches another part (a stiffener's foot and the
  // plate under it) is never seen; its samples would pull the match, so they are removed.
  const double contact = 1.5 * spacing;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    std::vector<bool> drop(dense[i].points.size(), false);
    for (std::size_t j = 0; j < parts.size(); ++j) {
      if (j == i) continue;
      const o3g::KDTreeFlann tree(to_o3d(dense[j].points));
      std::vector<int> nn(1);
      std::vector<double> d2(1);
      for (std::size_t k = 0; k < dense[i].points.size(); ++k)
        if (!drop[k] && tree.SearchRadius(dense[i].points[k], contact, nn, d2) > 0) drop[k] = true;
    }
    OrientedCloud kept;
    for (std::size_t k = 0; k < drop.size(); ++k)
      if (!drop[k]) {
        kept.points.push_back(dense[i].points[k]);
        kept.normals.push_back(dense[i].normals[k]);
      }
    Model m;
    m.fine = voxel_oriented(kept, params.voxel_mm);
    m.coarse = voxel_oriented(kept, params.coarse_voxel_mm);
    {
      // Normals of the coarse cloud estimated as the measured cloud's are (PCA over the same
      // radius), so that the FPFH features compare; oriented like the mesh's (outward).
      o3g::PointCloud c = to_o3d(m.coarse.points);
      c.EstimateNormals(o3g::KDTreeSearchParamHybrid(2.5 * params.coarse_voxel_mm, 30));
      for (std::size_t k = 0; k < c.points_.size(); ++k)
        m.coarse.normals[k] = c.normals_[k].dot(m.coarse.normals[k]) < 0 ? Vec3(-c.normals_[k]) : Vec3(c.normals_[k]);
    }
    if (m.fine.points.size() < 10) {
      out.error = "part '" + parts[i].name + "': too small for voxel_mm = " + std::to_string(params.voxel_mm) + " mm";
      return out;
    }
    for (const Vec3& v : m.fine.points) m.centroid += v;
    m.centroid /= static_cast<double>(m.fine.points.size());
    l.model_area_mm2_ += parts[i].mesh.area_mm2();
    l.models_.push_back(std::move(m));
  }
  {
    // The reference part's largest planar faces (area by quantised triangle normal): the
    // plane-sweep alignment's anchors. Both of a plate's two big faces are kept (the second
    // when at least 80 % of the first's area).
    const Mesh& m = parts[l.reference_].mesh;
    struct Acc {
      double area = 0;
      Vec3 normal = Vec3::Zero(), centre = Vec3::Zero();
    };
    std::map<std::tuple<long, long, long>, Acc> bins;
    for (const Eigen::Vector3i& t : m.triangles) {
      const Vec3& a = m.vertices[static_cast<std::size_t>(t[0])];
      const Vec3& b = m.vertices[static_cast<std::size_t>(t[1])];
      const Vec3& c = m.vertices[static_cast<std::size_t>(t[2])];
      const Vec3 cr = (b - a).cross(c - a);
      const double area = 0.5 * cr.norm();
      if (!(area > 0)) continue;
      const Vec3 n = cr.normalized();
      Acc& acc = bins[{std::lround(n.x() * 20), std::lround(n.y() * 20), std::lround(n.z() * 20)}];
      acc.area += area;
      acc.normal += area * n;
      acc.centre += area * (a + b + c) / 3;
    }
    std::vector<Acc> accs;
    for (const auto& [key, acc] : bins) accs.push_back(acc);
    std::sort(accs.begin(), accs.end(), [](const Acc& x, const Acc& y) { return x.area > y.area; });
    for (std::size_t k = 0; k < accs.size() && k < 2; ++k)
      if (k == 0 || accs[k].area >= 0.8 * accs[0].area)
        l.faces_.push_back({accs[k].normal.normalized(), accs[k].centre / accs[k].area});
  }
  l.parts_ = std::move(parts);
  out.localiser.emplace(std::move(l));
  return out;
}

Localiser::Create Localiser::from_job(const job::Job& job) {
  std::vector<PartModel> parts;
  for (const job::Part& p : job.parts) {
    MeshRead m = read_mesh(p.file);
    if (!m.mesh) {
      Create out;
      out.error = "part '" + p.name + "': " + m.error;
      return out;
    }
    parts.push_back({p.name, std::move(*m.mesh)});
  }
  return create(std::move(parts), job.reference_part, job.locate);
}

Result Localiser::locate(const Cloud& camera_cloud, const Transform& base_T_camera) const {
  quiet_open3d();
  const auto t0 = std::chrono::steady_clock::now();
  const job::LocateParams& p = params_;
  Result r;
  for (const Model& m : models_) r.model_points += m.fine.points.size();
  const bool debug = std::getenv("SEAMTRACK_LOCATE_DEBUG") != nullptr;
  auto lap = [&](const char* what, std::size_t n) {
    if (debug)
      std::fprintf(stderr, "locate: %-22s %8zu points, %.2f s\n", what, n,
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  };
  auto finish = [&](Result& res) -> Result {
    res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return res;
  };

  // ---- the measured cloud: filter (camera frame), then to the base frame ----
  o3g::PointCloud meas = to_o3d(filter_measured(camera_cloud, p, &r.filter, model_area_mm2_));
  if (meas.points_.size() < 100) {
    r.status = Status::no_points;
    r.reason = std::to_string(meas.points_.size()) + " measured points are left after the filters (expected at least 100: " +
               "is the workpiece within max_depth_mm of the camera?)";
    return finish(r);
  }
  meas.Transform(base_T_camera.matrix());
  const Vec3 cam = base_T_camera.translation();
  lap("filtered", meas.points_.size());
  meas.EstimateNormals(o3g::KDTreeSearchParamHybrid(2.5 * p.voxel_mm, 30));
  meas.OrientNormalsTowardsCameraLocation(cam);
  meas.EstimateCovariances(o3g::KDTreeSearchParamKNN(20));

  // ---- global initial alignment: FPFH + RANSAC on the coarse clouds ----
  o3g::PointCloud model_coarse;
  for (const Model& m : models_) {
    model_coarse.points_.insert(model_coarse.points_.end(), m.coarse.points.begin(), m.coarse.points.end());
    model_coarse.normals_.insert(model_coarse.normals_.end(), m.coarse.normals.begin(), m.coarse.normals.end());
  }
  auto meas_coarse = meas.VoxelDownSample(p.coarse_voxel_mm);
  if (meas_coarse->points_.size() < 30) {
    r.status = Status::no_points;
    r.reason = "too few measured points for the global alignment";
    return finish(r);
  }
  meas_coarse->EstimateNormals(o3g::KDTreeSearchParamHybrid(2.5 * p.coarse_voxel_mm, 30));
  meas_coarse->OrientNormalsTowardsCameraLocation(cam);
  const o3g::KDTreeSearchParamHybrid fpfh_param(p.feature_radius_mm, 100);
  const bool fpfh = p.global_alignment == job::GlobalAlignment::fpfh_ransac;
  const auto f_model = fpfh ? reg::ComputeFPFHFeature(model_coarse, fpfh_param) : nullptr;
  const auto f_meas = fpfh ? reg::ComputeFPFHFeature(*meas_coarse, fpfh_param) : nullptr;
  lap("features", meas_coarse->points_.size());
  const reg::CorrespondenceCheckerBasedOnEdgeLength edge(0.9);
  const reg::CorrespondenceCheckerBasedOnDistance dist(p.ransac_distance_mm);

  // The camera-facing points of a part's fine cloud at a pose.
  auto facing_cloud = [&](std::size_t part, const Transform& base_T_part) {
    const o3g::PointCloud full = to_o3d(models_[part].fine);
    return full.SelectByIndex(facing(full, base_T_part.inverse() * cam));
  };
  auto facing_all = [&](const std::vector<Transform>& poses) {
    auto all = std::make_shared<o3g::PointCloud>();
    for (std::size_t i = 0; i < models_.size(); ++i) {
      auto f = facing_cloud(i, poses[i]);
      f->Transform(poses[i].matrix());
      *all += *f;
    }
    return all;
  };

  // RANSAC, then ICP point-to-plane on the whole model, coarse to fine. RANSAC can settle on
  // a wrong pose (a symmetric stretch, clutter): up to kAttempts seeds, the best fitness kept.
  constexpr int kAttempts = 3;
  Transform pose = Transform::Identity();
  double best = -1;
  // Coarse ICP from a pose on the coarse clouds; returns the refined pose and its fitness.
  auto coarse_icp = [&](Transform candidate, double first, int iterations) {
    for (double d : stages(first, std::max(p.icp_final_distance_mm, 1.5 * p.coarse_voxel_mm))) {
      o3g::PointCloud src;
      for (std::size_t i = 0; i < models_.size(); ++i) {
        const o3g::PointCloud full = to_o3d(models_[i].coarse);
        src += *full.SelectByIndex(facing(full, candidate.inverse() * cam));
      }
      const auto res = reg::RegistrationICP(src, *meas_coarse, d, candidate.matrix(),
                                            reg::TransformationEstimationPointToPlane(),
                                            reg::ICPConvergenceCriteria(1e-6, 1e-6, iterations));
      candidate = to_iso(res.transformation_);
    }
    o3g::PointCloud src;
    for (std::size_t i = 0; i < models_.size(); ++i) {
      const o3g::PointCloud full = to_o3d(models_[i].coarse);
      src += *full.SelectByIndex(facing(full, candidate.inverse() * cam));
    }
    const auto ev = reg::EvaluateRegistration(src, *meas_coarse, 1.5 * p.coarse_voxel_mm, candidate.matrix());
    return std::pair<Transform, double>(candidate, ev.fitness_);
  };

  if (p.global_alignment == job::GlobalAlignment::plane_sweep) {
    // The reference part's largest planar face (a panel's plate) is the measured cloud's
    // largest plane once the floor is gone: that fixes tilt and height; the yaw about its
    // normal is swept in steps, each hypothesis refined by coarse ICP, the best kept.
    open3d::utility::random::Seed(static_cast<int>(p.seed & 0x7fffffff));
    const auto [plane, inliers] = meas_coarse->SegmentPlane(2 * p.coarse_voxel_mm, 3, 500);
    Vec3 n_meas = plane.head<3>().normalized();
    Vec3 c_meas = Vec3::Zero();
    for (std::size_t k : inliers) c_meas += meas_coarse->points_[k];
    c_meas /= static_cast<double>(std::max<std::size_t>(1, inliers.size()));
    if (n_meas.dot(cam - c_meas) < 0) n_meas = -n_meas;
    for (const Face& f : faces_) {
      const Mat3 r0 = Quat::FromTwoVectors(f.normal, n_meas).toRotationMatrix();
      for (int step = 0; step < p.yaw_steps; ++step) {
        const double yaw = 2 * std::numbers::pi * step / p.yaw_steps;
        const Mat3 rr = Eigen::AngleAxisd(yaw, n_meas).toRotationMatrix() * r0;
        const Transform hyp = make_transform(rr, c_meas - rr * f.centroid);
        const auto [refined, fit] = coarse_icp(hyp, 4 * p.icp_distance_mm, 8);
        if (fit > best) {
          best = fit;
          pose = refined;
          r.global_fitness = fit;
        }
      }
    }
    lap("plane sweep", inliers.size());
  }
  for (int attempt = 0; p.global_alignment == job::GlobalAlignment::fpfh_ransac && attempt < kAttempts &&
                        best < p.min_fitness;
       ++attempt) {
    open3d::utility::random::Seed(static_cast<int>((p.seed + static_cast<std::uint32_t>(attempt) * 7919u) & 0x7fffffff));
    const reg::RegistrationResult global = reg::RegistrationRANSACBasedOnFeatureMatching(
        model_coarse, *meas_coarse, *f_model, *f_meas, /*mutual_filter=*/true, p.ransac_distance_mm,
        reg::TransformationEstimationPointToPoint(false), 3, {edge, dist},
        reg::RANSACConvergenceCriteria(p.ransac_iterations, 1.0));
    lap("ransac", global.correspondence_set_.size());
    const auto [refined, fit] = coarse_icp(to_iso(global.transformation_), p.icp_distance_mm, 30);
    if (fit > best) {
      best = fit;
      pose = refined;
      r.global_fitness = global.fitness_;
    }
  }

  // ---- fine ICP point-to-plane on the whole model ----
  for (double d : stages(std::min(p.icp_distance_mm, 2 * p.coarse_voxel_mm), p.icp_final_distance_mm)) {
    o3g::PointCloud src;
    for (std::size_t i = 0; i < models_.size(); ++i) src += *facing_cloud(i, pose);
    const auto res = reg::RegistrationICP(src, meas, d, pose.matrix(), reg::TransformationEstimationPointToPlane(),
                                          reg::ICPConvergenceCriteria(1e-7, 1e-7, 20));
    pose = to_iso(res.transformation_);
  }
  lap("fine icp", 0);

  // ---- GICP (ASSY) on the reference part alone: the workpiece pose ----
  auto gicp = [&](std::size_t part, const o3g::PointCloud& target, Transform init, double first, double last,
                  int iterations) {
    for (double d : stages(first, last)) {
      auto src = facing_cloud(part, init);
      src->EstimateCovariances(o3g::KDTreeSearchParamKNN(20));
      const auto res = reg::RegistrationGeneralizedICP(*src, target, d, init.matrix(),
                                                       reg::TransformationEstimationForGeneralizedICP(),
                                                       reg::ICPConvergenceCriteria(1e-8, 1e-8, iterations));
      init = to_iso(res.transformation_);
    }
    return init;
  };
  // Many iterations: a plate's in-plane position is held by its edges only, and GICP slides
  // it there slowly.
  pose = gicp(reference_, meas, pose, std::max(p.icp_final_distance_mm, 0.5 * p.icp_distance_mm),
              p.icp_final_distance_mm, 100);
  r.base_T_cad = pose;
  lap("reference gicp", 0);

  // ---- each other part on its own (ASSY eq. 1) ----
  std::vector<Transform> poses(models_.size(), pose);
  o3g::PointCloud ref_posed = to_o3d(models_[reference_].fine);
  ref_posed.Transform(pose.matrix());
  const std::vector<double> to_ref = meas.ComputePointCloudDistance(ref_posed);
  std::vector<std::string> failed;
  r.parts.resize(models_.size());
  for (std::size_t i = 0; i < models_.size(); ++i) {
    PartResult& pr = r.parts[i];
    pr.name = parts_[i].name;
    pr.reference = i == reference_;
    if (!pr.reference) {
      // The measured points near the part that the reference part does not explain.
      o3g::PointCloud part_posed = to_o3d(models_[i].fine);
      part_posed.Transform(pose.matrix());
      const std::vector<double> to_part = meas.ComputePointCloudDistance(part_posed);
      std::vector<std::size_t> near;
      for (std::size_t k = 0; k < to_part.size(); ++k)
        if (to_part[k] <= p.part_search_mm + p.voxel_mm && to_ref[k] > p.icp_final_distance_mm) near.push_back(k);
      pr.measured_points = near.size();
      if (near.size() < 30) {
        pr.reason = std::to_string(near.size()) + " measured points near the part (expected at least 30)";
      } else {
        const auto target = meas.SelectByIndex(near);
        poses[i] = gicp(i, *target, pose, p.part_search_mm, p.icp_final_distance_mm, 40);
      }
    }
    pr.base_T_part = poses[i];
    pr.variation = pose.inverse() * poses[i];
    pr.centroid_shift_mm = pr.variation * models_[i].centroid - models_[i].centroid;
    auto src = facing_cloud(i, poses[i]);
    if (pr.reference)
      pr.measured_points = static_cast<std::size_t>(
          std::count_if(to_ref.begin(), to_ref.end(), [&](double x) { return x <= p.icp_final_distance_mm; }));
    const auto ev = reg::EvaluateRegistration(*src, meas, p.icp_final_distance_mm, poses[i].matrix());
    pr.fitness = ev.fitness_;
    pr.rmse_mm = ev.inlier_rmse_;
    if (pr.reason.empty()) {
      if (pr.fitness < p.min_fitness)
        pr.reason = "fitness " + std::to_string(pr.fitness).substr(0, 5) + " is below min_fitness " +
                    std::to_string(p.min_fitness).substr(0, 5);
      else if (pr.rmse_mm > p.max_rmse_mm)
        pr.reason = "RMSE " + std::to_string(pr.rmse_mm).substr(0, 5) + " mm is above max_rmse_mm " +
                    std::to_string(p.max_rmse_mm).substr(0, 5) + " mm";
    }
    pr.ok = pr.reason.empty();
    if (!pr.ok) failed.push_back(pr.name + ": " + pr.reason);
  }

  // ---- the whole assembly, each part at its own pose ----
  const auto all = facing_all(poses);
  const auto ev = reg::EvaluateRegistration(*all, meas, p.icp_final_distance_mm);
  r.fitness = ev.fitness_;
  r.rmse_mm = ev.inlier_rmse_;
  auto num = [](double v) { return std::to_string(v).substr(0, 5); };
  if (r.fitness < p.min_fitness) {
    r.status = Status::poor_match;
    r.reason = "poor match: fitness " + num(r.fitness) + " is below min_fitness " + num(p.min_fitness) +
               " (share of the camera-facing model points with a measured point within " +
               num(p.icp_final_distance_mm) + " mm; is this the job's workpiece?)";
  } else if (r.rmse_mm > p.max_rmse_mm) {
    r.status = Status::poor_match;
    r.reason = "poor match: inlier RMSE " + num(r.rmse_mm) + " mm is above max_rmse_mm " + num(p.max_rmse_mm) + " mm";
  } else if (!failed.empty()) {
    r.status = Status::poor_match;
    r.reason = "poor match of part " + failed.front();
  } else {
    r.status = Status::ok;
  }
  return finish(r);
}

}  // namespace seamtrack::locate
