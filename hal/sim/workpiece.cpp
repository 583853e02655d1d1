// Workpiece: a joint profile swept along the seam curve, and the laser-plane stripe.
#include "seamtrack/sim/workpiece.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace seamtrack::sim {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kPlaneTolMm = 1e-10;

bool finite_all(std::initializer_list<double> v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

std::string num(double v) {
  std::string s = std::to_string(v);
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

// Illinois (modified regula falsi) on [a, b] with g(a), g(b) of opposite signs.
template <class G>
double illinois(G&& g, double a, double b, double ga, double gb, double tol) {
  int side = 0;
  double c = a;
  for (int it = 0; it < 80; ++it) {
    c = (a * gb - b * ga) / (gb - ga);
    if (!(c > std::min(a, b) && c < std::max(a, b))) c = 0.5 * (a + b);
    const double gc = g(c);
    if (std::abs(gc) < tol || std::abs(b - a) < 1e-14) return c;
    if ((gc > 0) == (gb > 0)) {
      b = c;
      gb = gc;
      if (side == -1) ga *= 0.5;
      side = -1;
    } else {
      a = c;
      ga = gc;
      if (side == +1) gb *= 0.5;
      side = +1;
    }
  }
  return c;
}

}  // namespace

const char* to_string(StripeStatus s) {
  switch (s) {
    case StripeStatus::ok: return "ok";
    case StripeStatus::before_start: return "before_start";
    case StripeStatus::after_end: return "after_end";
    case StripeStatus::no_intersection: return "no_intersection";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------
// JointSpec

JointSpec JointSpec::from_config(const config::JointConfig& j) {
  JointSpec s;
  s.type = j.type;
  s.root_gap_mm = j.root_gap_mm;
  s.thickness_mm = j.thickness_mm;
  if (j.groove_angle_rad > 0) {
    s.groove_angle_rad = j.groove_angle_rad;
  } else if (const auto d = config::default_groove_angle_deg(j.type)) {
    s.groove_angle_rad = *d * kDeg;
  }
  return s;
}

std::string JointSpec::validate() const {
  using config::JointType;
  if (!finite_all({groove_angle_rad, root_gap_mm, thickness_mm, hi_lo_mm, plate_half_width_mm,
                   feature_distance_mm, stripe_step_mm})) {
    return "joint parameters must be finite numbers";
  }
  if (!(plate_half_width_mm > 0)) return "plate_half_width_mm must be > 0";
  if (!(feature_distance_mm > 0)) return "feature_distance_mm must be > 0";
  if (!(stripe_step_mm > 0)) return "stripe_step_mm must be > 0";
  if (root_gap_mm < 0) return "root_gap_mm must be >= 0";
  const double w = plate_half_width_mm;
  if (hi_lo_mm != 0 && type != JointType::v_groove) return "hi_lo_mm applies to v_groove only";
  switch (type) {
    case JointType::v_groove: {
      if (!(thickness_mm > 0)) return "v_groove: thickness_mm must be > 0";
      if (!(std::abs(hi_lo_mm) < thickness_mm)) {
        return "v_groove: |hi_lo_mm| " + num(std::abs(hi_lo_mm)) + " must be less than thickness_mm " +
               num(thickness_mm);
      }
      if (!(groove_angle_rad > 0 && groove_angle_rad < 170 * kDeg)) {
        return "v_groove: groove angle must be in (0, 170) deg (got " +
               num(groove_angle_rad / kDeg) + ")";
      }
      const double a = root_gap_mm / 2 + thickness_mm * std::tan(groove_angle_rad / 2);
      if (!(w > a)) {
        return "v_groove: plate_half_width_mm " + num(w) +
               " must exceed the groove's half width at the top " + num(a) + " mm";
      }
      break;
    }
    case JointType::fillet:
      if (!(groove_angle_rad >= 10 * kDeg && groove_angle_rad <= 170 * kDeg)) {
        return "fillet: angle between the plates must be in [10, 170] deg (got " +
               num(groove_angle_rad / kDeg) + ")";
      }
      if (!(feature_distance_mm < w)) return "fillet: feature_distance_mm must be < plate_half_width_mm";
      break;
    case JointType::lap:
      if (!(thickness_mm > 0)) return "lap: thickness_mm must be > 0";
      if (!(feature_distance_mm < w)) return "lap: feature_distance_mm must be < plate_half_width_mm";
      break;
    case JointType::butt:
      if (!(thickness_mm > 0)) return "butt: thickness_mm must be > 0";
      if (!(w > root_gap_mm / 2)) return "butt: plate_half_width_mm must exceed half the root gap";
      if (!(feature_distance_mm > root_gap_mm / 2 && feature_distance_mm < w)) {
        return "butt: feature_distance_mm must lie between half the root gap and "
               "plate_half_width_mm";
      }
      break;
  }
  return {};
}

// ---------------------------------------------------------------------------------------
// Workpiece construction

Workpiece::Workpiece(SeamCurve curve, const JointSpec& joint, const Vec3& up)
    : curve_(std::move(curve)), joint_(joint), up_(up) {
  const std::string err = build();
  if (!err.empty()) throw std::invalid_argument("Workpiece: " + err);
}

Workpiece::Workpiece(SeamCurve curve, const JointSpec& joint, const Vec3& up, std::string& error)
    : curve_(std::move(curve)), joint_(joint), up_(up) {
  error = build();
}

WorkpieceResult Workpiece::create(SeamCurve curve, const JointSpec& joint, const Vec3& up) {
  WorkpieceResult r;
  Workpiece w(std::move(curve), joint, up, r.error);
  if (r.error.empty()) r.workpiece = std::move(w);
  return r;
}

std::string Workpiece::build() {
  using config::JointType;
  if (std::string e = joint_.validate(); !e.empty()) return e;
  if (!up_.allFinite() || up_.norm() < 1e-9) return "the up vector must be finite and non-zero";
  up_.normalize();
  // The normal N comes from "up" by Gram-Schmidt against T: the seam must never run along up.
  const double len = curve_.length();
  const int checks = std::max(2, static_cast<int>(std::ceil(len)) + 1);
  for (int i = 0; i < checks; ++i) {
    const double s = len * static_cast<double>(i) / static_cast<double>(checks - 1);
    if (up_.cross(curve_.tangent(s)).norm() < 0.05) {
      return "the seam runs (nearly) along the up vector at s = " + num(s) +
             " mm; give an up vector across the seam";
    }
  }

  const double w = joint_.plate_half_width_mm;
  const double t = joint_.thickness_mm;
  const double g = joint_.root_gap_mm;
  const double dist = joint_.feature_distance_mm;
  profile_count_ = 0;
  named_vertex_count_ = 0;
  distance_feature_count_ = 0;
  mirror_count_ = 0;
  profile_features_.clear();
  auto vtx = [&](double y, double z) {
    profile_[static_cast<std::size_t>(profile_count_)] = Vec2(y, z);
    return profile_count_++;
  };
  auto name_vertex = [&](std::string_view n, int v) {
    named_vertices_[static_cast<std::size_t>(named_vertex_count_++)] = NamedVertex{n, v};
  };
  auto dist_feature = [&](std::string_view n, int ref, int from, int dir) {
    distance_features_[static_cast<std::size_t>(distance_feature_count_++)] =
        DistanceFeature{n, ref, from, dir};
  };
  auto mirror = [&](int src, int mir) {
    mirrors_[static_cast<std::size_t>(mirror_count_++)] = MirrorPair{src, mir};
  };

  switch (joint_.type) {
    case JointType::v_groove: {
      const double a = g / 2 + t * std::tan(joint_.groove_angle_rad / 2);
      // Hi-lo: the -B plate h/2 lower, the +B plate h/2 higher; the root's step (the +B
      // plate's root face above the backing, or the backing's below the -B plate's root) is
      // a wall at the gap's +B side.
      const double h = joint_.hi_lo_mm, lo = -h / 2, hi = h / 2;
      vtx(-w, lo);
      const int tel = vtx(-a, lo);
      int teb;
      const double zb = -t + std::min(lo, hi);  // the backing, under the lower plate's root
      if (g > 0) {
        vtx(-g / 2, -t + lo);
        if (h > 0) {
          teb = vtx(0, zb);
          vtx(g / 2, zb);
          vtx(g / 2, -t + hi);
        } else if (h < 0) {
          vtx(-g / 2, zb);
          teb = vtx(0, zb);
          vtx(g / 2, zb);
        } else {
          teb = vtx(0, -t);
          vtx(g / 2, -t);
        }
      } else if (h > 0) {
        teb = vtx(0, -t + lo);
        vtx(0, -t + hi);
      } else if (h < 0) {
        vtx(0, -t + lo);
        teb = vtx(0, -t + hi);
      } else {
        teb = vtx(0, -t);
      }
      const int ter = vtx(a, hi);
      vtx(w, hi);
      seam_name_ = "Te_c";
      name_vertex("Te_l", tel);
      name_vertex("Te_r", ter);
      name_vertex("Te_b", teb);
      mirror(tel, ter - 1);  // left bevel seen in the right bevel
      mirror(ter - 1, tel);
      profile_features_.set("Te_c", Vec2(0, 0));
      profile_features_.set("Te_l", profile_[static_cast<std::size_t>(tel)]);
      profile_features_.set("Te_r", profile_[static_cast<std::size_t>(ter)]);
      profile_features_.set("Te_b", profile_[static_cast<std::size_t>(teb)]);
      break;
    }
    case JointType::fillet: {
      const double h = joint_.groove_angle_rad / 2;
      const Vec2 dl(-std::sin(h), std::cos(h)), dr(std::sin(h), std::cos(h));
      vtx(w * dl.x(), w * dl.y());
      const int p0 = vtx(0, 0);
      vtx(w * dr.x(), w * dr.y());
      seam_name_ = "p0";
      name_vertex("p0", p0);
      dist_feature("p1", -1, p0, -1);
      dist_feature("p2", -1, p0, +1);
      mirror(0, 1);
      mirror(1, 0);
      profile_features_.set("p0", Vec2(0, 0));
      profile_features_.set("p1", dist * dl);
      profile_features_.set("p2", dist * dr);
      break;
    }
    case JointType::lap: {
      vtx(-w, t);
      const int edge_top = vtx(0, t);
      const int p0 = vtx(0, 0);
      vtx(w, 0);
      seam_name_ = "p0";
      name_vertex("p0", p0);
      dist_feature("p1", edge_top, edge_top, -1);
      dist_feature("p2", -1, p0, +1);
      mirror(2, 1);  // lower plate seen in the edge face
      mirror(1, 2);  // edge face seen in the lower plate
      profile_features_.set("p0", Vec2(0, 0));
      profile_features_.set("p1", Vec2(-dist, t));
      profile_features_.set("p2", Vec2(dist, 0));
      break;
    }
    case JointType::butt: {
      vtx(-w, 0);
      if (g > 0) {
        const int el = vtx(-g / 2, 0);
        vtx(-g / 2, -t);
        vtx(g / 2, -t);
        const int er = vtx(g / 2, 0);
        dist_feature("p1", -1, el, -1);
        dist_feature("p2", -1, er, +1);
        mirror(1, 3);  // the gap walls face each other
        mirror(3, 1);
      } else {
        const int c = vtx(0, 0);
        dist_feature("p1", -1, c, -1);
        dist_feature("p2", -1, c, +1);
      }
      vtx(w, 0);
      seam_name_ = "p0";
      profile_features_.set("p0", Vec2(0, 0));
      profile_features_.set("p1", Vec2(-dist, 0));
      profile_features_.set("p2", Vec2(dist, 0));
      break;
    }
  }
  profile_features_.set("ed_l", profile_[0]);
  profile_features_.set("ed_r", profile_[static_cast<std::size_t>(profile_count_ - 1)]);
  return {};
}

// ---------------------------------------------------------------------------------------
// Geometry

SectionFrame Workpiece::frame(double s_mm) const {
  const double sc = std::clamp(s_mm, 0.0, curve_.length());
  SectionFrame f;
  f.t = curve_.tangent(sc);
  f.n = (up_ - up_.dot(f.t) * f.t).normalized();
  f.b = f.n.cross(f.t);
  f.origin = curve_.point_extended(s_mm);
  return f;
}

Vec3 Workpiece::surface_point(double s_mm, const Vec2& yz) const {
  return frame(s_mm).to_base(yz);
}

Transform Workpiece::tool_pose_on_seam(double s_mm) const {
  const SectionFrame f = frame(s_mm);
  Mat3 r;
  r.col(0) = f.t;
  r.col(1) = -f.b;
  r.col(2) = -f.n;
  return make_transform(r, f.origin);
}

std::optional<double> Workpiece::solve_on_plane(const LaserPlane& plane, const Vec2& yz,
                                                double s_hint) const {
  auto f = [&](double s) { return plane.signed_distance_mm(surface_point(s, yz)); };
  const double len = curve_.length();
  const double margin = 2 * joint_.plate_half_width_mm + 200.0;
  const double lo_lim = -margin, hi_lim = len + margin;
  double s = std::clamp(s_hint, lo_lim, hi_lim);
  // Newton with a central-difference derivative.
  for (int it = 0; it < 30; ++it) {
    const double fs = f(s);
    if (std::abs(fs) < kPlaneTolMm) return s;
    constexpr double h = 1e-4;
    const double d = (f(s + h) - f(s - h)) / (2 * h);
    if (std::abs(d) < 1e-9) break;
    double step = fs / d;
    step = std::clamp(step, -20.0, 20.0);
    s -= step;
    if (s < lo_lim || s > hi_lim) break;
    if (std::abs(step) < 1e-13) {
      if (std::abs(f(s)) < 1e-7) return s;
      break;
    }
  }
  // Bracket outward from the hint, then Illinois.
  const double s0 = std::clamp(s_hint, lo_lim, hi_lim);
  const double f0 = f(s0);
  if (std::abs(f0) < kPlaneTolMm) return s0;
  constexpr double kStep = 2.0;
  double prev_lo = s0, prev_hi = s0, f_lo = f0, f_hi = f0;
  for (int k = 1;; ++k) {
    const double a = s0 - kStep * k, b = s0 + kStep * k;
    const bool a_in = a >= lo_lim, b_in = b <= hi_lim;
    if (!a_in && !b_in) break;
    if (b_in) {
      const double fb = f(b);
      if ((fb > 0) != (f_hi > 0)) {
        return illinois(f, prev_hi, b, f_hi, fb, kPlaneTolMm);
      }
      prev_hi = b;
      f_hi = fb;
    }
    if (a_in) {
      const double fa = f(a);
      if ((fa > 0) != (f_lo > 0)) {
        return illinois(f, a, prev_lo, fa, f_lo, kPlaneTolMm);
      }
      prev_lo = a;
      f_lo = fa;
    }
  }
  return std::nullopt;
}

// ---------------------------------------------------------------------------------------
// Intersection

StripeStatus Workpiece::intersect(const LaserPlane& plane_in, double s_hint, Stripe& out) const {
  LaserPlane plane = plane_in;
  const double nrm = plane.normal.norm();
  out.count = 0;
  out.features.clear();
  out.status = StripeStatus::no_intersection;
  out.joint = joint_.type;
  out.profile = profile_;
  out.profile_count = profile_count_;
  out.mirrors = mirrors_;
  out.mirror_count = mirror_count_;
  if (!(nrm > 0) || !plane.normal.allFinite() || !std::isfinite(plane.d_mm)) {
    out.plane_base = plane;
    out.frame = frame(s_hint);
    return out.status;
  }
  plane.normal /= nrm;
  plane.d_mm /= nrm;
  out.plane_base = plane;
  const double len = curve_.length();

  const auto seam_s = solve_on_plane(plane, Vec2(0, 0), s_hint);
  if (!seam_s) {
    out.frame = frame(s_hint);
    out.seam_s_mm = s_hint;
    out.seam_base_mm = curve_.point_extended(s_hint);
    return out.status;
  }
  out.seam_s_mm = *seam_s;
  out.seam_base_mm = surface_point(*seam_s, Vec2(0, 0));
  out.status = (*seam_s < 0) ? StripeStatus::before_start
               : (*seam_s > len) ? StripeStatus::after_end
                                 : StripeStatus::ok;
  out.frame = frame(std::clamp(*seam_s, 0.0, len));
  out.frame.origin = curve_.point(std::clamp(*seam_s, 0.0, len));

  // Candidate points along the profile: vertices and subdivisions.
  struct Cand {
    Vec2 yz;
    int segment;
    int vertex;  // vertex index, -1 for a subdivision
    bool has_root;
    double s;
  };
  std::array<Cand, kMaxStripePoints> cand{};
  int nc = 0;
  double total = 0;
  for (int k = 0; k + 1 < profile_count_; ++k) {
    total += (profile_[static_cast<std::size_t>(k + 1)] - profile_[static_cast<std::size_t>(k)]).norm();
  }
  // Leave room for the vertices and a few clip points.
  const double max_pieces = static_cast<double>(kMaxStripePoints - 2 * profile_count_ - 8);
  const double step = std::max(joint_.stripe_step_mm, total / max_pieces);
  for (int k = 0; k + 1 < profile_count_; ++k) {
    const Vec2 a = profile_[static_cast<std::size_t>(k)];
    const Vec2 b = profile_[static_cast<std::size_t>(k + 1)];
    const int pieces = std::max(1, static_cast<int>(std::ceil((b - a).norm() / step - 1e-9)));
    for (int j = 0; j < pieces; ++j) {
      const double lam = static_cast<double>(j) / static_cast<double>(pieces);
      cand[static_cast<std::size_t>(nc++)] = Cand{a + lam * (b - a), k, j == 0 ? k : -1, false, 0};
    }
  }
  cand[static_cast<std::size_t>(nc++)] =
      Cand{profile_[static_cast<std::size_t>(profile_count_ - 1)], profile_count_ - 2,
           profile_count_ - 1, false, 0};

  // Roots: walk left from the seam-nearest candidate and right, each seeded by its neighbour.
  int mid = 0;
  for (int i = 0; i < nc; ++i) {
    if (cand[static_cast<std::size_t>(i)].yz.norm() < cand[static_cast<std::size_t>(mid)].yz.norm()) mid = i;
  }
  auto solve = [&](int i, double hint) {
    Cand& c = cand[static_cast<std::size_t>(i)];
    const auto r = solve_on_plane(plane, c.yz, hint);
    c.has_root = r.has_value();
    c.s = r.value_or(hint);
    return c.s;
  };
  {
    double hint = solve(mid, *seam_s);
    for (int i = mid + 1; i < nc; ++i) hint = solve(i, hint);
    hint = cand[static_cast<std::size_t>(mid)].s;
    for (int i = mid - 1; i >= 0; --i) hint = solve(i, hint);
  }
  auto exists = [&](const Cand& c) { return c.has_root && c.s >= 0.0 && c.s <= len; };
  auto push = [&](const Vec2& yz, double s, int segment, bool vertex, bool run_start) {
    if (out.count >= kMaxStripePoints) return;
    StripePoint& p = out.points[static_cast<std::size_t>(out.count++)];
    p.yz = yz;
    p.s_mm = s;
    p.p_base = surface_point(s, yz);
    p.segment = segment;
    p.vertex = vertex;
    p.run_start = run_start;
  };
  // The point between candidates a (existing) and b (not) where the plate ends.
  auto clip = [&](const Cand& a, const Cand& b, double& s_out) {
    const double bound = (b.s < 0.0) ? 0.0 : len;
    double hint = a.s;
    auto gfun = [&](double lam) {
      const Vec2 yz = a.yz + lam * (b.yz - a.yz);
      const auto r = solve_on_plane(plane, yz, hint);
      if (r) hint = *r;
      return (r ? *r : hint) - bound;
    };
    const double lam = illinois(gfun, 0.0, 1.0, a.s - bound, b.s - bound, 1e-9);
    const Vec2 yz = a.yz + lam * (b.yz - a.yz);
    s_out = std::clamp(solve_on_plane(plane, yz, hint).value_or(bound), 0.0, len);
    return yz;
  };

  bool in_run = false;
  std::array<int, kMaxProfileVertices> vertex_point{};
  vertex_point.fill(-1);
  for (int i = 0; i < nc; ++i) {
    const Cand& c = cand[static_cast<std::size_t>(i)];
    const bool ex = exists(c);
    if (i > 0) {
      const Cand& p = cand[static_cast<std::size_t>(i - 1)];
      const bool pex = exists(p);
      if (pex != ex && p.has_root && c.has_root) {
        double s_clip = 0;
        const Vec2 yz = pex ? clip(p, c, s_clip) : clip(c, p, s_clip);
        push(yz, s_clip, p.segment, false, !in_run);
        in_run = true;
      }
    }
    if (ex) {
      if (c.vertex >= 0) vertex_point[static_cast<std::size_t>(c.vertex)] = out.count;
      push(c.yz, c.s, std::min(c.segment, profile_count_ - 2), c.vertex >= 0, !in_run);
      in_run = true;
    } else {
      in_run = false;
    }
  }

  if (out.count > 0) {
    out.features.set("ed_l", out.points[0].p_base);
    out.features.set("ed_r", out.points[static_cast<std::size_t>(out.count - 1)].p_base);
  }
  if (out.status != StripeStatus::ok) return out.status;

  out.features.set(seam_name_, out.seam_base_mm);
  for (int i = 0; i < named_vertex_count_; ++i) {
    const NamedVertex& nv = named_vertices_[static_cast<std::size_t>(i)];
    const int pi = vertex_point[static_cast<std::size_t>(nv.vertex)];
    if (pi >= 0) out.features.set(nv.name, out.points[static_cast<std::size_t>(pi)].p_base);
  }
  const double dist = joint_.feature_distance_mm;
  for (int i = 0; i < distance_feature_count_; ++i) {
    const DistanceFeature& df = distance_features_[static_cast<std::size_t>(i)];
    Vec3 ref = out.seam_base_mm;
    if (df.ref_vertex >= 0) {
      const int pi = vertex_point[static_cast<std::size_t>(df.ref_vertex)];
      if (pi < 0) continue;
      ref = out.points[static_cast<std::size_t>(pi)].p_base;
    }
    double hint = *seam_s;
    for (int v = df.from; v + df.dir >= 0 && v + df.dir < profile_count_; v += df.dir) {
      const Vec2 a = profile_[static_cast<std::size_t>(v)];
      const Vec2 b = profile_[static_cast<std::size_t>(v + df.dir)];
      bool ok_eval = true;
      auto gfun = [&](double lam) {
        const auto r = solve_on_plane(plane, a + lam * (b - a), hint);
        if (!r) {
          ok_eval = false;
          return 0.0;
        }
        hint = *r;
        return (surface_point(*r, a + lam * (b - a)) - ref).norm() - dist;
      };
      const double g0 = gfun(0.0);
      const double g1 = gfun(1.0);
      if (!ok_eval) break;
      if (g1 < 0) continue;
      const double lam = (g0 >= 0) ? 0.0 : illinois(gfun, 0.0, 1.0, g0, g1, 1e-10);
      const Vec2 yz = a + lam * (b - a);
      const auto r = solve_on_plane(plane, yz, hint);
      if (ok_eval && r && *r >= 0.0 && *r <= len) out.features.set(df.name, surface_point(*r, yz));
      break;
    }
  }
  return out.status;
}

}  // namespace seamtrack::sim
