// Joint feature points from a centre line (extract/features.hpp).
//
// Test data: exact per-column centre lines made from the simulator's geometry (the laser
// plane of config/sim-cell.yaml's sensor at a tool pose meeting sim::Workpiece, projected
// through the calibrated camera, one row per column where the camera sees the surface) and
// the simulator's truth (the projection of stripe.seam_base_mm). Noise, holes, jumping
// points, ghost lines and spurious runs are added on top. Real images: a per-column gray
// barycentre of our own.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/extract/features.hpp"
#include "seamtrack/sim/workpiece.hpp"

#include "test_support.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <optional>
#include <random>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

using namespace seamtrack;
using extract::CenterLine;
using extract::ColumnState;
using extract::FeatureExtractor;
using extract::FeatureParams;
using extract::Joint;
using extract::JointFeatures;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr int kWidth = 1536;
constexpr int kHeight = 1024;

std::size_t at(int i) { return static_cast<std::size_t>(i); }

const config::CellConfig& cell() {
  static const config::CellConfig c = [] {
    const auto r = config::load_cell_config(std::string(SEAMTRACK_SOURCE_DIR) + "/config/sim-cell.yaml");
    if (!r.ok()) throw std::runtime_error("config/sim-cell.yaml does not load");
    return *r.config;
  }();
  return c;
}

const SensorModel& sensor() {
  static const SensorModel s = cell().calibration.sensor_model();
  return s;
}

const char* name(Joint j) {
  switch (j) {
    case Joint::v_groove: return "v_groove";
    case Joint::fillet: return "fillet";
    case Joint::lap: return "lap";
    case Joint::butt: return "butt";
  }
  return "?";
}

// Is the profile point q (on segment seg) seen from c, both in the cross-section? The same
// test as the simulator's renderer (back faces and occlusion by the profile).
bool visible_from(const Vec2& c, const Vec2& q, int seg, std::span<const Vec2> prof) {
  const std::size_t n = prof.size();
  if (seg < 0 || static_cast<std::size_t>(seg) + 1 >= n) return false;
  const Vec2 d = prof[static_cast<std::size_t>(seg) + 1] - prof[static_cast<std::size_t>(seg)];
  const Vec2 outward(-d.y(), d.x());
  if ((c - q).dot(outward) <= 0.0) return false;
  const Vec2 r = q - c;
  for (std::size_t j = 0; j + 1 < n; ++j) {
    if (static_cast<int>(j) == seg) continue;
    const Vec2 a = prof[j], e = prof[j + 1] - prof[j];
    const double denom = r.x() * e.y() - r.y() * e.x();
    if (std::abs(denom) < 1e-12) continue;
    const Vec2 ac = a - c;
    const double alpha = (ac.x() * e.y() - ac.y() * e.x()) / denom;
    const double beta = (ac.x() * r.y() - ac.y() * r.x()) / denom;
    if (beta < -1e-9 || beta > 1.0 + 1e-9) continue;
    if (alpha <= 1e-9 || alpha >= 1.0 - 1e-9) continue;
    if ((c + alpha * r - q).norm() < 1e-6) continue;
    return false;
  }
  return true;
}

void recount(CenterLine& line) {
  line.valid_count = 0;
  line.u_min = 0;
  line.u_max = -1;
  for (int u = 0; u < line.width; ++u) {
    if (!line.ok(u)) continue;
    if (line.valid_count == 0) line.u_min = u;
    line.u_max = u;
    ++line.valid_count;
  }
}

void blank_line(CenterLine& line, int width) {
  line.width = width;
  line.v.assign(at(width), 0.f);
  line.peak.assign(at(width), 0.f);
  line.stripe_width.assign(at(width), 0.f);
  line.state.assign(at(width), ColumnState::none);
  line.valid_count = 0;
  line.u_min = 0;
  line.u_max = -1;
}

struct Pose {
  double s = 100;        // tool arc length on the seam
  double dy = 0, dz = 0; // lateral (B) and height (N) offsets of the tool, mm
  Vec3 rpy = Vec3::Zero();  // small rotation of the tool (its own axes), rad
};

struct Truth {
  bool ok = false;
  Vec2 seam = Vec2::Zero();
  sim::Features2 features;  // projected truth features (sim names: _l = -B = image right)
};

// The exact centre line: every chord of the 3D stripe sampled finely, kept where the camera
// sees it, projected; each integer column the projected polyline crosses exactly once gets
// its row (columns crossed by two visible pieces are left empty, like an extractor that
// refuses an ambiguous column).
Truth exact_line(const sim::Workpiece& wp, const Pose& pose, CenterLine& line) {
  const auto& cal = cell().calibration;
  Transform base_T_tool = wp.tool_pose_on_seam(pose.s);
  const sim::SectionFrame f = wp.frame(pose.s);
  base_T_tool.translation() += pose.dy * f.b + pose.dz * f.n;
  base_T_tool.linear() = base_T_tool.linear() * rotation_from_rpy(pose.rpy.x(), pose.rpy.y(), pose.rpy.z());
  const Transform base_T_camera = base_T_tool * cal.tool_T_camera;
  const Transform cam_T_base = base_T_camera.inverse();
  sim::Stripe st;
  wp.intersect(plane_in_base(cal.laser_plane, base_T_camera), pose.s + 50, st);
  const CameraModel cam = cal.camera_model();
  blank_line(line, kWidth);
  std::vector<int> hits(at(kWidth), 0);
  const Vec2 cam_sec = st.frame.to_section(base_T_camera.translation());
  const auto prof = st.profile_span();
  const auto pts = st.span();
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    if (pts[i + 1].run_start) continue;
    const auto& a = pts[i];
    const auto& b = pts[i + 1];
    constexpr int m = 400;
    std::optional<Vec2> prev;
    for (int j = 0; j <= m; ++j) {
      const double lam = j / static_cast<double>(m);
      const Vec2 yz = a.yz + lam * (b.yz - a.yz);
      std::optional<Vec2> uv;
      if (visible_from(cam_sec, yz, a.segment, prof)) {
        uv = cam.project(cam_T_base * (a.p_base + lam * (b.p_base - a.p_base)));
      }
      if (uv && (uv->y() < 0 || uv->y() > kHeight - 1)) uv.reset();
      if (uv && prev && uv->x() != prev->x()) {
        const double u0 = prev->x(), u1 = uv->x();
        const int x0 = static_cast<int>(std::ceil(std::min(u0, u1)));
        const int x1 = static_cast<int>(std::floor(std::max(u0, u1)));
        for (int x = std::max(0, x0); x <= std::min(kWidth - 1, x1); ++x) {
          const double t = (x - u0) / (u1 - u0);
          const auto vv = static_cast<float>(prev->y() + t * (uv->y() - prev->y()));
          const auto xs = at(x);
          if (hits[xs] > 0 && std::abs(line.v[xs] - vv) < 1e-3f) continue;  // a shared sample
          ++hits[xs];
          line.v[xs] = vv;
        }
      }
      prev = uv;
    }
  }
  for (int x = 0; x < kWidth; ++x) {
    if (hits[at(x)] != 1) continue;
    line.state[at(x)] = ColumnState::ok;
    line.peak[at(x)] = 255;
    line.stripe_width[at(x)] = 5;
  }
  recount(line);
  Truth t;
  t.ok = st.ok();
  if (const auto p = cam.project(cam_T_base * st.seam_base_mm)) t.seam = *p;
  for (const auto& e : st.features) {
    if (const auto p = cam.project(cam_T_base * e.value)) t.features.set(e.name, *p);
  }
  return t;
}

sim::Workpiece workpiece(Joint joint, std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1, 1);
  sim::JointSpec j;
  switch (joint) {
    case Joint::v_groove:
      j.type = config::JointType::v_groove;
      j.groove_angle_rad = (75 + 30 * U(rng)) * kDeg;  // 45 .. 105 deg
      j.root_gap_mm = 1 + U(rng);                       // 0 .. 2 mm
      j.thickness_mm = 8 + 3 * U(rng);                  // 5 .. 11 mm
      break;
    case Joint::fillet:
      j.type = config::JointType::fillet;
      j.groove_angle_rad = (90 + 30 * U(rng)) * kDeg;  // 60 .. 120 deg
      break;
    case Joint::lap:
      j.type = config::JointType::lap;
      j.thickness_mm = 3 + 2 * U(rng);  // 1 .. 5 mm
      break;
    case Joint::butt:
      j.type = config::JointType::butt;
      j.root_gap_mm = 1.25 + 0.75 * U(rng);  // 0.5 .. 2 mm
      j.thickness_mm = 6 + 3 * U(rng);       // 3 .. 9 mm
      break;
  }
  const std::vector<Vec3> seam{Vec3(400, -120, 200), Vec3(400, 130, 200)};
  return sim::Workpiece(sim::SeamCurve(seam), j);
}

// Lateral offsets +-10 mm, heights +-5 mm, rotations +-5 deg about each tool axis.
Pose random_pose(std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1, 1);
  Pose p;
  p.dy = 10 * U(rng);
  p.dz = 5 * U(rng);
  p.rpy = Vec3(5 * kDeg * U(rng), 5 * kDeg * U(rng), 5 * kDeg * U(rng));
  return p;
}

void add_noise(CenterLine& line, double sigma, std::mt19937& rng) {
  std::normal_distribution<double> G(0, sigma);
  for (int u = 0; u < line.width; ++u) {
    if (line.ok(u)) line.v[at(u)] += static_cast<float>(G(rng));
  }
}

struct Stats {
  std::vector<double> err;
  int invalid = 0;
  double quantile(double q) const {
    if (err.empty()) return 1e9;
    std::vector<double> e = err;
    std::sort(e.begin(), e.end());
    return e[std::min(e.size() - 1, static_cast<std::size_t>(q * static_cast<double>(e.size())))];
  }
  double max() const { return err.empty() ? 1e9 : *std::max_element(err.begin(), err.end()); }
};

FeatureExtractor make_extractor(Joint j, bool with_sensor = true, const FeatureParams& p = {}) {
  FeatureExtractor fx(j, kWidth, p);
  if (with_sensor) fx.set_sensor(&sensor());
  return fx;
}

const Joint kJoints[] = {Joint::v_groove, Joint::fillet, Joint::lap, Joint::butt};

// Named point / line look-ups that fail the test (instead of dereferencing null).
Vec2 pt(const JointFeatures& f, const char* n) {
  const Vec2* p = f.points.find(n);
  EXPECT_NE(p, nullptr) << n;
  return p != nullptr ? *p : Vec2(std::nan(""), std::nan(""));
}
Vec2 pt(const Truth& t, const char* n) {
  const Vec2* p = t.features.find(n);
  EXPECT_NE(p, nullptr) << n;
  return p != nullptr ? *p : Vec2(std::nan(""), std::nan(""));
}
extract::FittedLine ln(const JointFeatures& f, const char* n) {
  const extract::FittedLine* l = f.lines.find(n);
  EXPECT_NE(l, nullptr) << n;
  return l != nullptr ? *l : extract::FittedLine{};
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Accuracy on exact centre lines.

// Line intersections are exact: v_groove (Te_c from Te_l, Te_r, midpoint in 3D through the
// sensor model) and fillet (p0) within 0.05 px at every pose.
TEST(FeaturesExact, VGrooveAndFilletWithinFiveHundredthsOfAPixel) {
  for (const Joint joint : {Joint::v_groove, Joint::fillet}) {
    std::mt19937 rng(11 + static_cast<unsigned>(joint));
    FeatureExtractor fx = make_extractor(joint);
    Stats st;
    for (int c = 0; c < 200; ++c) {
      const sim::Workpiece wp = workpiece(joint, rng);
      CenterLine line;
      const Truth t = exact_line(wp, random_pose(rng), line);
      ASSERT_TRUE(t.ok);
      JointFeatures out;
      if (!fx.extract(line, out)) {
        ++st.invalid;
        continue;
      }
      st.err.push_back((out.seam_px - t.seam).norm());
    }
    std::printf("[exact] %-8s valid %zu/200 median %.4f max %.4f px\n", name(joint), st.err.size(),
                st.quantile(0.5), st.max());
    EXPECT_EQ(st.invalid, 0) << name(joint);
    EXPECT_LE(st.max(), 0.05) << name(joint);
  }
}

// Lap and butt: exact where the edges are corners (lap: the edge face is seen); where an edge
// is an occluding one the centre line only says between which two columns it lies (and the
// column next to it may be missing), so the error is bounded by that.
TEST(FeaturesExact, LapAndButtExactAtCornersBoundedByColumnsElsewhere) {
  for (const Joint joint : {Joint::lap, Joint::butt}) {
    std::mt19937 rng(21 + static_cast<unsigned>(joint));
    FeatureExtractor fx = make_extractor(joint);
    // Nominal: the camera above the seam, only the height changes.
    for (int c = 0; c < 20; ++c) {
      const sim::Workpiece wp = workpiece(joint, rng);
      Pose pose;
      pose.dz = -5 + 0.5 * c;
      CenterLine line;
      const Truth t = exact_line(wp, pose, line);
      JointFeatures out;
      ASSERT_TRUE(fx.extract(line, out)) << name(joint) << " " << out.reason;
      // butt: both edges occlude symmetrically about the optical axis, their quantisation
      // cancels; lap: the sheet's edge is seen edge-on (an occluding edge): +-0.5 column.
      EXPECT_LE((out.seam_px - t.seam).norm(), joint == Joint::butt ? 0.05 : 0.55)
          << name(joint) << " dz " << pose.dz;
    }
    Stats all, face;
    for (int c = 0; c < 200; ++c) {
      const sim::Workpiece wp = workpiece(joint, rng);
      CenterLine line;
      const Truth t = exact_line(wp, random_pose(rng), line);
      JointFeatures out;
      if (!fx.extract(line, out)) {
        ++all.invalid;
        continue;
      }
      const double e = (out.seam_px - t.seam).norm();
      all.err.push_back(e);
      if (out.lines.contains("face")) face.err.push_back(e);
    }
    std::printf("[exact] %-8s valid %zu/200 median %.4f p99 %.4f max %.4f px; face seen %zu: max %.4f\n",
                name(joint), all.err.size(), all.quantile(0.5), all.quantile(0.99), all.max(),
                face.err.size(), face.err.empty() ? 0.0 : face.max());
    EXPECT_LE(all.invalid, 2) << name(joint);
    EXPECT_LE(all.quantile(0.5), 0.3) << name(joint);
    EXPECT_LE(all.max(), 1.8) << name(joint);
    if (joint == Joint::lap) {
      EXPECT_GE(face.err.size(), 20u);
      EXPECT_LE(face.max(), 0.05);
    }
  }
}

// Gaussian noise of 0.2 px on v, >= 250 random poses per joint.
TEST(FeaturesNoise, MedianAndP99WithSensorModel) {
  for (const Joint joint : kJoints) {
    std::mt19937 rng(31 + static_cast<unsigned>(joint));
    FeatureExtractor fx = make_extractor(joint);
    Stats st;
    for (int c = 0; c < 250; ++c) {
      const sim::Workpiece wp = workpiece(joint, rng);
      CenterLine line;
      const Truth t = exact_line(wp, random_pose(rng), line);
      add_noise(line, 0.2, rng);
      JointFeatures out;
      if (!fx.extract(line, out)) {
        ++st.invalid;
        continue;
      }
      EXPECT_GT(out.confidence, 0.3) << name(joint);
      st.err.push_back((out.seam_px - t.seam).norm());
    }
    std::printf("[noise 0.2] %-8s valid %zu/250 median %.3f p99 %.3f max %.3f px\n", name(joint),
                st.err.size(), st.quantile(0.5), st.quantile(0.99), st.max());
    EXPECT_LE(st.invalid, 3) << name(joint);
    EXPECT_LE(st.quantile(0.5), 0.3) << name(joint);
    // lap, butt: an occluding edge's column is only known to about +-1 column (see the
    // doc), the p99 bound is 1.2 px there.
    const bool edge = joint == Joint::lap || joint == Joint::butt;
    EXPECT_LE(st.quantile(0.99), edge ? 1.2 : 1.0) << name(joint);
  }
}

// Without the sensor model: image midpoints and depth_aspect. Fine for fillet and butt;
// v_groove loses the perspective correction of Te_c; lap's hidden root is far less exact.
TEST(FeaturesNoise, ImageOnlyWithoutSensorModel) {
  for (const Joint joint : kJoints) {
    std::mt19937 rng(41 + static_cast<unsigned>(joint));
    FeatureExtractor fx = make_extractor(joint, false);
    Stats st;
    for (int c = 0; c < 250; ++c) {
      const sim::Workpiece wp = workpiece(joint, rng);
      CenterLine line;
      const Truth t = exact_line(wp, random_pose(rng), line);
      add_noise(line, 0.2, rng);
      JointFeatures out;
      if (!fx.extract(line, out)) {
        ++st.invalid;
        continue;
      }
      st.err.push_back((out.seam_px - t.seam).norm());
    }
    std::printf("[noise 0.2, no sensor] %-8s valid %zu/250 median %.3f p99 %.3f max %.3f px\n",
                name(joint), st.err.size(), st.quantile(0.5), st.quantile(0.99), st.max());
    const bool lap = joint == Joint::lap;
    EXPECT_LE(st.invalid, lap ? 40 : 10) << name(joint);
    EXPECT_LE(st.quantile(0.5), lap ? 0.8 : 0.3) << name(joint);
    EXPECT_LE(st.quantile(0.99), lap ? 4.0 : 1.2) << name(joint);
  }
}

// ---------------------------------------------------------------------------------------
// Robustness: never confidently wrong.

namespace {

// Adds 1..4 kinds of faults: holes (missing column ranges), jumping points (single columns
// off by 15..25 px), a ghost line (a run near the seam replaced by a line that starts on the
// stripe or offset from it and runs off at another slope), short spurious runs (3..15
// columns shifted by 5..60 px). 40 % of them are put near the seam.
int add_faults(CenterLine& line, const Truth& t, std::mt19937& rng) {
  std::uniform_real_distribution<double> U01(0, 1);
  auto rnd = [&](int a, int b) { return a + static_cast<int>(U01(rng) * (b - a + 1)); };
  const int u0 = line.u_min, u1 = line.u_max;
  const int sc = static_cast<int>(t.seam.x());
  int mask = 0;
  while (mask == 0) {
    for (int f = 0; f < 4; ++f) {
      if (U01(rng) < 0.4) mask |= 1 << f;
    }
  }
  const std::vector<float> clean = line.v;
  auto truev = [&](int u) { return static_cast<double>(clean[at(std::clamp(u, u0, u1))]); };
  auto inside = [&](int u) { return u >= 0 && u < line.width; };
  if (mask & 1) {
    for (int h = rnd(1, 2); h > 0; --h) {
      const int len = rnd(5, 60);
      int a = rnd(u0, u1 - len);
      if (U01(rng) < 0.4) a = sc + rnd(-40, 40) - len / 2;
      for (int u = a; u < a + len; ++u) {
        if (inside(u)) line.state[at(u)] = ColumnState::none;
      }
    }
  }
  if (mask & 2) {
    for (int k = rnd(1, 6); k > 0; --k) {
      int u = rnd(u0, u1);
      if (U01(rng) < 0.4) u = sc + rnd(-60, 60);
      if (inside(u) && line.ok(u)) {
        line.v[at(u)] += static_cast<float>((U01(rng) < 0.5 ? -1 : 1) * (15 + 10 * U01(rng)));
      }
    }
  }
  if (mask & 4) {
    const int len = rnd(10, 40);
    const int a = sc + rnd(-70, 30);
    const double g = (U01(rng) < 0.5 ? -1 : 1) * (0.2 + 0.8 * U01(rng));
    const double off = U01(rng) < 0.5 ? 0.0 : (U01(rng) < 0.5 ? -1 : 1) * (4 + 12 * U01(rng));
    const double base = truev(a);
    for (int u = a; u < a + len; ++u) {
      if (inside(u) && line.ok(u)) line.v[at(u)] = static_cast<float>(base + off + g * (u - a));
    }
  }
  if (mask & 8) {
    for (int k = rnd(1, 3); k > 0; --k) {
      const int len = rnd(3, 15);
      int a = rnd(u0, u1 - len);
      if (U01(rng) < 0.4) a = sc + rnd(-60, 60);
      const double off = (U01(rng) < 0.5 ? -1 : 1) * (5 + 55 * U01(rng));
      for (int u = a; u < a + len; ++u) {
        if (inside(u) && line.ok(u)) line.v[at(u)] = static_cast<float>(truev(u) + off);
      }
    }
  }
  recount(line);
  return mask;
}

}  // namespace

TEST(FeaturesFaults, NeverOffByMoreThanThreePixelsWhileValid) {
  // Lower bounds of the valid share (every case has faults, 40 % of them at the joint; butt
  // refuses whenever another disturbance could hide the gap or fake one).
  const double min_valid[] = {0.45, 0.6, 0.3, 0.04};
  for (const Joint joint : kJoints) {
    std::mt19937 rng(51 + static_cast<unsigned>(joint));
    FeatureExtractor fx = make_extractor(joint);
    const int cases = 500;
    int valid = 0, wrong = 0;
    Stats st;
    for (int c = 0; c < cases; ++c) {
      const sim::Workpiece wp = workpiece(joint, rng);
      CenterLine line;
      const Truth t = exact_line(wp, random_pose(rng), line);
      add_noise(line, 0.2, rng);
      const int mask = add_faults(line, t, rng);
      JointFeatures out;
      if (!fx.extract(line, out)) {
        EXPECT_NE(std::string(out.reason), "") << name(joint);
        continue;
      }
      ++valid;
      const double e = (out.seam_px - t.seam).norm();
      st.err.push_back(e);
      if (e > 3.0) {
        ++wrong;
        ADD_FAILURE() << name(joint) << " case " << c << " faults " << mask << ": off by " << e
                      << " px, confidence " << out.confidence;
      }
    }
    std::printf("[faults] %-8s valid %d/%d, off by > 3 px: %d, median %.3f p99 %.3f max %.3f px\n",
                name(joint), valid, cases, wrong, st.quantile(0.5), st.quantile(0.99), st.max());
    EXPECT_EQ(wrong, 0);
    EXPECT_GE(valid, static_cast<int>(min_valid[static_cast<int>(joint)] * cases)) << name(joint);
  }
}

// With the expected gap width known, a butt gap that shows as a hole is accepted, and other
// disturbances narrower than that no longer make it ambiguous.
TEST(FeaturesFaults, ButtWithExpectedGapWidth) {
  std::mt19937 rng(61);
  int valid = 0, wrong = 0, hole_gaps = 0;
  for (int c = 0; c < 300; ++c) {
    const sim::Workpiece wp = workpiece(Joint::butt, rng);
    FeatureParams p;
    p.butt_gap_px = static_cast<float>(10 * wp.joint().root_gap_mm);  // ~10 px per mm
    FeatureExtractor fx = make_extractor(Joint::butt, true, p);
    CenterLine line;
    const Truth t = exact_line(wp, random_pose(rng), line);
    add_noise(line, 0.2, rng);
    if (c % 3 == 0) {
      // The gap as a hole: no points between the plate edges.
      const Vec2 el = t.seam;
      for (int u = static_cast<int>(el.x()) - 30; u <= static_cast<int>(el.x()) + 30; ++u) {
        if (line.ok(u) && std::abs(line.v[at(u)] - static_cast<float>(el.y())) > 2.5f) {
          line.state[at(u)] = ColumnState::none;
        }
      }
      recount(line);
    } else {
      add_faults(line, t, rng);
    }
    JointFeatures out;
    if (!fx.extract(line, out)) continue;
    ++valid;
    if (c % 3 == 0) ++hole_gaps;
    if ((out.seam_px - t.seam).norm() > 3.0) ++wrong;
  }
  std::printf("[faults, butt, expected gap] valid %d/300 (gap as a hole: %d), off by > 3 px: %d\n",
              valid, hole_gaps, wrong);
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(hole_gaps, 60);
  EXPECT_GE(valid, 100);
}

// ---------------------------------------------------------------------------------------
// Wrong shapes.

namespace {

void flat_line(CenterLine& line, int u0, int u1, double v0, double slope) {
  blank_line(line, kWidth);
  for (int u = u0; u <= u1; ++u) {
    line.v[at(u)] = static_cast<float>(v0 + slope * (u - u0));
    line.state[at(u)] = ColumnState::ok;
  }
  recount(line);
}

}  // namespace

TEST(FeaturesShape, FlatLineIsNoJoint) {
  CenterLine line;
  flat_line(line, 300, 1200, 500, 0.03);
  for (const Joint joint : kJoints) {
    FeatureExtractor fx = make_extractor(joint);
    JointFeatures out;
    EXPECT_FALSE(fx.extract(line, out)) << name(joint);
    EXPECT_FALSE(out.valid);
    EXPECT_NE(std::string(out.reason), "") << name(joint);
    EXPECT_EQ(out.points.size(), 0);
    EXPECT_EQ(out.confidence, 0.0);
  }
  FeatureExtractor vg = make_extractor(Joint::v_groove), fi = make_extractor(Joint::fillet);
  JointFeatures out;
  vg.extract(line, out);
  EXPECT_STREQ(out.reason, "no groove found");
  fi.extract(line, out);
  EXPECT_STREQ(out.reason, "lines nearly parallel");
}

TEST(FeaturesShape, TenPointsAreTooFew) {
  CenterLine line;
  flat_line(line, 700, 709, 500, 0.5);
  for (const Joint joint : kJoints) {
    FeatureExtractor fx = make_extractor(joint);
    JointFeatures out;
    EXPECT_FALSE(fx.extract(line, out)) << name(joint);
    EXPECT_STREQ(out.reason, "too few points") << name(joint);
  }
  blank_line(line, kWidth);
  FeatureExtractor fx = make_extractor(Joint::fillet);
  JointFeatures out;
  EXPECT_FALSE(fx.extract(line, out));
  EXPECT_STREQ(out.reason, "too few points");
}

TEST(FeaturesShape, LineWiderThanTheExtractorIsRefused) {
  FeatureExtractor fx(Joint::fillet, 800);
  CenterLine line;
  flat_line(line, 0, 1000, 500, 0);
  JointFeatures out;
  EXPECT_FALSE(fx.extract(line, out));
  EXPECT_STREQ(out.reason, "line wider than the extractor");
}

// Each joint's line given to every other extractor: not valid, with a reason. One reading is
// allowed: a lap of a thin sheet given to butt is a hi-lo step (butt_max_hilo_px) between two
// level plates, which is what the butt template takes it for; its answer must then be at the
// step: within half the largest hi-lo step + 2 px of the lap's root (the butt's seam is the
// step's middle, the lap's root its foot).
TEST(FeaturesShape, OtherJointsAreRefused) {
  for (const Joint truth : kJoints) {
    std::mt19937 rng(71 + static_cast<unsigned>(truth));
    int accepted[4] = {0, 0, 0, 0};
    for (int c = 0; c < 60; ++c) {
      const sim::Workpiece wp = workpiece(truth, rng);
      CenterLine line;
      const Truth t = exact_line(wp, random_pose(rng), line);
      add_noise(line, 0.2, rng);
      for (const Joint as : kJoints) {
        FeatureExtractor fx = make_extractor(as);
        JointFeatures out;
        if (fx.extract(line, out)) {
          if (truth == Joint::lap && as == Joint::butt) {
            EXPECT_LT((out.seam_px - t.seam).norm(), 0.5 * static_cast<double>(FeatureParams{}.butt_max_hilo_px) + 2.0)
                << "a thin lap read as a hi-lo butt, off its step";
            continue;
          }
          ++accepted[static_cast<int>(as)];
        } else {
          EXPECT_NE(std::string(out.reason), "");
        }
      }
    }
    for (const Joint as : kJoints) {
      if (as == truth) {
        EXPECT_GE(accepted[static_cast<int>(as)], 58) << name(truth);
      } else {
        EXPECT_EQ(accepted[static_cast<int>(as)], 0) << name(truth) << " taken for " << name(as);
      }
    }
  }
  // The brief's example: a v_groove line given to lap.
  std::mt19937 rng(3);
  CenterLine line;
  exact_line(workpiece(Joint::v_groove, rng), Pose{}, line);
  FeatureExtractor fx = make_extractor(Joint::lap);
  JointFeatures out;
  EXPECT_FALSE(fx.extract(line, out));
  EXPECT_STREQ(out.reason, "no step found");
}

// ---------------------------------------------------------------------------------------
// Segments (start / end of the seam).

TEST(FeaturesSegments, OneHoleGivesTwoSegmentsThatAddUp) {
  std::mt19937 rng(81);
  const sim::Workpiece wp = workpiece(Joint::fillet, rng);
  CenterLine line;
  exact_line(wp, Pose{}, line);
  FeatureExtractor fx = make_extractor(Joint::fillet);
  JointFeatures whole, holed;
  ASSERT_TRUE(fx.extract(line, whole));
  EXPECT_EQ(whole.segment_count, 1);
  EXPECT_NEAR(whole.segment_length_px[0], whole.total_length_px, 1e-3);
  // The projected length of the stripe, column by column.
  double expect = 0;
  for (int u = line.u_min + 1; u <= line.u_max; ++u) {
    expect += std::hypot(1.0, static_cast<double>(line.v[at(u)] - line.v[at(u - 1)]));
  }
  EXPECT_NEAR(whole.total_length_px, expect, 1e-2);
  // A hole of 40 columns in the left plate.
  const int h0 = line.u_min + 100, h1 = h0 + 40;
  double removed = 0;
  for (int u = h0; u <= h1; ++u) {
    removed += std::hypot(1.0, static_cast<double>(line.v[at(u)] - line.v[at(u - 1)]));
  }
  for (int u = h0; u < h1; ++u) line.state[at(u)] = ColumnState::none;
  recount(line);
  ASSERT_TRUE(fx.extract(line, holed)) << holed.reason;
  ASSERT_EQ(holed.segment_count, 2);
  EXPECT_NEAR(holed.segment_length_px[0] + holed.segment_length_px[1], holed.total_length_px, 1e-3);
  EXPECT_NEAR(holed.total_length_px, static_cast<double>(whole.total_length_px) - removed, 1e-2);
  EXPECT_NEAR(holed.segment_length_px[0], 99 * std::hypot(1.0, static_cast<double>(line.v[at(line.u_min + 1)] - line.v[at(line.u_min)])), 0.5);
  // A removed jumping point is not a hole: still one segment.
  exact_line(wp, Pose{}, line);
  line.v[at(line.u_min + 200)] += 20;
  JointFeatures spiked;
  ASSERT_TRUE(fx.extract(line, spiked));
  EXPECT_EQ(spiked.segment_count, 1);
}

// MULTI Fig. 5 / 11: as the laser plane runs off the plates' end (obliquely, 10 deg yaw),
// the stripe gets shorter until it is gone.
TEST(FeaturesSegments, StripeShortensWhereItRunsOffThePlate) {
  std::mt19937 rng(82);
  const sim::Workpiece wp = workpiece(Joint::fillet, rng);
  FeatureExtractor fx = make_extractor(Joint::fillet);
  double last = 1e9;
  double mid = 0;
  for (const double s : {100.0, 190.0, 196.0, 198.0, 200.0, 202.0, 204.0}) {
    Pose pose;
    pose.s = s;
    pose.rpy = Vec3(0, 0, 10 * kDeg);
    CenterLine line;
    exact_line(wp, pose, line);
    JointFeatures out;
    fx.extract(line, out);
    if (s == 100.0) mid = out.total_length_px;
    EXPECT_LE(out.total_length_px, last + 1e-3) << "s " << s;
    last = out.total_length_px;
  }
  EXPECT_GT(mid, 500);
  EXPECT_LT(last, 0.3 * mid);
}

// ---------------------------------------------------------------------------------------
// No allocation, conventions.

TEST(FeaturesAlloc, ExtractKeepsItsBuffers) {
  std::mt19937 rng(91);
  for (const Joint joint : kJoints) {
    FeatureExtractor fx = make_extractor(joint);
    const std::size_t fp = fx.scratch_fingerprint();
    JointFeatures out;
    for (int c = 0; c < 30; ++c) {
      CenterLine line;
      const Truth t = exact_line(workpiece(joint, rng), random_pose(rng), line);
      add_noise(line, 0.3, rng);
      if (c % 2 == 1) add_faults(line, t, rng);
      const CenterLine copy = line;
      const float* vdata = line.v.data();
      fx.extract(line, out);
      EXPECT_EQ(fx.scratch_fingerprint(), fp) << name(joint);
      EXPECT_EQ(line.v.data(), vdata);
      EXPECT_EQ(line.v, copy.v);  // the input is not touched
    }
    CenterLine wide;
    flat_line(wide, 0, kWidth - 1, 400, 0.01);
    fx.extract(wide, out);
    EXPECT_EQ(fx.scratch_fingerprint(), fp);
  }
}

// Te_l / p1 are on the image left (smaller u), Te_r / p2 on the right; the simulator's _l
// (the -B side) images on the right.
TEST(FeaturesConventions, LeftIsSmallerU) {
  std::mt19937 rng(101);
  CenterLine line;
  const Truth t = exact_line(workpiece(Joint::v_groove, rng), Pose{}, line);
  FeatureExtractor fx = make_extractor(Joint::v_groove);
  JointFeatures out;
  ASSERT_TRUE(fx.extract(line, out));
  const Vec2 tl = pt(out, "Te_l"), tr = pt(out, "Te_r"), tb = pt(out, "Te_b");
  EXPECT_LT(tl.x(), tb.x());
  EXPECT_LT(tb.x(), tr.x());
  EXPECT_GT(tb.y(), tl.y());  // deeper = larger v
  EXPECT_NEAR((tl - pt(t, "Te_r")).norm(), 0, 0.01);  // sim's _r is image left
  EXPECT_NEAR((tr - pt(t, "Te_l")).norm(), 0, 0.01);
  EXPECT_NEAR((out.seam_px - pt(t, "Te_c")).norm(), 0, 0.01);
  EXPECT_LT(ln(out, "f1").u1, ln(out, "f4").u0);

  const Truth tf = exact_line(workpiece(Joint::fillet, rng), Pose{}, line);
  FeatureExtractor ff = make_extractor(Joint::fillet);
  ASSERT_TRUE(ff.extract(line, out));
  EXPECT_LT(pt(out, "p1").x(), pt(out, "p0").x());
  EXPECT_GT(pt(out, "p2").x(), pt(out, "p0").x());
  EXPECT_NEAR((pt(out, "p1") - pt(out, "p0")).norm(), 50, 1e-6);
  // p1 / p2 lie on the stripe (the sim's are 5 mm away in 3D, a different distance).
  const Vec2 p1 = pt(out, "p1");
  EXPECT_NEAR(p1.y(), line.v[at(static_cast<int>(std::lround(p1.x())))], 0.6);
  EXPECT_LT((pt(out, "p0") - tf.seam).norm(), 0.05);

  const Truth tlap = exact_line(workpiece(Joint::lap, rng), Pose{}, line);
  FeatureExtractor fl = make_extractor(Joint::lap);
  ASSERT_TRUE(fl.extract(line, out));
  EXPECT_LT(ln(out, "upper").point.y(), ln(out, "lower").point.y());  // the top sheet is nearer the camera: smaller v
  EXPECT_LT(pt(out, "p1").y(), pt(out, "p2").y());
  // The upper sheet is the sim's _l side (-B): the image right.
  EXPECT_GT(pt(out, "p1").x(), pt(out, "p0").x());
  EXPECT_LT((out.seam_px - tlap.seam).norm(), 0.55);  // edge-on: quantised to a column
}

// ---------------------------------------------------------------------------------------
// Real images (data/real-stripes): a per-column barycentre of our own.

namespace {

// The core of the brightest response per column (blurred, pixels >= 80 % of the peak).
bool barycentre(const std::string& file, CenterLine& line) {
  const cv::Mat raw = cv::imread(file, cv::IMREAD_GRAYSCALE);
  if (raw.empty()) return false;
  cv::Mat img;
  cv::GaussianBlur(raw, img, cv::Size(7, 7), 2.0);
  blank_line(line, img.cols);
  for (int u = 0; u < img.cols; ++u) {
    int best = -1, peak = 0;
    for (int v = 0; v < img.rows; ++v) {
      const int g = img.at<unsigned char>(v, u);
      if (g > peak) {
        peak = g;
        best = v;
      }
    }
    if (peak < 40) continue;
    const int thr = (peak * 4) / 5;
    int a = best, b = best;
    while (a > 0 && img.at<unsigned char>(a - 1, u) >= thr) --a;
    while (b + 1 < img.rows && img.at<unsigned char>(b + 1, u) >= thr) ++b;
    if (b - a + 1 > 30) continue;
    double sw = 0, swv = 0;
    for (int v = a; v <= b; ++v) {
      const double g = img.at<unsigned char>(v, u) - 0.5 * thr;
      sw += g;
      swv += g * v;
    }
    line.v[at(u)] = static_cast<float>(swv / sw);
    line.peak[at(u)] = static_cast<float>(peak);
    line.stripe_width[at(u)] = static_cast<float>(b - a + 1);
    line.state[at(u)] = ColumnState::ok;
  }
  recount(line);
  return true;
}

// The real images are missing: a failure in CI (CI=true), a loud skip elsewhere.
void missing_real_data() {
  if (!test::have_real_stripes("the features on the real images")) GTEST_SKIP() << "the real images are missing";
  FAIL() << "the real images are there but could not be read";
}

std::string real(const char* f) { return test::real_stripes_dir() + "/" + f; }

}  // namespace

TEST(FeaturesRealImages, EveryImageGivesAnAnswerOrAReason) {
  const char* files[] = {"test100.png", "test101.png", "test102.png", "test102_1.png",
                         "test103.png", "test104.png", "test105.png", "test105_2.png",
                         "test105_3.png", "test105_4.png", "test105_5.png", "test107.png",
                         "test108.png"};
  int read = 0;
  for (const char* f : files) {
    CenterLine line;
    if (!barycentre(real(f), line)) continue;
    ++read;
    for (const Joint joint : kJoints) {
      FeatureExtractor fx(joint, line.width);
      JointFeatures out;
      const bool ok = fx.extract(line, out);
      EXPECT_EQ(ok, out.valid);
      if (!ok) {
        EXPECT_NE(std::string(out.reason), "") << f;
      } else {
        EXPECT_GE(out.seam_px.x(), line.u_min - 50.0) << f;
        EXPECT_LE(out.seam_px.x(), line.u_max + 50.0) << f;
        EXPECT_GT(out.confidence, 0.0) << f;
      }
      EXPECT_GT(out.total_length_px, 500.f) << f;
    }
  }
  if (read == 0) missing_real_data();
}

// test107: an inside corner, with a fainter reflected line leaving the corner. The corner is
// where the two bright lines meet, at about (627, 702) (read off the image).
TEST(FeaturesRealImages, InsideCornerOfTest107) {
  CenterLine line;
  if (!barycentre(real("test107.png"), line)) return missing_real_data();
  FeatureExtractor fx(Joint::fillet, line.width);
  JointFeatures out;
  ASSERT_TRUE(fx.extract(line, out)) << out.reason;
  EXPECT_NEAR(out.seam_px.x(), 627, 4);
  EXPECT_NEAR(out.seam_px.y(), 702, 3);
  // The same image is no v_groove, lap or butt.
  for (const Joint joint : {Joint::v_groove, Joint::lap, Joint::butt}) {
    FeatureExtractor other(joint, line.width);
    EXPECT_FALSE(other.extract(line, out)) << name(joint);
  }
}
