// Workpiece localisation with Open3D 0.16: see seamtrack/locate/locate.hpp for the method.
// Open3D's headers stay in this file (they are heavy to compile).
#include "seamtrack/locate/locate.hpp"

#include <Eigen/Eigenvalues>
#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/core/Tensor.h>
#include <open3d/io/PointCloudIO.h>
#include <open3d/t/geometry/RaycastingScene.h>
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
#include <limits>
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

/// The most a normal group's points are up-weighted by (refine_point_to_plane).
constexpr double kGroupBoost = 4.0;
/// The other parts' silhouette edges are fitted from the rays on faces seen more obliquely
/// than the reference part's (OutlineTerms::min_face_cos): a stiffener's side face, seen
/// 55-70 degrees off its normal from a camera 20-35 degrees off the vertical, holds the
/// stiffener along its length by its end edges (the 10 mm ends of its top face are too short
/// to fit).
constexpr double kPartFaceCos = 0.3;
/// Gauss-Newton iterations per distance stage of refine().
constexpr int kIterations = 10;

/// The residual direction group of a unit vector u (its components quantised to quarters):
/// refine()'s up-weighting counts the matches per group.
using GroupKey = std::tuple<long, long, long>;
GroupKey group_key(const Vec3& u) { return {std::lround(u.x() * 4), std::lround(u.y() * 4), std::lround(u.z() * 4)}; }

/// The principal (largest-spread) direction of points projected on the plane of normal n.
Vec3 principal_axis(const std::vector<Vec3>& pts, const Vec3& n) {
  Vec3 c = Vec3::Zero();
  for (const Vec3& v : pts) c += v;
  c /= static_cast<double>(std::max<std::size_t>(1, pts.size()));
  Mat3 cov = Mat3::Zero();
  for (const Vec3& v : pts) {
    const Vec3 d = (v - c) - n.dot(v - c) * n;
    cov += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Mat3> es(cov);
  return es.eigenvectors().col(2).normalized();
}

/// Coarse-to-fine distances: from `first`, halving, down to `last` (both included).
std::vector<double> stages(double first, double last) {
  std::vector<double> d;
  for (double x = first; x > last * 1.001; x *= 0.5) d.push_back(x);
  d.push_back(last);
  return d;
}


/// One side of a sharp edge of a mesh (part frame): the segment a-b, the face's normal n on
/// that side and o, in the face's plane, pointing out of the face across the edge; n2 the
/// normal of the face across the edge (zero on an open edge).
struct OutlineEdge {
  Vec3 a, b, n, o, n2;
};

/// The sides of a mesh's sharp edges (dihedral angle above 30 degrees, or open edges).
/// Triangles meet where their vertices coincide (to 1e-4 mm), whatever their indices: an STL
/// file's triangles share no vertices (Open3D's reader merges only some), and an edge between
/// two faces seen as two open edges would be taken for a silhouette edge with no face across
/// it (its side face, seen by the camera, then counted as past the edge: the edge fitted
/// outward by a share of the plate's thickness; `seamtrack sim --job` placed the plate
/// 0.64 mm off so).
std::vector<OutlineEdge> outline_edges(const Mesh& m) {
  // One id per distinct position.
  std::map<std::tuple<long long, long long, long long>, int> ids;
  std::vector<int> id(m.vertices.size());
  for (std::size_t v = 0; v < m.vertices.size(); ++v) {
    const Vec3& x = m.vertices[v];
    const auto key = std::make_tuple(std::llround(x.x() * 1e4), std::llround(x.y() * 1e4), std::llround(x.z() * 1e4));
    id[v] = ids.emplace(key, static_cast<int>(v)).first->second;
  }
  std::map<std::pair<int, int>, std::vector<std::pair<Vec3, Vec3>>> by_edge;  // (normal, third vertex)
  for (const Eigen::Vector3i& t : m.triangles) {
    const Vec3& p0 = m.vertices[static_cast<std::size_t>(t[0])];
    const Vec3& p1 = m.vertices[static_cast<std::size_t>(t[1])];
    const Vec3& p2 = m.vertices[static_cast<std::size_t>(t[2])];
    const Vec3 cr = (p1 - p0).cross(p2 - p0);
    if (!(cr.norm() > 0)) continue;
    const Vec3 n = cr.normalized();
    for (int k = 0; k < 3; ++k) {
      const int i = id[static_cast<std::size_t>(t[k])], j = id[static_cast<std::size_t>(t[(k + 1) % 3])];
      by_edge[{std::min(i, j), std::max(i, j)}].emplace_back(n, m.vertices[static_cast<std::size_t>(t[(k + 2) % 3])]);
    }
  }
  std::vector<OutlineEdge> out;
  for (const auto& [e, sides] : by_edge) {
    bool sharp = sides.size() != 2;
    if (!sharp) sharp = sides[0].first.dot(sides[1].first) < std::cos(30 * std::numbers::pi / 180);
    if (!sharp) continue;
    const Vec3& a = m.vertices[static_cast<std::size_t>(e.first)];
    const Vec3& b = m.vertices[static_cast<std::size_t>(e.second)];
    for (std::size_t k = 0; k < sides.size(); ++k) {
      const auto& [n, third] = sides[k];
      Vec3 o = (b - a).cross(n).normalized();
      if (o.dot(third - a) > 0) o = -o;
      const Vec3 n2 = sides.size() == 2 ? sides[1 - k].first : Vec3::Zero();
      out.push_back({a, b, n, o, n2});
    }
  }
  return out;
}

struct Refined {
  Transform base_T_part = Transform::Identity();
  std::size_t inliers = 0;
  double rmse_mm = 0;
};

/// The exact closest points on a part's mesh (part frame) of points (part frame): closest
/// point and the triangle's normal.
void closest_points(open3d::t::geometry::RaycastingScene& scene, const std::vector<Vec3>& pts, std::vector<Vec3>& c,
                    std::vector<Vec3>& n) {
  namespace core = open3d::core;
  std::vector<float> q(3 * pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (int k = 0; k < 3; ++k) q[3 * i + static_cast<std::size_t>(k)] = static_cast<float>(pts[i][k]);
  const core::Tensor qt(q, {static_cast<std::int64_t>(pts.size()), 3}, core::Float32);
  auto res = scene.ComputeClosestPoints(qt, /*nthreads=*/1);
  const core::Tensor cp = res["points"].Contiguous().To(core::Float64);
  const core::Tensor cn = res["primitive_normals"].Contiguous().To(core::Float64);
  const double* cpd = cp.GetDataPtr<double>();
  const double* cnd = cn.GetDataPtr<double>();
  c.resize(pts.size());
  n.resize(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    c[i] = Vec3(cpd[3 * i], cpd[3 * i + 1], cpd[3 * i + 2]);
    n[i] = Vec3(cnd[3 * i], cnd[3 * i + 1], cnd[3 * i + 2]);
  }
}

/// The camera's measured points as rays from the camera centre (base frame): direction (unit)
/// and range.
struct Rays {
  Vec3 origin = Vec3::Zero();
  std::vector<float> dirs;   // 3 per ray
  std::vector<float> range;  // mm
};

/// The outline terms of refine() (all optional; each needs the ones before it):
///  - camera: the camera centre (base frame). A measured point beyond the outline of a face
///    that faces the camera then counts projectively (where its viewing ray meets the face's
///    plane, how far beyond the edge) rather than by its whole offset.
///  - edges: the part's outline edges (outline_edges(), part frame), and
///  - gaps: the points (base frame) where a camera ray meets the part although its measured
///    point lies far beyond it. Each gap within twice the stage's distance inside an outline
///    edge (on that edge's face) pulls the edge back inward past it.
///  - rays (with camera and edges): the camera's rays. A silhouette edge (its face well seen,
///    cos > 0.5, the face across it turned away from the camera) is then fitted from the rays
///    alone, in place of the two terms above: in a band of band_mm either side of the edge,
///    the rays meeting the face's plane whose point lies on it (within on_tol_mm along the
///    normal) and those whose point lies far beyond it (more than off_tol_mm). The edge lies
///    between the last ray on the face and the first past it (the rays' directions are their
///    pixels' own, exact): per 40 mm of edge it is put halfway between them, whereas the
///    outline and gap terms leave it anywhere in between (a dead band of a pixel's footprint).
///    (Tried first: the edge from the counts on and past in the band; the band's own ends
///    fall between pixel rows alike along an edge nearly parallel to them, up to 1 mm off.)
struct OutlineTerms {
  const Vec3* camera = nullptr;
  const std::vector<OutlineEdge>* edges = nullptr;
  const std::vector<Vec3>* gaps = nullptr;
  const Rays* rays = nullptr;
  double band_mm = 9, on_tol_mm = 2.5, off_tol_mm = 10;
  /// A silhouette edge's face is well seen: the cosine of the angle between its normal and
  /// the direction to the camera at least this.
  double min_face_cos = 0.5;
};

/// Point-to-mesh ICP: each measured point (base frame) to its exact closest point on the
/// part's mesh within the stage's distance, Gauss-Newton with a Huber kernel (huber_mm),
/// coarse to fine over `distances`, at most `iterations` per stage; the coarse stages (and
/// every stage when coarse_only) on every 4th point. Where the closest point lies inside a
/// triangle the residual is along the triangle's normal (point-to-plane, with the mesh's
/// exact normal: no voxel blurring a plate's 10 mm edges, no normal estimated across a
/// corner); where it lies on an edge of the mesh (the measured point is beyond the part's
/// outline) the residual is the whole offset (or, with outline.camera, the projective one),
/// which pulls the outline over the measured points: that is what pins a face along its own
/// plane when none of its side faces is seen. With outline.edges and outline.gaps the
/// outline is also pulled back inward past the gaps (held from both sides). Each residual
/// direction group (group_key) is up-weighted towards the largest group's count, at most by
/// group_boost, so that a few side-face or outline points are not drowned by a face's many.
Refined refine(const Cloud& meas, open3d::t::geometry::RaycastingScene& scene, Transform base_T_part,
               const std::vector<double>& distances, double huber_mm, int iterations, bool coarse_only = false,
               const OutlineTerms& outline = {}, double group_boost = kGroupBoost) {
  const Vec3* camera = outline.camera;
  const std::vector<OutlineEdge>* edges = outline.edges;
  const std::vector<Vec3>* gaps = outline.gaps;
  Refined out;
  out.base_T_part = base_T_part;
  if (meas.size() < 10) return out;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  std::vector<Vec3> pp, c, cn;
  // The silhouette edges fitted from the rays (OutlineTerms::rays), each with the rays that
  // meet its face's plane near it (at the stage's starting pose).
  struct FittedEdge {
    const OutlineEdge* edge;
    std::vector<std::size_t> rays;
  };
  std::vector<FittedEdge> fitted;
  const double band = outline.band_mm;
  std::vector<bool> active;  // per fitted edge: the rays held it (this iteration)
  std::string edge_note;     // (debug)
  const bool debug = std::getenv("SEAMTRACK_LOCATE_DEBUG") != nullptr;
  // Whether a closest point (part frame) lies on an active fitted edge.
  auto on_fitted = [&](const Vec3& q) {
    for (std::size_t fi = 0; fi < fitted.size(); ++fi) {
      if (!active[fi]) continue;
      const FittedEdge& fe = fitted[fi];
      const Vec3 ab = fe.edge->b - fe.edge->a;
      const double t = std::clamp(ab.dot(q - fe.edge->a) / ab.squaredNorm(), 0.0, 1.0);
      if ((fe.edge->a + t * ab - q).norm() < 0.05) return true;
    }
    return false;
  };
  for (std::size_t stage = 0; stage < distances.size(); ++stage) {
    const double dist = distances[stage];
    // The fitted edges' rays, chosen at the stage's starting pose (the plate may have moved
    // by tens of mm in the stages before).
    fitted.clear();
    if (camera && edges && outline.rays) {
      const Rays& rs = *outline.rays;
      const Transform part_T_base0 = out.base_T_part.inverse();
      const Vec3 cam0 = part_T_base0 * rs.origin;
      for (const OutlineEdge& oe : *edges) {
        const Vec3 to_cam = cam0 - 0.5 * (oe.a + oe.b);
        if (oe.n.dot(to_cam) < outline.min_face_cos * to_cam.norm() || oe.n2.dot(to_cam) > 0) continue;
        const Vec3 ab = oe.b - oe.a;
        if (ab.norm() < 4 * band) continue;
        FittedEdge fe{&oe, {}};
        for (std::size_t k = 0; k < rs.range.size(); ++k) {
          const Vec3 d = part_T_base0.linear() * Vec3(static_cast<double>(rs.dirs[3 * k]), static_cast<double>(rs.dirs[3 * k + 1]),
                                                      static_cast<double>(rs.dirs[3 * k + 2]));
          const double den = oe.n.dot(d);
          if (!(den < -0.3)) continue;
          const Vec3 q = cam0 + (oe.n.dot(oe.a - cam0) / den) * d;
          const double t = ab.dot(q - oe.a) / ab.squaredNorm();
          if (std::abs(oe.o.dot(q - oe.a)) <= 3 * band && t >= 0 && t <= 1) fe.rays.push_back(k);
        }
        if (fe.rays.size() >= 20) fitted.push_back(std::move(fe));
      }
    }
    // The coarse stages on every 4th point (they only bring the pose within the next stage's
    // reach), the last on all.
    const std::size_t stride = stage + 1 == distances.size() && !coarse_only ? 1 : 4;
    std::map<GroupKey, double> group_count;
    for (int it = 0; it < iterations; ++it) {
      const Transform part_T_base = out.base_T_part.inverse();
      const Vec3 cam_part = camera ? Vec3(part_T_base * *camera) : Vec3::Zero();
      pp.clear();
      for (std::size_t i = 0; i < meas.size(); i += stride) pp.push_back(part_T_base * meas[i]);
      closest_points(scene, pp, c, cn);
      const std::size_t n_pts = pp.size();
      // Residual direction and offset per match.
      std::vector<std::tuple<std::size_t, Vec3, double, double>> matches;  // point, direction, residual, weight
      group_count.clear();
      // The fitted edges: per 40 mm of edge, the rays in the band either side of it on its
      // face's plane, on it or past it; the edge moved to halfway between the last on and the
      // first past (one match of the edge's point there, weighted by the rays counted). A bin
      // is skipped with fewer than 3 of either, or more than 10 % of its rays neither (in
      // front of the plane: hidden; or just behind it).
      constexpr double kBinMm = 40;
      active.assign(fitted.size(), false);
      edge_note.clear();
      for (std::size_t fi = 0; fi < fitted.size(); ++fi) {
        const FittedEdge& fe = fitted[fi];
        const OutlineEdge& oe = *fe.edge;
        const Rays& rs = *outline.rays;
        const Vec3 ab = oe.b - oe.a;
        const double len_e = ab.norm();
        const std::size_t bins = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(len_e / kBinMm)));
        std::vector<std::size_t> n_on(bins, 0), n_off(bins, 0), n_other(bins, 0);
        std::vector<std::vector<std::pair<double, bool>>> along(bins);  // per bin: s, on the face
        const double margin = (band + 2) / len_e;  // away from the corners
        for (const std::size_t k : fe.rays) {
          const Vec3 d = part_T_base.linear() * Vec3(static_cast<double>(rs.dirs[3 * k]), static_cast<double>(rs.dirs[3 * k + 1]),
                                                     static_cast<double>(rs.dirs[3 * k + 2]));
          const double den = oe.n.dot(d);
          if (!(den < -0.3)) continue;
          const double tp = oe.n.dot(oe.a - cam_part) / den;
          const Vec3 q = cam_part + tp * d;
          if (std::abs(oe.o.dot(q - oe.a)) > band) continue;
          const double t = ab.dot(q - oe.a) / ab.squaredNorm();
          if (t < margin || t > 1 - margin) continue;
          const std::size_t bin = std::min(bins - 1, static_cast<std::size_t>(t * static_cast<double>(bins)));
          const double behind = (static_cast<double>(rs.range[k]) - tp) * -den;  // along the normal
          if (std::abs(behind) <= outline.on_tol_mm) {
            ++n_on[bin];
            along[bin].emplace_back(oe.o.dot(q - oe.a), true);
          } else if (behind > outline.off_tol_mm) {
            ++n_off[bin];
            along[bin].emplace_back(oe.o.dot(q - oe.a), false);
          } else {
            ++n_other[bin];
          }
        }
        if (debug && it == 0) {
          std::size_t on = 0, off = 0, other = 0;
          for (std::size_t b = 0; b < bins; ++b) {
            on += n_on[b];
            off += n_off[b];
            other += n_other[b];
          }
          std::fprintf(stderr, "  fitted edge %zu: o %.2f %.2f %.2f, n %.2f %.2f %.2f: %zu rays, %zu on, %zu off, %zu other\n", fi,
                       oe.o.x(), oe.o.y(), oe.o.z(), oe.n.x(), oe.n.y(), oe.n.z(), fe.rays.size(), on, off, other);
        }
        for (std::size_t b = 0; b < bins; ++b) {
          const double total = static_cast<double>(n_on[b] + n_off[b]);
          if (n_on[b] < 3 || n_off[b] < 3 || static_cast<double>(n_other[b]) > 0.1 * total) continue;
          // The edge between the last ray on the face and the first past it: the threshold
          // along s that misclassifies fewest rays (a stray pixel does not move it), the
          // middle of its gap.
          std::vector<std::pair<double, bool>>& v = along[b];
          std::sort(v.begin(), v.end());
          std::size_t errs = n_on[b], best_errs = errs, best_k = 0;  // threshold before v[k]: all "past"
          for (std::size_t k = 0; k < v.size(); ++k) {
            errs = v[k].second ? errs - 1 : errs + 1;  // threshold after v[k]
            if (errs < best_errs) {
              best_errs = errs;
              best_k = k + 1;
            }
          }
          if (best_k == 0 || best_k == v.size() || best_errs > 2) continue;
          const double s_edge = 0.5 * (v[best_k - 1].first + v[best_k].first);
          const double tm = std::clamp((static_cast<double>(b) + 0.5) / static_cast<double>(bins), margin, 1 - margin);
          pp.push_back(oe.a + tm * ab + s_edge * oe.o);
          c.push_back(oe.a + tm * ab);
          matches.emplace_back(pp.size() - 1, oe.o, s_edge, total);
          group_count[group_key(oe.o)] += total;
          active[fi] = true;
          if (debug) edge_note += " [" + std::to_string(fi) + ":" + std::to_string(s_edge).substr(0, 5) + "/" +
                                  std::to_string(n_on[b]) + "," + std::to_string(n_off[b]) + "]";
        }
      }
      for (std::size_t i = 0; i < n_pts; ++i) {
        const Vec3 e = pp[i] - c[i];
        const double len = e.norm();
        if (!(len <= dist)) continue;
        Vec3 u = cn[i];
        double res = u.dot(e);
        if (len > 1e-6 && std::abs(u.dot(e)) < 0.999 * len) {  // on an edge of the mesh
          if (!fitted.empty() && on_fitted(c[i])) continue;  // that edge is fitted from the rays
          u = e / len;
          res = len;
          const Vec3 to_cam = cam_part - c[i];
          if (camera && cn[i].dot(to_cam) > 0) {
            // Depth noise moves a point along its viewing ray, and only the points it moves
            // beyond the outline would be pulled on (the outline biased outward by about the
            // noise's lateral part, where no side face holds it). Projective instead: where
            // the point's ray meets the plane of the face at the edge, how far beyond the
            // edge (nothing when the ray meets the face inside it).
            const Vec3 ray = (pp[i] - cam_part).normalized();
            const double den = cn[i].dot(ray);
            const Vec3 out_dir = e - e.dot(cn[i]) * cn[i];
            if (std::abs(den) > 0.1 && out_dir.norm() > 1e-6) {
              const Vec3 q = cam_part + (cn[i].dot(c[i] - cam_part) / den) * ray;
              const Vec3 o = out_dir.normalized();
              const double d = o.dot(q - c[i]);
              if (!(d > 0)) continue;
              u = o;
              res = d;
            }
          }
        }
        matches.emplace_back(i, u, res, 1.0);
        group_count[group_key(u)] += 1;
      }
      // Gaps: where a measured point lies far beyond the part although its ray
      // meets the part's face near the outline (the camera sees past the edge), the outline
      // is pulled back inward past the ray: with the points beyond the outline pulling it
      // outward, the edge is held from both sides (between the last pixel on the face and the
      // first past it), not only pushed out to the outermost point.
      if (edges && gaps)
        for (const Vec3& gb : *gaps) {
          const Vec3 q = part_T_base * gb;
          const OutlineEdge* best_e = nullptr;
          double best_d = 2 * dist;
          for (const OutlineEdge& oe : *edges) {
            if (std::abs(oe.n.dot(q - oe.a)) > 0.5) continue;  // not on that face's plane
            const Vec3 ab = oe.b - oe.a;
            const double t = ab.dot(q - oe.a) / ab.squaredNorm();
            if (t < 0 || t > 1) continue;
            const double d = -oe.o.dot(q - oe.a);  // inside the face by d
            if (d >= -dist && d < best_d) {
              best_d = d;
              best_e = &oe;
            }
          }
          if (!best_e || !(best_d > 0)) continue;  // beyond the edge already: nothing to pull
          bool skip = false;
          for (std::size_t fi = 0; fi < fitted.size(); ++fi) skip = skip || (active[fi] && fitted[fi].edge == best_e);
          if (skip) continue;  // that edge is fitted from the rays
          pp.push_back(q);
          c.push_back(q + best_d * best_e->o);
          matches.emplace_back(pp.size() - 1, best_e->o, -best_d, 1.0);
          const Vec3& u = best_e->o;
          group_count[group_key(u)] += 1;
        }
      if (matches.size() < 6) return out;
      double largest = 0;
      for (const auto& [k, v] : group_count) largest = std::max(largest, v);
      Mat6 H = Mat6::Zero();
      Vec6 g6 = Vec6::Zero();
      double sum_r2 = 0;
      std::size_t inl = 0;
      for (const auto& [i, u, r, mw] : matches) {
        const double ar = std::abs(r);
        const double gw = std::min(group_boost, std::sqrt(largest / group_count[group_key(u)]));
        const double w = (ar <= huber_mm ? 1.0 : huber_mm / ar) * gw * mw;
        Vec6 J;
        J.head<3>() = pp[i].cross(u);
        J.tail<3>() = u;
        H.noalias() += w * J * J.transpose();
        g6.noalias() += w * r * J;
        if (ar <= 2 * huber_mm) {
          sum_r2 += r * r;
          ++inl;
        }
      }
      const Vec6 xi = H.ldlt().solve(-g6);
      if (!xi.allFinite()) return out;
      Transform delta = Transform::Identity();
      const double angle = xi.head<3>().norm();
      if (angle > 1e-12) delta.linear() = Eigen::AngleAxisd(angle, xi.head<3>() / angle).toRotationMatrix();
      delta.translation() = xi.tail<3>();
      out.base_T_part = to_iso((delta * part_T_base).inverse().matrix());
      out.inliers = inl;
      out.rmse_mm = inl ? std::sqrt(sum_r2 / static_cast<double>(inl)) : 0;
      if (angle < 1e-6 && xi.tail<3>().norm() < 1e-4) break;
    }
    if (debug) {
      std::fprintf(stderr, "  refine d=%.2f (%zu edges fitted from the rays%s):", dist, fitted.size(), edge_note.c_str());
      for (const auto& [key, v] : group_count)
        std::fprintf(stderr, " (%ld,%ld,%ld):%.0f", std::get<0>(key), std::get<1>(key), std::get<2>(key), v);
      std::fprintf(stderr, "\n");
    }
  }
  return out;
}

Rays camera_rays(const Cloud& camera_cloud, const Transform& base_T_camera, double max_depth_mm, std::size_t stride) {
  Rays out;
  out.origin = base_T_camera.translation();
  for (std::size_t i = 0; i < camera_cloud.size(); i += stride) {
    const Vec3& v = camera_cloud[i];
    if (!v.allFinite() || !(v.z() > 0) || v.z() > max_depth_mm) continue;
    const Vec3 d = base_T_camera.linear() * v;
    const double len = d.norm();
    if (!(len > 0)) continue;
    for (int k = 0; k < 3; ++k) out.dirs.push_back(static_cast<float>(d[k] / len));
    out.range.push_back(static_cast<float>(len));
  }
  return out;
}

/// Visibility-aware fit of parts at poses (base frame): each ray cast on the posed assembly;
/// where it meets a part first, the measured point is on it (|range - hit| within tol along
/// the normal, i.e. tol / cos(incidence) along the ray, at most 3 tol: a hit), beyond it (the
/// camera sees through where the part should be: a miss), or in front of it (something hides
/// it: not counted).
struct RayFit {
  std::vector<std::size_t> hits, misses;
  double fitness() const {
    std::size_t h = 0, m = 0;
    for (std::size_t i = 0; i < hits.size(); ++i) {
      h += hits[i];
      m += misses[i];
    }
    return h + m ? static_cast<double>(h) / static_cast<double>(h + m) : 0;
  }
};

/// Ray casting on posed parts' meshes (base frame), brute force with a bounding box per part
/// (a job's parts have few triangles). Open3D's RaycastingScene::CastRays returns no hits
/// with Debian's Open3D 0.16 / Embree 3.13 build (its closest-point queries work).
class RayCaster {
 public:
  RayCaster(const std::vector<PartModel>& parts, const std::vector<Transform>& poses) {
    for (std::size_t i = 0; i < parts.size(); ++i) {
      Item it;
      it.lo = Vec3::Constant(std::numeric_limits<double>::infinity());
      it.hi = -it.lo;
      for (const Eigen::Vector3i& t : parts[i].mesh.triangles) {
        Tri tr;
        tr.a = poses[i] * parts[i].mesh.vertices[static_cast<std::size_t>(t[0])];
        const Vec3 b = poses[i] * parts[i].mesh.vertices[static_cast<std::size_t>(t[1])];
        const Vec3 c = poses[i] * parts[i].mesh.vertices[static_cast<std::size_t>(t[2])];
        tr.e1 = b - tr.a;
        tr.e2 = c - tr.a;
        tr.n = tr.e1.cross(tr.e2);
        if (!(tr.n.norm() > 0)) continue;
        tr.n.normalize();
        for (const Vec3* v : {&std::as_const(tr.a), &b, &c}) {
          it.lo = it.lo.cwiseMin(*v);
          it.hi = it.hi.cwiseMax(*v);
        }
        it.tris.push_back(tr);
      }
      items_.push_back(std::move(it));
    }
  }
  struct Hit {
    double t = std::numeric_limits<double>::infinity();
    std::size_t part = 0;
    Vec3 normal = Vec3::Zero();
  };
  /// The first hit of the ray o + t d (d unit), t > 0.
  Hit cast(const Vec3& o, const Vec3& d) const {
    Hit h;
    const Vec3 inv(1 / d.x(), 1 / d.y(), 1 / d.z());
    for (std::size_t i = 0; i < items_.size(); ++i) {
      const Item& it = items_[i];
      // Slab test.
      double t0 = 0, t1 = h.t;
      for (int k = 0; k < 3; ++k) {
        double ta = (it.lo[k] - o[k]) * inv[k], tb = (it.hi[k] - o[k]) * inv[k];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
      }
      if (!(t0 <= t1)) continue;
      for (const Tri& tr : it.tris) {  // Moller-Trumbore
        const Vec3 pv = d.cross(tr.e2);
        const double det = tr.e1.dot(pv);
        if (std::abs(det) < 1e-12) continue;
        const double id = 1 / det;
        const Vec3 tv = o - tr.a;
        const double u = tv.dot(pv) * id;
        if (u < 0 || u > 1) continue;
        const Vec3 qv = tv.cross(tr.e1);
        const double v = d.dot(qv) * id;
        if (v < 0 || u + v > 1) continue;
        const double t = tr.e2.dot(qv) * id;
        if (t > 1e-9 && t < h.t) {
          h.t = t;
          h.part = i;
          h.normal = tr.n;
        }
      }
    }
    return h;
  }

 private:
  struct Tri {
    Vec3 a, e1, e2, n;
  };
  struct Item {
    Vec3 lo, hi;
    std::vector<Tri> tris;
  };
  std::vector<Item> items_;
};

RayFit ray_fit(const std::vector<PartModel>& parts, const std::vector<Transform>& poses, const Rays& rays, double tol) {
  RayFit out;
  out.hits.assign(parts.size(), 0);
  out.misses.assign(parts.size(), 0);
  const RayCaster caster(parts, poses);
  for (std::size_t k = 0; k < rays.range.size(); ++k) {
    const Vec3 dir(static_cast<double>(rays.dirs[3 * k]), static_cast<double>(rays.dirs[3 * k + 1]),
                   static_cast<double>(rays.dirs[3 * k + 2]));
    const RayCaster::Hit h = caster.cast(rays.origin, dir);
    if (!std::isfinite(h.t)) continue;
    const double cosi = std::abs(dir.dot(h.normal));
    const double along = tol / std::max(cosi, 1.0 / 3.0);
    const double diff = static_cast<double>(rays.range[k]) - h.t;
    if (std::abs(diff) <= along)
      ++out.hits[h.part];
    else if (diff > along)
      ++out.misses[h.part];
  }
  return out;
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
  OrientedCloud dense;   // model_sample_spacing_mm, all faces (the last stages: measured -> model)
  std::vector<bool> contact;  // per dense point: on a contact face
  std::shared_ptr<open3d::t::geometry::RaycastingScene> scene;  // the mesh (part frame): closest points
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
    // All faces: the last stages match measured points to the model, so a face nobody sees
    // (a contact face) pulls nothing, and the plate's surface under a stiffener that has moved
    // off its CAD place is there to explain the plate points it uncovers.
    m.dense = dense[i];
    m.contact = drop;
    {
      namespace core = open3d::core;
      std::vector<float> v;
      std::vector<std::uint32_t> t;
      for (const Vec3& x : parts[i].mesh.vertices)
        for (int k = 0; k < 3; ++k) v.push_back(static_cast<float>(x[k]));
      for (const Eigen::Vector3i& x : parts[i].mesh.triangles)
        for (int k = 0; k < 3; ++k) t.push_back(static_cast<std::uint32_t>(x[k]));
      m.scene = std::make_shared<open3d::t::geometry::RaycastingScene>();
      m.scene->AddTriangles(core::Tensor(v, {static_cast<std::int64_t>(parts[i].mesh.vertices.size()), 3}, core::Float32),
                            core::Tensor(t, {static_cast<std::int64_t>(parts[i].mesh.triangles.size()), 3}, core::UInt32));
    }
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
      {
        // The face's samples (those with its normal): its principal in-plane direction, for
        // the plane-sweep's yaw hypotheses.
        const Vec3 n = accs[k].normal.normalized();
        std::vector<Vec3> on_face;
        const OrientedCloud& d = dense[l.reference_];
        for (std::size_t q = 0; q < d.points.size(); ++q)
          if (d.normals[q].dot(n) > 0.99) on_face.push_back(d.points[q]);
        l.faces_.push_back({n, accs[k].centre / accs[k].area, principal_axis(on_face, n)});
      }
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
  Transform pose = Transform::Identity();
  auto lap = [&](const char* what, std::size_t n) {
    if (debug) {
      const Vec3 c = pose * models_[reference_].centroid;
      std::fprintf(stderr, "locate: %-22s %8zu points, %.2f s; reference centre %.3f %.3f %.3f\n", what, n,
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), c.x(), c.y(), c.z());
    }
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


  // RANSAC, then ICP point-to-plane on the whole model, coarse to fine. RANSAC can settle on
  // a wrong pose (a symmetric stretch, clutter): up to kAttempts seeds, the best fitness kept.
  constexpr int kAttempts = 3;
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
    // Yaw hypotheses: the measured plane's principal in-plane direction laid on each face's
    // (0, 90, 180, 270 degrees: the axis' sign and a near-square outline), each refined by
    // coarse ICP; the full sweep of yaw_steps only when none of them fits.
    std::vector<Vec3> plane_pts;
    plane_pts.reserve(inliers.size());
    for (std::size_t k : inliers) plane_pts.push_back(meas_coarse->points_[k]);
    const Vec3 axis_meas = principal_axis(plane_pts, n_meas);
    std::vector<std::pair<Transform, double>> hyps;  // refined hypotheses, coarse fitness
    auto try_yaws = [&](const Face& f, const Mat3& r0, const std::vector<double>& yaws) {
      for (const double yaw : yaws) {
        const Mat3 rr = Eigen::AngleAxisd(yaw, n_meas).toRotationMatrix() * r0;
        const Transform hyp = make_transform(rr, c_meas - rr * f.centroid);
        const auto [refined, fit] = coarse_icp(hyp, 4 * p.icp_distance_mm, 8);
        if (debug)
          std::fprintf(stderr, "  hypothesis yaw %.1f deg: fitness %.3f\n", yaw * 180 / std::numbers::pi, fit);
        hyps.push_back({refined, fit});
        if (fit > best) {
          best = fit;
          pose = refined;
          r.global_fitness = fit;
        }
      }
    };
    for (const Face& f : faces_) {
      const Mat3 r0 = Quat::FromTwoVectors(f.normal, n_meas).toRotationMatrix();
      const Vec3 a = r0 * f.axis;
      const double yaw0 = std::atan2(n_meas.dot(a.cross(axis_meas)), a.dot(axis_meas));
      if (debug)
        std::fprintf(stderr, "  face n %.2f %.2f %.2f axis %.2f %.2f %.2f; measured n %.2f %.2f %.2f axis %.2f %.2f %.2f\n",
                     f.normal.x(), f.normal.y(), f.normal.z(), f.axis.x(), f.axis.y(), f.axis.z(), n_meas.x(),
                     n_meas.y(), n_meas.z(), axis_meas.x(), axis_meas.y(), axis_meas.z());
      std::vector<double> yaws;
      for (int k = 0; k < 4; ++k) yaws.push_back(yaw0 + k * 0.5 * std::numbers::pi);
      try_yaws(f, r0, yaws);
    }
    lap("plane axes", inliers.size());
    if (best < p.min_fitness) {
      for (const Face& f : faces_) {
        const Mat3 r0 = Quat::FromTwoVectors(f.normal, n_meas).toRotationMatrix();
        std::vector<double> yaws;
        for (int step = 0; step < p.yaw_steps; ++step) yaws.push_back(2 * std::numbers::pi * step / p.yaw_steps);
        try_yaws(f, r0, yaws);
      }
    }
    // The coarse fitness (model samples matched) hardly tells a plate from the plate turned
    // 180 degrees: the hypotheses near the best are judged by what the camera sees (the
    // visibility-aware ray fit of the whole assembly): where the model puts a stiffener that
    // is not there, the camera sees the plate behind it.
    {
      // The best hypotheses (at most 3 within 0.2 of the best coarse fitness), and the best
      // one turned 180 degrees about the plane's normal through the reference part's centre
      // (a plate fits both ways: only the other parts tell them apart), refined likewise.
      std::sort(hyps.begin(), hyps.end(), [](const auto& x, const auto& y) { return x.second > y.second; });
      // Each refined as the chosen one is (so that they compare).
      std::vector<std::pair<Transform, double>> cands;
      for (const auto& hf : hyps)
        if (cands.size() < 3 && hf.second >= best - 0.2) cands.push_back(coarse_icp(hf.first, 2 * p.icp_distance_mm, 10));
      if (!cands.empty()) {
        const Vec3 c = cands.front().first * models_[reference_].centroid;
        const Transform turn = make_transform(Eigen::AngleAxisd(std::numbers::pi, n_meas).toRotationMatrix(), Vec3::Zero());
        Transform twin = turn * cands.front().first;
        twin.translation() += c - turn.linear() * c;
        cands.push_back(coarse_icp(twin, 2 * p.icp_distance_mm, 10));
      }
      const Rays screen_rays = camera_rays(camera_cloud, base_T_camera, p.max_depth_mm, 4);
      double best_ray = -1;
      for (const auto& [h, fit] : cands) {
        const double rf =
            ray_fit(parts_, std::vector<Transform>(parts_.size(), h), screen_rays, p.coarse_voxel_mm).fitness();
        if (debug) std::fprintf(stderr, "  screen: coarse fitness %.3f, ray fitness %.3f\n", fit, rf);
        if (rf > best_ray) {
          best_ray = rf;
          pose = h;
          r.global_fitness = fit;
        }
      }
      if (cands.empty()) {  // (no hypothesis at all)
        std::tie(pose, r.global_fitness) = coarse_icp(pose, 2 * p.icp_distance_mm, 10);
      }
      best = r.global_fitness;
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

  // ---- fine ICP point-to-plane on the whole model (the coarse pose to a few mm) ----
  for (double d : stages(std::min(p.icp_distance_mm, 2 * p.coarse_voxel_mm), 2 * p.icp_final_distance_mm)) {
    o3g::PointCloud src;
    for (std::size_t i = 0; i < models_.size(); ++i) src += *facing_cloud(i, pose);
    const auto res = reg::RegistrationICP(src, meas, d, pose.matrix(), reg::TransformationEstimationPointToPlane(),
                                          reg::ICPConvergenceCriteria(1e-6, 1e-6, 10));
    pose = to_iso(res.transformation_);
  }
  lap("fine icp", 0);

  const double huber = 0.5 * p.icp_final_distance_mm;
  // A measured point is explained by a part (at a pose) when the nearest of its dense samples
  // is within reach and the point is within tol of that sample's plane.
  struct Posed {
    o3g::PointCloud pc;
    std::unique_ptr<o3g::KDTreeFlann> tree;
  };
  auto posed = [&](std::size_t part, const Transform& t) {
    Posed out;
    out.pc = to_o3d(models_[part].dense);
    out.pc.Transform(t.matrix());
    out.tree = std::make_unique<o3g::KDTreeFlann>(out.pc);
    return out;
  };
  std::vector<int> nn(1);
  std::vector<double> d2(1);
  auto near_plane = [&](const Posed& m, const Vec3& v, double reach, double tol) {
    if (m.tree->SearchKNN(v, 1, nn, d2) < 1 || d2[0] > reach * reach) return false;
    const std::size_t q = static_cast<std::size_t>(nn[0]);
    return std::abs(m.pc.normals_[q].dot(v - m.pc.points_[q])) <= tol;
  };
  // ---- the reference part alone, point-to-mesh on the filtered cloud: its outline pulled
  // over the measured face (a plate slid along its stiffeners is brought back) ----
  {
    const Posed ref_coarse = posed(reference_, pose);
    Cloud near;
    for (const Vec3& v : meas.points_)
      if (ref_coarse.tree->SearchKNN(v, 1, nn, d2) > 0 && d2[0] <= 16 * p.icp_distance_mm * p.icp_distance_mm)
        near.push_back(v);
    pose = refine(near, *models_[reference_].scene, pose, stages(4 * p.icp_distance_mm, 2 * p.voxel_mm), huber,
                  kIterations)
               .base_T_part;
  }
  lap("reference coarse", 0);

  // The unfiltered measured points (base frame) near the model: the last stages work on the
  // camera's own points, not the voxel grid's means (which blur a plate's 10 mm edges).
  Cloud raw;
  {
    o3g::PointCloud all_posed;
    for (const Model& m : models_) all_posed.points_.insert(all_posed.points_.end(), m.fine.points.begin(), m.fine.points.end());
    all_posed.Transform(pose.matrix());
    const o3g::KDTreeFlann tree(all_posed);
    const double reach = p.part_search_mm + p.voxel_mm;
    for (const Vec3& v : camera_cloud) {
      if (!v.allFinite() || !(v.z() > 0) || v.z() > p.max_depth_mm) continue;
      const Vec3 b = base_T_camera * v;
      if (tree.SearchKNN(b, 1, nn, d2) > 0 && d2[0] <= reach * reach) raw.push_back(b);
    }
  }
  lap("raw points near", raw.size());

  // The camera's rays (every measured pixel's), for the outline terms of refine().
  const Rays all_rays = camera_rays(camera_cloud, base_T_camera, p.max_depth_mm, 1);
  // The gaps of a part at a pose: the camera's points far beyond the part although their ray
  // meets it (the part alone), where the ray meets it.
  auto gaps_of = [&](std::size_t part, const Transform& at) {
    const RayCaster caster({parts_[part]}, {at});
    std::vector<Vec3> gaps;
    for (std::size_t k = 0; k < all_rays.range.size(); ++k) {
      const Vec3 dir(static_cast<double>(all_rays.dirs[3 * k]), static_cast<double>(all_rays.dirs[3 * k + 1]),
                     static_cast<double>(all_rays.dirs[3 * k + 2]));
      const RayCaster::Hit h = caster.cast(cam, dir);
      if (!std::isfinite(h.t)) continue;
      const double along = 4 * p.icp_final_distance_mm / std::max(std::abs(dir.dot(h.normal)), 1.0 / 3.0);
      if (static_cast<double>(all_rays.range[k]) > h.t + along) gaps.push_back(cam + h.t * dir);
    }
    return gaps;
  };

  // ---- the reference part alone, on the raw points: the workpiece pose ----
  {
    // The gaps: the camera's points far beyond the reference part although their ray meets
    // it (at the pose so far), where the ray meets it.
    const std::vector<OutlineEdge> edges = outline_edges(parts_[reference_].mesh);
    const std::vector<Vec3> gaps = gaps_of(reference_, pose);
    lap("gaps", gaps.size());
    pose = refine(raw, *models_[reference_].scene, pose, stages(2 * p.voxel_mm, p.icp_final_distance_mm), huber,
                  kIterations, /*coarse_only=*/false,
                  OutlineTerms{&cam, &edges, &gaps, &all_rays, 3 * p.voxel_mm, p.icp_final_distance_mm,
                               4 * p.icp_final_distance_mm})
               .base_T_part;
  }
  r.base_T_cad = pose;
  lap("reference refine", 0);

  // ---- each other part on its own (ASSY eq. 1) ----
  const Posed ref_dense = posed(reference_, pose);
  const double sample_reach = 2 * p.model_sample_spacing_mm + p.icp_final_distance_mm;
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
      const Posed part_dense = posed(i, pose);
      Cloud target;
      for (const Vec3& v : raw)
        if (near_plane(part_dense, v, p.part_search_mm + p.voxel_mm, p.part_search_mm + p.voxel_mm) &&
            !near_plane(ref_dense, v, sample_reach, p.icp_final_distance_mm))
          target.push_back(v);
      pr.measured_points = target.size();
      if (target.size() < 30)
        pr.reason = std::to_string(target.size()) + " measured points near the part (expected at least 30)";
      else
      {
        // A thin part (a 10 mm flat bar) moved by most of its thickness can be caught with its
        // near face on the measured far one: starts at the CAD pose and half part_search_mm
        // off it along each axis of the CAD frame, screened on a quarter of the points, the
        // one explaining most points refined.
        const double h = 0.5 * p.part_search_mm;
        Refined best_start;
        best_start.base_T_part = pose;
        bool have = false;
        for (const Vec3& off : {Vec3(0, 0, 0), Vec3(h, 0, 0), Vec3(-h, 0, 0), Vec3(0, h, 0), Vec3(0, -h, 0),
                                Vec3(0, 0, h), Vec3(0, 0, -h)}) {
          const Refined c = refine(target, *models_[i].scene, pose * make_transform(Mat3::Identity(), off),
                                   stages(p.part_search_mm, 2 * p.voxel_mm), huber, kIterations, /*coarse_only=*/true);
          if (!have || c.inliers > best_start.inliers) {
            best_start = c;
            have = true;
          }
        }
        // With the outline terms as the reference part's (projective outline, gaps, the
        // silhouette edges fitted from the rays).
        const std::vector<OutlineEdge> part_edges = outline_edges(parts_[i].mesh);
        const std::vector<Vec3> part_gaps = gaps_of(i, best_start.base_T_part);
        poses[i] = refine(target, *models_[i].scene, best_start.base_T_part,
                          stages(2 * p.voxel_mm, p.icp_final_distance_mm), huber, kIterations, /*coarse_only=*/false,
                          OutlineTerms{&cam, &part_edges, &part_gaps, &all_rays, 3 * p.voxel_mm,
                                       p.icp_final_distance_mm, 4 * p.icp_final_distance_mm, kPartFaceCos})
                       .base_T_part;
      }
    }
  }
  lap("parts refine", 0);

  // The camera-facing model points (base frame) that no part hides from the camera (ray cast
  // on the assembly, each part at its pose): the sample fitness and the RMSE.
  const RayCaster occluders(parts_, poses);
  // Visibility-aware fit (what the camera can see of each part): every measured pixel's ray
  // (the camera's unfiltered points) cast on the posed assembly. Where the ray meets a part,
  // the measured point is on the part (within tolerance along the ray: a hit), beyond it (the
  // camera sees through where the part should be: a miss), or in front of it (something
  // hides it: not counted). A part's fitness is hits / (hits + misses): independent of how
  // densely a grazing face is sampled, and of what hides the part.
  const RayFit final_fit = ray_fit(parts_, poses, camera_rays(camera_cloud, base_T_camera, p.max_depth_mm, 1),
                                   p.icp_final_distance_mm);
  const std::vector<std::size_t>& ray_hits = final_fit.hits;
  const std::vector<std::size_t>& ray_misses = final_fit.misses;
  auto visible_cloud = [&](std::size_t part) {
    auto f = facing_cloud(part, poses[part]);
    f->Transform(poses[part].matrix());
    std::vector<std::size_t> keep;
    for (std::size_t k = 0; k < f->points_.size(); ++k) {
      const Vec3 d = f->points_[k] - cam;
      const double len = d.norm();
      if (!(len > 0)) continue;
      const double th = occluders.cast(cam, d / len).t;
      if (!(th < len - (p.voxel_mm + p.icp_final_distance_mm))) keep.push_back(k);
    }
    return f->SelectByIndex(keep);
  };

  constexpr std::size_t kMinVisible = 50;
  std::size_t hits_all = 0, visible_all = 0;
  auto all = std::make_shared<o3g::PointCloud>();
  const o3g::PointCloud raw_pc = to_o3d(raw);
  for (std::size_t i = 0; i < models_.size(); ++i) {
    PartResult& pr = r.parts[i];
    pr.base_T_part = poses[i];
    pr.variation = pose.inverse() * poses[i];
    pr.centroid_shift_mm = pr.variation * models_[i].centroid - models_[i].centroid;
    const auto src = visible_cloud(i);
    *all += *src;
    if (pr.reference)
      pr.measured_points = static_cast<std::size_t>(
          std::count_if(to_ref.begin(), to_ref.end(), [&](double x) { return x <= p.icp_final_distance_mm; }));
    // A part's own fit on the camera's unfiltered points near the model (the 3 mm voxel grid
    // and the outlier filter thin out a half-hidden 10 mm bar).
    const auto ev = reg::EvaluateRegistration(*src, raw_pc, p.icp_final_distance_mm);
    pr.sample_fitness = ev.fitness_;
    pr.rmse_mm = ev.inlier_rmse_;
    pr.visible_points = ray_hits[i] + ray_misses[i];
    pr.fitness = pr.visible_points ? static_cast<double>(ray_hits[i]) / static_cast<double>(pr.visible_points) : 0;
    hits_all += ray_hits[i];
    visible_all += pr.visible_points;
    if (debug)
      std::fprintf(stderr, "part %s: %zu hits, %zu misses (fitness %.3f), sample fitness %.3f, rmse %.3f\n",
                   pr.name.c_str(), ray_hits[i], ray_misses[i], pr.fitness, pr.sample_fitness, pr.rmse_mm);
    if (pr.reason.empty()) {
      if (pr.visible_points < kMinVisible)
        pr.reason = "only " + std::to_string(pr.visible_points) +
                    " measured points where the camera should see the part (at least " +
                    std::to_string(kMinVisible) + " needed to judge it)";
      else if (pr.fitness < p.min_fitness)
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
  const auto ev = reg::EvaluateRegistration(*all, meas, p.icp_final_distance_mm);
  r.sample_fitness = ev.fitness_;
  r.rmse_mm = ev.inlier_rmse_;
  r.visible_points = visible_all;
  r.fitness = visible_all ? static_cast<double>(hits_all) / static_cast<double>(visible_all) : 0;
  if (debug)
    std::fprintf(stderr, "assembly: fitness %.3f of %zu visible, sample fitness %.3f\n", r.fitness, visible_all,
                 r.sample_fitness);
  auto num = [](double v) { return std::to_string(v).substr(0, 5); };
  if (visible_all < kMinVisible) {
    r.status = Status::poor_match;
    r.reason = "poor match: only " + std::to_string(visible_all) +
               " measured points where the camera should see the workpiece (is this the job's workpiece?)";
  } else if (r.fitness < p.min_fitness) {
    r.status = Status::poor_match;
    r.reason = "poor match: fitness " + num(r.fitness) + " is below min_fitness " + num(p.min_fitness) +
               " (share of the measured points where the camera should see the model that lie on it, within " +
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
