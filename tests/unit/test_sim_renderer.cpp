// Simulator rendering: the laser-stripe image, its effects and its ground truth.
#include "seamtrack/sim/renderer.hpp"
#include "seamtrack/sim/workpiece.hpp"
#include "sim_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <set>
#include <vector>

using namespace seamtrack;
using namespace seamtrack::sim;
using config::JointType;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// The sensor of config/sim-cell.yaml (see test_sim_geometry.cpp); `large` is a 2592x2048
// camera with the same field of view.
struct RefSensor {
  CameraModel camera;
  LaserPlane plane_camera;
  Transform tool_T_camera;
  int width = 1536, height = 1024;
};

RefSensor reference_sensor(bool large = false) {
  Distortion d;
  d.model = DistortionModel::brown;
  d.k1 = -0.05;
  d.k2 = 0.02;
  RefSensor s;
  if (large) {
    s.width = 2592;
    s.height = 2048;
    s.camera = CameraModel(Intrinsics{4050, 4050, 1296, 1024}, d);
  } else {
    s.camera = CameraModel(Intrinsics{2400, 2400, 768, 512}, d);
  }
  s.tool_T_camera = transform_from_xyzrpy({-13.3927, 0, -135.946, 25 * kDeg, 0, 90 * kDeg});
  const Transform cam_T_tool = s.tool_T_camera.inverse();
  s.plane_camera.normal = cam_T_tool.linear() * Vec3::UnitX();
  s.plane_camera.d_mm = -50.0 + Vec3::UnitX().dot(s.tool_T_camera.translation());
  return s;
}

JointSpec joint(JointType t) { return test::reference_joint(t); }

// A gently curved seam, or a straight one (then the seam point is on the optical axis).
Workpiece make_workpiece(JointType t, bool curved = true) {
  const std::vector<Vec3> bent{Vec3(100, -50, 20), Vec3(250, -40, 22), Vec3(400, -10, 21)};
  const std::vector<Vec3> straight{Vec3(100, -50, 20), Vec3(400, 10, 20)};
  return Workpiece(SeamCurve(curved ? bent : straight), joint(t));
}

struct Scene {
  Transform base_T_tool;
  Transform base_T_camera;
  Stripe stripe;
};

Scene scene(const Workpiece& wp, const RefSensor& sensor, double tool_s,
            const Vec3& tool_offset_section = Vec3::Zero()) {
  Scene sc;
  sc.base_T_tool = wp.tool_pose_on_seam(tool_s);
  const SectionFrame f = wp.frame(tool_s);
  sc.base_T_tool.translation() += tool_offset_section.y() * f.b + tool_offset_section.z() * f.n;
  sc.base_T_camera = sc.base_T_tool * sensor.tool_T_camera;
  wp.intersect(plane_in_base(sensor.plane_camera, sc.base_T_camera), tool_s + 50, sc.stripe);
  return sc;
}

// The projected true stripe per image column: v where it crosses the column, for columns it
// crosses once, away from the profile's corners and ends, where it is not steep.
std::vector<double> reference_columns(const Stripe& st, const CameraModel& cam,
                                      const Transform& base_T_camera, int width) {
  const Transform c_T_b = base_T_camera.inverse();
  std::vector<int> crossings(static_cast<std::size_t>(width), 0);
  std::vector<double> v(static_cast<std::size_t>(width), std::nan(""));
  std::vector<bool> excluded(static_cast<std::size_t>(width), false);
  auto exclude_near = [&](double u, double r) {
    for (int x = std::max(0, static_cast<int>(u - r)); x < std::min(width, static_cast<int>(u + r) + 1); ++x) {
      excluded[static_cast<std::size_t>(x)] = true;
    }
  };
  const auto pts = st.span();
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const bool end = i + 1 == pts.size() || pts[i + 1].run_start;
    if (pts[i].vertex || pts[i].run_start || end) {
      if (const auto uv = cam.project(c_T_b * pts[i].p_base)) exclude_near(uv->x(), 14);
    }
    if (end) continue;
    const int m = 4000;
    std::optional<Vec2> prev;
    for (int j = 0; j <= m; ++j) {
      const Vec3 p = pts[i].p_base + (pts[i + 1].p_base - pts[i].p_base) * (j / double(m));
      const auto uv = cam.project(c_T_b * p);
      if (!uv) continue;
      if (prev) {
        const double u0 = prev->x(), u1 = uv->x();
        for (int x = static_cast<int>(std::ceil(std::min(u0, u1))); x <= std::floor(std::max(u0, u1)); ++x) {
          if (x < 0 || x >= width || u0 == u1) continue;
          if (std::abs(uv->y() - prev->y()) > 1.2 * std::abs(u1 - u0)) excluded[static_cast<std::size_t>(x)] = true;
          const double t = (x - u0) / (u1 - u0);
          ++crossings[static_cast<std::size_t>(x)];
          v[static_cast<std::size_t>(x)] = prev->y() + t * (uv->y() - prev->y());
        }
      }
      prev = uv;
    }
  }
  for (int x = 0; x < width; ++x) {
    const auto xs = static_cast<std::size_t>(x);
    if (crossings[xs] != 1 || excluded[xs]) v[xs] = std::nan("");
  }
  return v;
}

// Gray barycentre of column u in [vc - 12, vc + 12] above a small threshold.
double column_barycentre(const hal::Image8& img, int u, double vc, double* peak = nullptr) {
  double sw = 0, swv = 0, mx = 0;
  const int v0 = std::max(0, static_cast<int>(std::lround(vc)) - 12);
  const int v1 = std::min(img.height - 1, static_cast<int>(std::lround(vc)) + 12);
  for (int y = v0; y <= v1; ++y) {
    const double g = img.at(u, y);
    mx = std::max(mx, g);
    const double w = std::max(0.0, g - 8.0);
    sw += w;
    swv += w * y;
  }
  if (peak) *peak = mx;
  return sw > 0 ? swv / sw : std::nan("");
}

ImagingParams clean_params() {
  ImagingParams p;
  p.seed = 7;
  p.pixel_noise = 1.0;
  return p;
}

int max_in_3x3(const hal::Image8& img, const Vec2& uv) {
  int mx = 0;
  const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
  for (int y = v - 1; y <= v + 1; ++y) {
    for (int x = u - 1; x <= u + 1; ++x) {
      if (x >= 0 && y >= 0 && x < img.width && y < img.height) mx = std::max(mx, int(img.at(x, y)));
    }
  }
  return mx;
}

}  // namespace

TEST(SimRenderer, CleanFramePeakLiesOnTheTrueProfile) {
  for (bool large : {false, true}) {
    const RefSensor sensor = reference_sensor(large);
    StripeRenderer r(sensor.camera, sensor.width, sensor.height, clean_params());
    hal::Image8 img(sensor.width, sensor.height);
    for (JointType t : config::all_joint_types) {
      const Workpiece wp = make_workpiece(t);
      const Scene sc = scene(wp, sensor, 120);
      ASSERT_TRUE(sc.stripe.ok());
      FrameTruth truth;
      r.render(sc.stripe, sc.base_T_camera, 3, img, truth);
      EXPECT_TRUE(truth.visible) << config::to_string(t);
      EXPECT_FALSE(truth.corrupt);
      const std::vector<double> ref = reference_columns(sc.stripe, sensor.camera, sc.base_T_camera, sensor.width);
      int checked = 0;
      double worst = 0;
      for (int u = 0; u < sensor.width; ++u) {
        const double vr = ref[static_cast<std::size_t>(u)];
        if (std::isnan(vr) || vr < 15 || vr > sensor.height - 15) continue;
        double peak = 0;
        const double vb = column_barycentre(img, u, vr, &peak);
        ASSERT_GT(peak, 200) << config::to_string(t) << " column " << u << " has no stripe";
        worst = std::max(worst, std::abs(vb - vr));
        EXPECT_LT(std::abs(vb - vr), 0.5) << config::to_string(t) << " column " << u;
        ++checked;
      }
      EXPECT_GT(checked, large ? 1400 : 800) << config::to_string(t);
      std::printf("  %s %dx%d: %d columns, worst barycentre error %.3f px\n", config::to_string(t),
                  sensor.width, sensor.height, checked, worst);
    }
  }
}

TEST(SimRenderer, TruthMatchesTheGeometry) {
  const RefSensor sensor = reference_sensor();
  const SensorModel model(sensor.camera, sensor.plane_camera, sensor.tool_T_camera);
  StripeRenderer r(sensor.camera, sensor.width, sensor.height, clean_params());
  hal::Image8 img(sensor.width, sensor.height);
  for (JointType t : config::all_joint_types) {
    const Workpiece wp = make_workpiece(t, false);
    const Scene sc = scene(wp, sensor, 90);
    FrameTruth truth;
    r.render(sc.stripe, sc.base_T_camera, 11, img, truth);
    ASSERT_TRUE(truth.visible);
    EXPECT_EQ(truth.frame_index, 11u);
    EXPECT_NEAR(truth.s_mm, sc.stripe.seam_s_mm, 1e-12);
    // The seam point is on the optical axis of this sensor: the principal point.
    EXPECT_LT((truth.seam_px - Vec2(768, 512)).norm(), 0.05) << config::to_string(t);
    // seam_px re-projects (through the laser plane) onto the 3D seam point.
    const Triangulated back = model.pixel_to_base(truth.seam_px, sc.base_T_tool);
    ASSERT_TRUE(back.ok());
    EXPECT_LT((back.p - truth.seam_base_mm).norm(), 1e-6);
    // Every feature likewise, and each one is drawn where it projects.
    EXPECT_EQ(truth.features_px.size(), sc.stripe.features.size());
    for (const auto& f : truth.features_px) {
      const Triangulated fb = model.pixel_to_base(f.value, sc.base_T_tool);
      ASSERT_TRUE(fb.ok());
      EXPECT_LT((fb.p - *truth.features_base_mm.find(f.name)).norm(), 1e-6) << f.name;
    }
    // Where the seam point is on the material (fillet, lap) the stripe passes through it.
    if (t == JointType::fillet || t == JointType::lap) {
      EXPECT_GT(max_in_3x3(img, truth.seam_px), 200) << config::to_string(t);
    }
    if (t == JointType::v_groove) {
      // Depth below the surface moves the stripe ~ +6.8 px/mm in v.
      const double dv = truth.features_px.find("Te_b")->y() - truth.seam_px.y();
      EXPECT_NEAR(dv / 10.0, 6.8, 0.5);
      EXPECT_GT(max_in_3x3(img, *truth.features_px.find("Te_l")), 200);
      EXPECT_GT(max_in_3x3(img, *truth.features_px.find("Te_b")), 200);
    }
  }
}

TEST(SimRenderer, SameSeedSameBytesDifferentSeedDifferent) {
  const RefSensor sensor = reference_sensor();
  ImagingParams p = clean_params();
  p.pixel_noise = 3;
  p.speckle = 0.3;
  p.spatter = 0.5;
  p.arc_glare = 0.3;
  p.reflections = 0.5;
  p.hole_probability = 0.5;
  p.jump_probability = 0.5;
  p.corrupt_frame_ratio = 0.2;
  const Workpiece wp = make_workpiece(JointType::v_groove);
  const Scene sc = scene(wp, sensor, 100);
  StripeRenderer a(sensor.camera, sensor.width, sensor.height, p);
  StripeRenderer b(sensor.camera, sensor.width, sensor.height, p);
  hal::Image8 ia(sensor.width, sensor.height), ib(sensor.width, sensor.height);
  FrameTruth ta, tb;
  // Render order does not matter: b renders other frames first.
  b.render(sc.stripe, sc.base_T_camera, 5, ib, tb);
  b.render(sc.stripe, sc.base_T_camera, 9, ib, tb);
  for (std::uint64_t f : {3u, 4u, 17u}) {
    a.render(sc.stripe, sc.base_T_camera, f, ia, ta);
    b.render(sc.stripe, sc.base_T_camera, f, ib, tb);
    EXPECT_EQ(std::memcmp(ia.data(), ib.data(), ia.size_bytes()), 0) << "frame " << f;
    EXPECT_EQ(ta.spatter_count, tb.spatter_count);
    EXPECT_EQ(ta.corrupt, tb.corrupt);
  }
  // Another frame index, or another seed: different bytes.
  std::vector<std::uint8_t> f17(ia.data(), ia.data() + ia.size_bytes());
  a.render(sc.stripe, sc.base_T_camera, 18, ia, ta);
  EXPECT_NE(std::memcmp(ia.data(), f17.data(), f17.size()), 0);
  p.seed = 8;
  b.set_params(p);
  b.render(sc.stripe, sc.base_T_camera, 17, ib, tb);
  EXPECT_NE(std::memcmp(ib.data(), f17.data(), f17.size()), 0);
  // Pixel noise alone follows the seed too.
  ImagingParams q = clean_params();
  q.seed = 1;
  a.set_params(q);
  a.render(sc.stripe, sc.base_T_camera, 17, ia, ta);
  q.seed = 2;
  b.set_params(q);
  b.render(sc.stripe, sc.base_T_camera, 17, ib, tb);
  EXPECT_NE(std::memcmp(ia.data(), ib.data(), ia.size_bytes()), 0);
  q.seed = 1;
  b.set_params(q);
  b.render(sc.stripe, sc.base_T_camera, 17, ib, tb);
  EXPECT_EQ(std::memcmp(ia.data(), ib.data(), ia.size_bytes()), 0);
}

TEST(SimRenderer, CorruptFramesAreFlagged) {
  const RefSensor sensor = reference_sensor();
  ImagingParams p = clean_params();
  p.corrupt_frame_ratio = 1.0;
  StripeRenderer r(sensor.camera, sensor.width, sensor.height, p);
  const Workpiece wp = make_workpiece(JointType::fillet, false);
  const Scene sc = scene(wp, sensor, 100);
  hal::Image8 img(sensor.width, sensor.height);
  std::set<CorruptKind> kinds;
  for (std::uint64_t f = 0; f < 30; ++f) {
    FrameTruth t;
    r.render(sc.stripe, sc.base_T_camera, f, img, t);
    ASSERT_TRUE(t.corrupt);
    ASSERT_NE(t.corrupt_kind, CorruptKind::none);
    kinds.insert(t.corrupt_kind);
    // The truth is still the geometry's.
    EXPECT_TRUE(t.visible);
    EXPECT_LT((t.seam_px - Vec2(768, 512)).norm(), 0.05);
    double mean = 0;
    for (std::size_t i = 0; i < img.size_bytes(); ++i) mean += img.data()[i];
    mean /= static_cast<double>(img.size_bytes());
    if (t.corrupt_kind == CorruptKind::white) {
      EXPECT_EQ(mean, 255.0);
    }
    if (t.corrupt_kind == CorruptKind::noise) {
      EXPECT_NEAR(mean, 127.5, 2.0);
    }
    if (t.corrupt_kind == CorruptKind::torn) {
      // Some rows are garbage: far brighter on average than a stripe frame.
      int bright_rows = 0;
      for (int y = 0; y < img.height; ++y) {
        double m = 0;
        for (int x = 0; x < img.width; ++x) m += img.at(x, y);
        bright_rows += (m / img.width > 60) ? 1 : 0;
      }
      EXPECT_GE(bright_rows, 4);
    }
  }
  EXPECT_EQ(kinds.size(), 3u);
  // Ratio 0: never corrupt.
  p.corrupt_frame_ratio = 0;
  r.set_params(p);
  for (std::uint64_t f = 0; f < 10; ++f) {
    FrameTruth t;
    r.render(sc.stripe, sc.base_T_camera, f, img, t);
    EXPECT_FALSE(t.corrupt);
  }
}

TEST(SimRenderer, SpatterAddsBlobsSomeBrighterThanTheStripe) {
  const RefSensor sensor = reference_sensor();
  ImagingParams p = clean_params();
  StripeRenderer r(sensor.camera, sensor.width, sensor.height, p);
  const Workpiece wp = make_workpiece(JointType::v_groove);
  const Scene sc = scene(wp, sensor, 100);
  hal::Image8 clean(sensor.width, sensor.height), dirty(sensor.width, sensor.height);
  FrameTruth tc, td;
  r.render(sc.stripe, sc.base_T_camera, 2, clean, tc);
  EXPECT_EQ(tc.spatter_count, 0);
  p.spatter = 1.0;
  r.set_params(p);
  r.render(sc.stripe, sc.base_T_camera, 2, dirty, td);
  EXPECT_GE(td.effects.spatter_blobs, 15);
  EXPECT_GE(td.effects.spatter_streaks, 3);
  EXPECT_EQ(td.spatter_count, td.effects.spatter_blobs + td.effects.spatter_streaks);
  const std::vector<double> ref = reference_columns(sc.stripe, sensor.camera, sc.base_T_camera, sensor.width);
  int brighter = 0, saturated_off_stripe = 0;
  for (int i = 0; i < td.spatter_count; ++i) {
    const SpatterMark& m = td.spatter[static_cast<std::size_t>(i)];
    if (m.peak_gray > p.peak_gray) ++brighter;
    const int u = static_cast<int>(std::lround(m.from_px.x()));
    const int v = static_cast<int>(std::lround(m.from_px.y()));
    if (m.streak || u < 0 || v < 0 || u >= clean.width || v >= clean.height) continue;
    // Blob centres light up where the clean frame is dark.
    if (clean.at(u, v) < 20 && m.peak_gray > 300) {
      EXPECT_GT(dirty.at(u, v), 150) << "blob at " << u << "," << v;
      if (dirty.at(u, v) == 255) ++saturated_off_stripe;
    }
  }
  EXPECT_GE(brighter, 3);
  EXPECT_GE(saturated_off_stripe, 1);
  // Spatter leaves the stripe itself in place: most clean stripe pixels are unchanged.
  int same = 0, total = 0;
  for (int u = 0; u < clean.width; ++u) {
    const double vr = ref[static_cast<std::size_t>(u)];
    if (std::isnan(vr)) continue;
    ++total;
    const int v = static_cast<int>(std::lround(vr));
    same += (clean.at(u, v) == dirty.at(u, v)) ? 1 : 0;
  }
  EXPECT_GT(same, total * 8 / 10);
}

TEST(SimRenderer, OcclusionHidesBackFacesAndShadowedParts) {
  // Butt joint with a 4 mm gap, camera moved 25 mm sideways: it looks over one plate into
  // the gap, so the near part of the backing (about 1.3 mm of it) is behind that plate's
  // edge, while the far part and the far gap wall are in view.
  const RefSensor sensor = reference_sensor();
  StripeRenderer r(sensor.camera, sensor.width, sensor.height, clean_params());
  hal::Image8 img(sensor.width, sensor.height);
  JointSpec j = joint(JointType::butt);
  j.root_gap_mm = 4;
  const std::vector<Vec3> pts{Vec3(100, -50, 20), Vec3(250, -40, 22), Vec3(400, -10, 21)};
  const Workpiece wp(SeamCurve(pts), j);
  for (double shift : {-25.0, 25.0}) {
    const Scene sc = scene(wp, sensor, 110, Vec3(0, shift, 0));
    ASSERT_TRUE(sc.stripe.ok());
    FrameTruth t;
    r.render(sc.stripe, sc.base_T_camera, 1, img, t);
    EXPECT_GT(t.stripe_samples_hidden, 0);
    auto px_of = [&](const Vec2& yz) {
      const auto s = wp.solve_on_plane(sc.stripe.plane_base, yz, sc.stripe.seam_s_mm);
      EXPECT_TRUE(s.has_value());
      return *sensor.camera.project(sc.base_T_camera.inverse() * wp.surface_point(*s, yz));
    };
    const double e = j.root_gap_mm / 2 - 0.15;
    const double sgn = shift < 0 ? 1.0 : -1.0;  // +1: the far side is +y
    EXPECT_GT(max_in_3x3(img, px_of(Vec2(sgn * e, -j.thickness_mm))), 200) << "shift " << shift;
    EXPECT_GT(max_in_3x3(img, px_of(Vec2(sgn * j.root_gap_mm / 2, -j.thickness_mm / 2))), 200)
        << "far wall, shift " << shift;
    EXPECT_LT(max_in_3x3(img, px_of(Vec2(-sgn * e, -j.thickness_mm))), 30)
        << "hidden backing, shift " << shift;
    EXPECT_LT(max_in_3x3(img, px_of(Vec2(-sgn * j.root_gap_mm / 2, -j.thickness_mm / 2))), 30)
        << "near wall seen from behind, shift " << shift;
  }
  // Lap joint: the edge face is seen from the lower plate's side only.
  const Workpiece lap = make_workpiece(JointType::lap);
  for (double shift : {-15.0, 15.0}) {
    const Scene sc = scene(lap, sensor, 110, Vec3(0, shift, 0));
    FrameTruth t;
    r.render(sc.stripe, sc.base_T_camera, 1, img, t);
    const double th = lap.joint().thickness_mm;
    const auto s = lap.solve_on_plane(sc.stripe.plane_base, Vec2(0, th / 2), sc.stripe.seam_s_mm);
    ASSERT_TRUE(s.has_value());
    const Vec2 mid = *sensor.camera.project(sc.base_T_camera.inverse() *
                                            lap.surface_point(*s, Vec2(0, th / 2)));
    if (shift > 0) {
      EXPECT_GT(max_in_3x3(img, mid), 200) << "edge face seen from the lower plate's side";
    } else {
      EXPECT_LT(max_in_3x3(img, mid), 50) << "edge face seen from behind";
    }
  }
}

TEST(SimRenderer, EffectsChangeTheImageAsDescribed) {
  const RefSensor sensor = reference_sensor();
  const Workpiece wp = make_workpiece(JointType::fillet);
  const Scene sc = scene(wp, sensor, 100);
  ImagingParams base = clean_params();
  base.pixel_noise = 0;
  StripeRenderer r(sensor.camera, sensor.width, sensor.height, base);
  hal::Image8 clean(sensor.width, sensor.height), img(sensor.width, sensor.height);
  FrameTruth tc, t;
  r.render(sc.stripe, sc.base_T_camera, 4, clean, tc);
  EXPECT_FALSE(tc.effects.pixel_noise || tc.effects.speckle || tc.effects.arc_glare ||
               tc.effects.reflections || tc.effects.holes || tc.effects.jump);
  auto count_bright = [](const hal::Image8& im) {
    int n = 0;
    for (std::size_t i = 0; i < im.size_bytes(); ++i) n += im.data()[i] > 128 ? 1 : 0;
    return n;
  };
  const int clean_bright = count_bright(clean);

  {  // Pixel noise: the background's standard deviation.
    ImagingParams p = base;
    p.pixel_noise = 4;
    p.background_gray = 40;
    r.set_params(p);
    r.render(sc.stripe, sc.base_T_camera, 4, img, t);
    EXPECT_TRUE(t.effects.pixel_noise);
    double s = 0, s2 = 0;
    int n = 0;
    for (int y = 0; y < 200; ++y) {
      for (int x = 0; x < 300; ++x) {
        s += img.at(x, y);
        s2 += double(img.at(x, y)) * img.at(x, y);
        ++n;
      }
    }
    const double mean = s / n, sd = std::sqrt(s2 / n - mean * mean);
    EXPECT_NEAR(mean, 40, 0.3);
    EXPECT_NEAR(sd, 4, 0.3);
  }
  {  // Holes: stretches of the stripe go dark.
    ImagingParams p = base;
    p.hole_probability = 1;
    p.hole_length_px = 80;
    r.set_params(p);
    r.render(sc.stripe, sc.base_T_camera, 4, img, t);
    ASSERT_GE(t.effects.holes, 1);
    EXPECT_LT(count_bright(img), clean_bright);
    const StripeStretch& h = t.holes[0];
    EXPECT_GT((h.to_px - h.from_px).norm(), 25);
    const Vec2 mid = 0.5 * (h.from_px + h.to_px);
    if (max_in_3x3(clean, mid) > 200) {
      EXPECT_LT(max_in_3x3(img, mid), 60);
    }
  }
  {  // Jumps: a stretch moves in v.
    ImagingParams p = base;
    p.jump_probability = 1;
    p.jump_px = 20;
    r.set_params(p);
    r.render(sc.stripe, sc.base_T_camera, 4, img, t);
    ASSERT_TRUE(t.effects.jump);
    EXPECT_GE(std::abs(t.jump_shift_px), 14);
    EXPECT_GT(max_in_3x3(img, t.jump.from_px), 200);
    EXPECT_LT(max_in_3x3(clean, t.jump.from_px), 60);
  }
  {  // Arc glare: the torch side (below the image for this sensor) lights up.
    ImagingParams p = base;
    p.arc_glare = 0.6;
    r.set_params(p);
    r.render(sc.stripe, sc.base_T_camera, 4, img, t, wp.tool_pose_on_seam(100).translation());
    EXPECT_TRUE(t.effects.arc_glare);
    EXPECT_GT(t.glare_center_px.y(), sensor.height);
    double top = 0, bottom = 0;
    for (int x = 0; x < img.width; ++x) {
      top += img.at(x, 5);
      bottom += img.at(x, img.height - 5);
    }
    EXPECT_GT(bottom / img.width, top / img.width + 50);
  }
  {  // Reflections: a fainter ghost line appears off the stripe.
    ImagingParams p = base;
    p.reflections = 1;
    r.set_params(p);
    r.render(sc.stripe, sc.base_T_camera, 4, img, t);
    EXPECT_TRUE(t.effects.reflections);
    int faint = 0;
    for (std::size_t i = 0; i < img.size_bytes(); ++i) {
      if (clean.data()[i] < 5 && img.data()[i] > 40 && img.data()[i] < 250) ++faint;
    }
    EXPECT_GT(faint, 500);
  }
  {  // Speckle: the stripe's brightness varies along it; the flat top breaks up.
    ImagingParams p = base;
    p.speckle = 0.5;
    p.peak_gray = 300;
    r.set_params(p);
    r.render(sc.stripe, sc.base_T_camera, 4, img, t);
    EXPECT_TRUE(t.effects.speckle);
    p.speckle = 0;
    r.set_params(p);
    hal::Image8 flat(sensor.width, sensor.height);
    r.render(sc.stripe, sc.base_T_camera, 4, flat, t);
    int differ = 0;
    for (std::size_t i = 0; i < img.size_bytes(); ++i) differ += img.data()[i] != flat.data()[i];
    EXPECT_GT(differ, 5000);
  }
}

TEST(SimRenderer, NothingDrawnBeyondTheSeamEnd) {
  const RefSensor sensor = reference_sensor();
  StripeRenderer r(sensor.camera, sensor.width, sensor.height, clean_params());
  hal::Image8 img(sensor.width, sensor.height);
  const Workpiece wp = make_workpiece(JointType::v_groove);
  const Scene sc = scene(wp, sensor, wp.curve().length() - 40);  // plane 10 mm past the end
  EXPECT_EQ(sc.stripe.status, StripeStatus::after_end);
  FrameTruth t;
  r.render(sc.stripe, sc.base_T_camera, 0, img, t);
  EXPECT_FALSE(t.visible);
  EXPECT_EQ(t.stripe_samples_drawn, 0);
  int bright = 0;
  for (std::size_t i = 0; i < img.size_bytes(); ++i) bright += img.data()[i] > 50 ? 1 : 0;
  EXPECT_EQ(bright, 0);
}

TEST(SimRenderer, LargeSensorRendersAndRejectsWrongImageSize) {
  const RefSensor sensor = reference_sensor(true);
  ImagingParams p = clean_params();
  p.spatter = 0.5;
  p.arc_glare = 0.3;
  StripeRenderer r(sensor.camera, sensor.width, sensor.height, p);
  hal::Image8 img(sensor.width, sensor.height);
  const Workpiece wp = make_workpiece(JointType::lap, false);
  const Scene sc = scene(wp, sensor, 100);
  FrameTruth t;
  r.render(sc.stripe, sc.base_T_camera, 0, img, t);
  EXPECT_TRUE(t.visible);
  EXPECT_LT((t.seam_px - Vec2(1296, 1024)).norm(), 0.05);
  EXPECT_GT(t.stripe_samples_drawn, 2000);
  hal::Image8 wrong(1536, 1024);
  EXPECT_THROW(r.render(sc.stripe, sc.base_T_camera, 0, wrong, t), std::invalid_argument);
}

// The exposure (StripeRenderer::set_light_gain, what the simulated camera's set_exposure
// changes): every light scales before the clip, the read noise does not, and gain 1 is the
// frame without it, byte for byte.
TEST(SimRenderer, LightScalesWithTheExposureBeforeTheClip) {
  const RefSensor sensor = reference_sensor();
  ImagingParams p;
  p.seed = 3;
  p.peak_gray = 200;        // unsaturated, so that the stripe's scaling shows
  p.background_gray = 40;
  p.arc_glare = 0.8;        // saturates the image near the torch at gain 1
  StripeRenderer r(sensor.camera, sensor.width, sensor.height, p);
  const Workpiece wp = make_workpiece(JointType::v_groove, false);
  const Scene sc = scene(wp, sensor, 120);
  ASSERT_TRUE(sc.stripe.ok());
  hal::Image8 a(sensor.width, sensor.height), b(sensor.width, sensor.height), c(sensor.width, sensor.height);
  FrameTruth truth;
  r.render(sc.stripe, sc.base_T_camera, 5, a, truth);
  r.set_light_gain(1.0);
  r.render(sc.stripe, sc.base_T_camera, 5, b, truth);
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size_bytes())) << "gain 1 changes the frame";
  r.set_light_gain(0.25);
  EXPECT_DOUBLE_EQ(r.light_gain(), 0.25);
  r.render(sc.stripe, sc.base_T_camera, 5, c, truth);
  // Unsaturated pixels scale by the gain (within the 8-bit rounding); most saturated ones
  // come out of the clip (only the glare's brightest centre stays at 255).
  int checked = 0, saturated_before = 0, saturated_after = 0;
  for (int y = 0; y < sensor.height; y += 7) {
    for (int x = 0; x < sensor.width; x += 7) {
      const int va = a.at(x, y), vc = c.at(x, y);
      saturated_before += va == 255 ? 1 : 0;
      saturated_after += vc == 255 ? 1 : 0;
      if (va < 250) {
        EXPECT_NEAR(vc, 0.25 * va, 1.01) << x << "," << y;
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 10000);
  EXPECT_GT(saturated_before, 500) << "the glare does not saturate at gain 1: the test shows nothing";
  EXPECT_LT(saturated_after, saturated_before / 20);
  r.set_light_gain(std::numeric_limits<double>::quiet_NaN());
  EXPECT_DOUBLE_EQ(r.light_gain(), 1.0);
  r.set_light_gain(1e9);
  EXPECT_DOUBLE_EQ(r.light_gain(), 16.0);
}

// The ROI band (StripeRenderer::set_row_window, what the simulated camera sets for a ROI):
// the rows inside are the full frame's rows byte for byte, the rows outside are not written,
// and the next full frame is as if no window had been used.
TEST(SimRenderer, ARowWindowComposesOnlyItsRows) {
  const RefSensor sensor = reference_sensor();
  ImagingParams p = clean_params();
  p.spatter = 0.5;
  p.arc_glare = 0.5;
  StripeRenderer r(sensor.camera, sensor.width, sensor.height, p);
  const Workpiece wp = make_workpiece(JointType::v_groove, false);
  const Scene sc = scene(wp, sensor, 120);
  ASSERT_TRUE(sc.stripe.ok());
  hal::Image8 full(sensor.width, sensor.height), band(sensor.width, sensor.height), again(sensor.width, sensor.height);
  FrameTruth truth;
  r.render(sc.stripe, sc.base_T_camera, 9, full, truth);
  std::memset(band.data(), 77, band.size_bytes());
  r.set_row_window(384, 256);
  r.render(sc.stripe, sc.base_T_camera, 9, band, truth);
  r.set_row_window(0, 0);
  r.render(sc.stripe, sc.base_T_camera, 9, again, truth);
  for (int y = 0; y < sensor.height; ++y) {
    const bool inside = y >= 384 && y < 640;
    if (inside) {
      ASSERT_EQ(0, std::memcmp(band.row(y), full.row(y), static_cast<std::size_t>(sensor.width))) << "row " << y;
    } else {
      for (int x = 0; x < sensor.width; x += 97) ASSERT_EQ(band.at(x, y), 77) << x << "," << y;
    }
  }
  EXPECT_EQ(0, std::memcmp(again.data(), full.data(), full.size_bytes())) << "the window left signal behind";
}
