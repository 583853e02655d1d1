// The Open3D-free parts of localisation: mesh area, status names, welds moved to the base.
#include "seamtrack/locate/locate.hpp"

namespace seamtrack::locate {

double Mesh::area_mm2() const {
  double a = 0;
  const auto n = static_cast<int>(vertices.size());
  for (const Eigen::Vector3i& t : triangles) {
    if (t.minCoeff() < 0 || t.maxCoeff() >= n) continue;
    const Vec3& p0 = vertices[static_cast<std::size_t>(t[0])];
    const Vec3& p1 = vertices[static_cast<std::size_t>(t[1])];
    const Vec3& p2 = vertices[static_cast<std::size_t>(t[2])];
    a += 0.5 * (p1 - p0).cross(p2 - p0).norm();
  }
  return a;
}

const char* to_string(Status s) {
  switch (s) {
    case Status::ok: return "ok";
    case Status::poor_match: return "poor_match";
    case Status::no_points: return "no_points";
  }
  return "?";
}

const PartResult* Result::part(const std::string& name) const {
  for (const PartResult& p : parts)
    if (p.name == name) return &p;
  return nullptr;
}

std::vector<WeldInBase> welds_in_base(const job::Job& job, const Result& result) {
  std::vector<WeldInBase> out;
  out.reserve(job.welds.size());
  for (const job::Weld& w : job.welds) {
    const PartResult* p = result.part(w.part);
    const Transform t = p ? p->base_T_part : result.base_T_cad;
    WeldInBase b;
    b.name = w.name;
    b.part = w.part;
    b.start_mm = t * w.start_mm;
    b.end_mm = t * w.end_mm;
    b.start_posture = t.linear() * w.start_posture;
    b.scan_direction = t.linear() * w.scan_direction;
    if (w.posture_change) b.posture_change_mm = t * w.posture_change->at_mm;
    out.push_back(std::move(b));
  }
  return out;
}

}  // namespace seamtrack::locate
