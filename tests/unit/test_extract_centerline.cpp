// Stripe centre line (include/seamtrack/extract/centerline.hpp): accuracy against the
// simulator's projected ground truth, robustness (spatter, glare, corrupt frames), the
// tracked search's restriction, no reallocation, and the real images.
//
// Set SEAMTRACK_DEBUG_DIR to a directory to get debug PNGs (green: truth, red: result).
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/extract/centerline.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/sim/sim_cell.hpp"

#include "test_support.hpp"

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

using namespace seamtrack;
using namespace seamtrack::extract;
using config::JointType;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

config::CellConfig sim_cell(bool large = false) {
  const auto r = config::load_cell_config(std::string(SEAMTRACK_SOURCE_DIR) + "/config/sim-cell.yaml");
  EXPECT_TRUE(r.ok());
  config::CellConfig c = *r.config;
  if (large) {
    c.camera.width_px = 2592;
    c.camera.height_px = 2048;
    c.calibration.intrinsics.cx_px = 1296;
    c.calibration.intrinsics.cy_px = 1024;
  }
  return c;
}

sim::Scenario scenario(JointType joint, std::uint64_t seed = 3) {
  sim::Scenario s;
  s.seed = seed;
  s.workpiece.joint = joint;
  s.workpiece.groove_angle_rad = joint == JointType::fillet ? std::numbers::pi / 2 : std::numbers::pi / 3;
  s.workpiece.root_gap_mm = joint == JointType::butt ? 1.0 : 0.5;
  s.workpiece.thickness_mm = 5;
  s.workpiece.seam_points_mm = {Vec3(400, -120, 200), Vec3(400, 130, 200)};
  s.imaging.pixel_noise = 1;
  s.imaging.speckle = 0.1;
  return s;
}

sim::Scenario heavy(JointType joint, std::uint64_t seed) {
  sim::Scenario s = scenario(joint, seed);
  s.imaging.spatter = 1;
  s.imaging.arc_glare = 0.8;
  s.imaging.reflections = 0.6;
  s.imaging.holes = 0.5;
  s.imaging.jumps = 0.5;
  s.imaging.pixel_noise = 3;
  s.imaging.speckle = 0.2;
  return s;
}

// The projected true stripe per image column (as in test_sim_renderer.cpp): v where it
// crosses the column, for columns it crosses once, away from the profile's corners and ends
// (margin px), where it is not steep.
std::vector<double> reference_columns(const sim::Stripe& st, const CameraModel& cam, const Transform& base_T_camera,
                                      int width, double margin = 14) {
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
      if (const auto uv = cam.project(c_T_b * pts[i].p_base)) exclude_near(uv->x(), margin);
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

// Every v where the true (3D) stripe crosses each column, hidden parts and steep parts too:
// a result point is "on the truth" when within tol of one of these in columns u-5..u+5 (the
// rendered stripe's ends blur 3..5 px beyond the 3D stripe's ends, more when saturated).
using Crossings = std::vector<std::vector<double>>;
Crossings all_crossings(const sim::Stripe& st, const CameraModel& cam, const Transform& base_T_camera, int width) {
  const Transform c_T_b = base_T_camera.inverse();
  Crossings out(static_cast<std::size_t>(width));
  const auto pts = st.span();
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    if (pts[i + 1].run_start) continue;
    const int m = 4000;
    std::optional<Vec2> prev;
    for (int j = 0; j <= m; ++j) {
      const auto uv = cam.project(c_T_b * (pts[i].p_base + (pts[i + 1].p_base - pts[i].p_base) * (j / double(m))));
      if (!uv) continue;
      if (prev) {
        const double u0 = prev->x(), u1 = uv->x();
        for (int x = static_cast<int>(std::ceil(std::min(u0, u1))); x <= std::floor(std::max(u0, u1)); ++x) {
          if (x < 0 || x >= width) continue;
          const double t = u1 == u0 ? 0.0 : (x - u0) / (u1 - u0);
          out[static_cast<std::size_t>(x)].push_back(prev->y() + t * (uv->y() - prev->y()));
        }
      }
      prev = uv;
    }
  }
  return out;
}

bool on_truth(const Crossings& c, int u, double v, double tol) {
  for (int x = std::max(0, u - 5); x <= std::min(static_cast<int>(c.size()) - 1, u + 5); ++x) {
    for (double t : c[static_cast<std::size_t>(x)]) {
      if (std::abs(t - v) <= tol) return true;
    }
  }
  return false;
}

// A simulated cell with a frame buffer and the frame's truth.
struct Rig {
  config::CellConfig cfg;
  hal::ManualClock clock{0};
  std::unique_ptr<sim::SimCell> cell;
  hal::Image8 img;
  sim::FrameTruth truth;
  sim::Stripe stripe;
  Transform base_T_camera = Transform::Identity();

  explicit Rig(const sim::Scenario& sc, bool large = false) : cfg(sim_cell(large)) {
    std::string err;
    cell = sim::SimCell::create(cfg, sc, clock, err);
    EXPECT_TRUE(cell) << err;
    img.allocate(cfg.camera.width_px, cfg.camera.height_px);
  }
  GrayView view() const { return GrayView{img.data(), img.width, img.height, img.stride}; }
  /// Renders frame `frame` with the torch on the seam at s, rotated by roll_deg about the
  /// travel direction and raised by dz_mm along the torch (the stripe tilts / moves in v).
  void render(double s, std::uint64_t frame, double roll_deg = 0, double dz_mm = 0) {
    Transform pose = cell->tool_pose_on_seam(s) * transform_from_xyzrpy({0, 0, -dz_mm, roll_deg * kDeg, 0, 0});
    cell->render_at(pose, frame, s + 50, img, truth);
    base_T_camera = pose * cfg.calibration.tool_T_camera;
    cell->workpiece().intersect(plane_in_base(cfg.calibration.laser_plane, base_T_camera), s + 50, stripe);
  }
  std::vector<double> reference(double margin = 8) const {
    return reference_columns(stripe, cfg.calibration.camera_model(), base_T_camera, img.width, margin);
  }
  Crossings crossings() const { return all_crossings(stripe, cfg.calibration.camera_model(), base_T_camera, img.width); }
};

// Reference columns where the stripe is (nearly) buried in glare (the background within 5..9 px
// on one side brighter than 215: contrast below 40) are not visible: dropped.
void exclude_buried(const hal::Image8& img, std::vector<double>& ref) {
  for (int u = 0; u < img.width; ++u) {
    const double r = ref[static_cast<std::size_t>(u)];
    if (std::isnan(r)) continue;
    const int v = static_cast<int>(std::lround(r));
    int lo = 255, hi = 255;
    for (int d = 5; d <= 9; ++d) {
      if (v - d >= 0) lo = std::min(lo, static_cast<int>(img.at(u, v - d)));
      if (v + d < img.height) hi = std::min(hi, static_cast<int>(img.at(u, v + d)));
    }
    if (lo > 215 || hi > 215) ref[static_cast<std::size_t>(u)] = std::nan("");
  }
}

// Columns of the truth that the effects changed (holes, the jumped stretch), +- margin.
void exclude_effects(const sim::FrameTruth& t, std::vector<double>& ref, double margin = 8) {
  auto drop = [&](const sim::StripeStretch& s) {
    const double a = std::min(s.from_px.x(), s.to_px.x()) - margin, b = std::max(s.from_px.x(), s.to_px.x()) + margin;
    for (int u = std::max(0, static_cast<int>(a)); u <= std::min(static_cast<int>(ref.size()) - 1, static_cast<int>(b)); ++u) {
      ref[static_cast<std::size_t>(u)] = std::nan("");
    }
  };
  for (int i = 0; i < t.effects.holes; ++i) drop(t.holes[static_cast<std::size_t>(i)]);
  if (t.effects.jump) drop(t.jump);
}

struct Score {
  int ref = 0;       // reference columns
  int matched = 0;   // reference columns with a valid point
  double rms = 0;    // of matched
  double worst = 0;
  int valid = 0;     // valid columns
  int off3 = 0;      // valid columns > 3 px from the true stripe
};

Score score(const CenterLine& line, const std::vector<double>& ref, const Crossings& truth) {
  Score s;
  double se = 0;
  for (int u = 0; u < line.width; ++u) {
    const auto uz = static_cast<std::size_t>(u);
    const double r = ref[uz];
    if (line.ok(u)) {
      ++s.valid;
      if (!on_truth(truth, u, static_cast<double>(line.v[uz]), 3.0)) ++s.off3;
    }
    if (std::isnan(r)) continue;
    ++s.ref;
    if (!line.ok(u)) continue;
    ++s.matched;
    const double e = static_cast<double>(line.v[uz]) - r;
    se += e * e;
    s.worst = std::max(s.worst, std::abs(e));
  }
  s.rms = s.matched > 0 ? std::sqrt(se / s.matched) : 0;
  return s;
}

std::string debug_dir() {
  const char* d = std::getenv("SEAMTRACK_DEBUG_DIR");
  return d ? d : "";
}

void write_debug(const std::string& name, const GrayView& img, const CenterLine& line,
                 const std::vector<double>* ref = nullptr, int thick = 0) {
  const std::string dir = debug_dir();
  if (dir.empty()) return;
  cv::Mat g(img.height, img.width, CV_8UC1, const_cast<std::uint8_t*>(img.data), static_cast<std::size_t>(img.stride));
  cv::Mat c;
  cv::cvtColor(g, c, cv::COLOR_GRAY2BGR);
  for (int u = 0; u < line.width; ++u) {
    const auto uz = static_cast<std::size_t>(u);
    if (ref && !std::isnan((*ref)[uz])) {
      const int y = static_cast<int>(std::lround((*ref)[uz])) + 6;
      if (y >= 0 && y < img.height) c.at<cv::Vec3b>(y, u) = cv::Vec3b(0, 255, 0);
    }
    if (line.ok(u)) {
      const int y = static_cast<int>(std::lround(line.v[uz]));
      for (int t = -thick; t <= thick; ++t) {
        if (y + t >= 0 && y + t < img.height) c.at<cv::Vec3b>(y + t, u) = cv::Vec3b(0, 0, 255);
      }
    } else if (line.state[uz] != ColumnState::none && line.v[uz] > 0) {
      const int y = std::clamp(static_cast<int>(std::lround(line.v[uz])), 0, img.height - 1);
      for (int t = -thick; t <= thick; ++t) {
        if (y + t >= 0 && y + t < img.height) c.at<cv::Vec3b>(y + t, u) = cv::Vec3b(255, 0, 255);
      }
    }
  }
  cv::line(c, {0, line.roi_v0}, {12, line.roi_v0}, {255, 255, 0});
  cv::line(c, {0, line.roi_v1}, {12, line.roi_v1}, {255, 255, 0});
  cv::imwrite(dir + "/" + name + ".png", c);
}

GrayView view_of(const cv::Mat& m) {
  return GrayView{m.data, m.cols, m.rows, static_cast<int>(m.step)};
}

CenterLineParams params(CenterMethod m = CenterMethod::barycentre) {
  CenterLineParams p;
  p.method = m;
  p.expected_fwhm_px = 5;  // the reference sensor's stripe (config/sim-cell.yaml)
  return p;
}

const char* name(CenterMethod m) { return m == CenterMethod::steger ? "steger" : "barycentre"; }

int count_state(const CenterLine& line, ColumnState s) {
  return static_cast<int>(std::count(line.state.begin(), line.state.end(), s));
}

// Valid columns farther than tol from the true stripe.
int off_truth(const CenterLine& line, const Crossings& truth, double tol = 3.0) {
  int n = 0;
  for (int u = 0; u < line.width; ++u) {
    if (line.ok(u) && !on_truth(truth, u, static_cast<double>(line.v[static_cast<std::size_t>(u)]), tol)) ++n;
  }
  return n;
}

// A synthetic stripe: background plus, per column, a Gaussian cross-section (FWHM fwhm)
// centred on v(u); columns where v(u) < 0 get none.
void draw_columns(hal::Image8& img, const std::vector<double>& v, double fwhm, double peak, int background) {
  const double s = fwhm / 2.3548;
  for (int y = 0; y < img.height; ++y) std::fill(img.row(y), img.row(y) + img.width, static_cast<std::uint8_t>(background));
  for (int u = 0; u < img.width; ++u) {
    const double c = v[static_cast<std::size_t>(u)];
    if (c < 0) continue;
    for (int y = std::max(0, static_cast<int>(c) - 20); y <= std::min(img.height - 1, static_cast<int>(c) + 20); ++y) {
      const double g = background + peak * std::exp(-(y - c) * (y - c) / (2 * s * s));
      img.at(u, y) = static_cast<std::uint8_t>(std::clamp(std::lround(g), 0L, 255L));
    }
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Accuracy on clean frames

// Every joint, straight and tilted (the torch rolled 8 deg about the travel direction), on
// both sensors: RMS of the centre line against the projected 3D stripe over the visible
// columns (8 px away from the profile's corners and ends).
TEST(CenterLineAccuracy, CleanFramesEveryJointStraightAndTilted) {
  for (bool large : {false, true}) {
    for (JointType j : config::all_joint_types) {
      Rig rig(scenario(j), large);
      for (double roll : {0.0, 8.0}) {
        rig.render(60, 1, roll);
        const auto ref = rig.reference();
        const auto cr = rig.crossings();
        for (CenterMethod m : {CenterMethod::barycentre, CenterMethod::steger}) {
          CenterLineExtractor x(rig.img.width, rig.img.height, params(m));
          CenterLine line;
          line.allocate(rig.img.width);
          x.extract(rig.view(), nullptr, line);
          const Score s = score(line, ref, cr);
          const std::string what = std::string(config::to_string(j)) + (large ? " 2592x2048" : " 1536x1024") +
                                   " roll " + std::to_string(static_cast<int>(roll)) + " " + name(m);
          std::printf("[ figures  ] %-40s rms %.3f px worst %.3f px, %d of %d columns, %d valid, %d off\n", what.c_str(),
                      s.rms, s.worst, s.matched, s.ref, s.valid, s.off3);
          ASSERT_GT(s.ref, 500) << what;
          EXPECT_GE(s.matched, 0.98 * s.ref) << what;
          EXPECT_LE(s.rms, m == CenterMethod::steger ? 0.2 : 0.3) << what;
          EXPECT_EQ(s.off3, 0) << what;
          EXPECT_FALSE(line.from_prior);
          write_debug(std::string("clean_") + config::to_string(j) + (large ? "_L" : "") + (roll > 0 ? "_tilt_" : "_") + name(m),
                      rig.view(), line, &ref);
        }
      }
    }
  }
}

// The stripe's width (FWHM along the column) is measured: the reference stripe is 5 px wide
// (saturated at its core: peak 320 > 255, a little wider at half maximum).
TEST(CenterLineAccuracy, StripeWidthAndPeak) {
  Rig rig(scenario(JointType::butt));
  rig.render(60, 1);
  CenterLineExtractor x(rig.img.width, rig.img.height, params());
  CenterLine line;
  line.allocate(rig.img.width);
  x.extract(rig.view(), nullptr, line);
  std::vector<float> w;
  int saturated = 0;
  for (int u = 0; u < line.width; ++u) {
    if (line.ok(u)) {
      w.push_back(line.stripe_width[static_cast<std::size_t>(u)]);
      saturated += line.peak[static_cast<std::size_t>(u)] == 255.0f ? 1 : 0;
    }
  }
  ASSERT_GT(w.size(), 500u);
  EXPECT_GE(saturated, static_cast<int>(w.size()) * 95 / 100) << "the peak is the column's own brightest pixel";
  std::nth_element(w.begin(), w.begin() + static_cast<long>(w.size() / 2), w.end());
  const float med = w[w.size() / 2];
  std::printf("[ figures  ] median stripe width %.2f px (rendered FWHM 5, peak 320 clipped at 255)\n", static_cast<double>(med));
  EXPECT_GT(med, 5.0f);
  EXPECT_LT(med, 8.0f);
}

// A saturated stripe (peak 900: a flat 255 top ~7 px wide) is still centred by both methods.
TEST(CenterLineAccuracy, SaturatedStripeIsStillCentred) {
  for (JointType j : {JointType::v_groove, JointType::fillet}) {
    sim::Scenario sc = scenario(j);
    sc.imaging.peak_gray = 900;
    Rig rig(sc);
    for (double roll : {0.0, 8.0}) {
      rig.render(60, 1, roll);
      int flat = 0;  // columns with >= 5 rows at 255
      for (int u = 0; u < rig.img.width; ++u) {
        int n = 0;
        for (int y = 0; y < rig.img.height; ++y) n += rig.img.at(u, y) == 255 ? 1 : 0;
        flat += n >= 5 ? 1 : 0;
      }
      ASSERT_GT(flat, 500) << "the stripe is not saturated";
      const auto ref = rig.reference();
      for (CenterMethod m : {CenterMethod::barycentre, CenterMethod::steger}) {
        CenterLineExtractor x(rig.img.width, rig.img.height, params(m));
        CenterLine line;
        line.allocate(rig.img.width);
        x.extract(rig.view(), nullptr, line);
        const Score s = score(line, ref, rig.crossings());
        std::printf("[ figures  ] saturated %-8s roll %d %-10s rms %.3f px worst %.3f px, %d of %d columns\n",
                    config::to_string(j), static_cast<int>(roll), name(m), s.rms, s.worst, s.matched, s.ref);
        EXPECT_GE(s.matched, 0.98 * s.ref);
        EXPECT_LE(s.rms, m == CenterMethod::steger ? 0.2 : 0.3);
        EXPECT_EQ(s.off3, 0);
      }
    }
  }
}

// Steep bevels: a 50 deg V-groove (bevels at 65 deg) puts its bevels at ~41 deg in the image
// (0.1 mm / px across, ~4.2 px / mm in depth), the torch rolled 5 deg one of them at ~47 deg;
// Steger uses the 2D normal of the Hessian, the barycentre the column.
TEST(CenterLineAccuracy, SteepBevels) {
  sim::Scenario sc = scenario(JointType::v_groove);
  sc.workpiece.groove_angle_rad = 50 * kDeg;
  sc.workpiece.thickness_mm = 8;
  Rig rig(sc);
  rig.render(60, 1, 5);
  const auto ref = rig.reference(6);
  // Reference columns on steep parts (|dv/du| > tan 30 deg).
  std::vector<double> steep(ref.size(), std::nan(""));
  double max_slope = 0;
  int n = 0;
  for (std::size_t u = 1; u + 1 < ref.size(); ++u) {
    if (std::isnan(ref[u - 1]) || std::isnan(ref[u + 1]) || std::isnan(ref[u])) continue;
    const double sl = std::abs(ref[u + 1] - ref[u - 1]) / 2;
    max_slope = std::max(max_slope, sl);
    if (sl > std::tan(30 * kDeg)) {
      steep[u] = ref[u];
      ++n;
    }
  }
  std::printf("[ figures  ] steepest reference slope %.1f deg, %d steep columns\n", std::atan(max_slope) / kDeg, n);
  ASSERT_GT(max_slope, std::tan(40 * kDeg));
  ASSERT_GT(n, 30);
  for (CenterMethod m : {CenterMethod::barycentre, CenterMethod::steger}) {
    CenterLineExtractor x(rig.img.width, rig.img.height, params(m));
    CenterLine line;
    line.allocate(rig.img.width);
    x.extract(rig.view(), nullptr, line);
    const Score s = score(line, steep, rig.crossings());
    std::printf("[ figures  ] steep bevel columns %-10s rms %.3f px worst %.3f px, %d of %d columns\n", name(m), s.rms,
                s.worst, s.matched, s.ref);
    EXPECT_GE(s.matched, 0.95 * s.ref);
    EXPECT_LE(s.rms, m == CenterMethod::steger ? 0.2 : 0.3);
    write_debug(std::string("steep_") + name(m), rig.view(), line, &ref);
  }
}

// ---------------------------------------------------------------------------------------
// Robustness

// Heavy spatter, strong glare, reflections, holes and jumps: the cold start finds the stripe
// in every frame (>= 90 % of the visible columns: not in a hole, not on the shifted stretch of
// a jump, not buried in glare), and over all frames at most 0.5 % of the valid columns are
// more than 3 px from the true stripe.
TEST(CenterLineRobust, ColdStartUnderHeavySpatterAndGlare) {
  long valid = 0, off = 0, ref = 0, matched = 0;
  int frames = 0;
  double worst_cov = 1;
  for (JointType j : config::all_joint_types) {
    for (std::uint64_t seed : {1u, 2u, 3u}) {
      Rig rig(heavy(j, seed));
      CenterLineExtractor x(rig.img.width, rig.img.height, params());
      CenterLine line;
      line.allocate(rig.img.width);
      for (int k = 0; k < 8; ++k) {
        rig.render(20 + 4 * k, static_cast<std::uint64_t>(k));
        ASSERT_FALSE(rig.truth.corrupt);
        auto r = rig.reference();
        exclude_effects(rig.truth, r);
        exclude_buried(rig.img, r);
        x.extract(rig.view(), nullptr, line);
        const Score s = score(line, r, rig.crossings());
        const std::string what = std::string(config::to_string(j)) + " seed " + std::to_string(seed) + " frame " + std::to_string(k);
        if (s.ref < 100) continue;  // (nearly) all of it buried in glare
        ++frames;
        const double cov = static_cast<double>(s.matched) / s.ref;
        worst_cov = std::min(worst_cov, cov);
        EXPECT_GE(cov, 0.9) << what;
        if (cov < 0.9) write_debug("heavy_cov_" + what, rig.view(), line, &r);
        valid += s.valid;
        off += s.off3;
        ref += s.ref;
        matched += s.matched;
        if (s.off3 > 5) {
          std::printf("[ figures  ]   %s: %d of %d valid columns off\n", what.c_str(), s.off3, s.valid);
          write_debug("heavy_" + what, rig.view(), line, &r);
        }
      }
    }
  }
  std::printf("[ figures  ] cold, heavy: %d frames, coverage %.4f (worst frame %.3f), %ld of %ld valid columns > 3 px off (%.3f %%)\n",
              frames, static_cast<double>(matched) / static_cast<double>(ref), worst_cov, off, valid,
              100.0 * static_cast<double>(off) / static_cast<double>(valid));
  EXPECT_GE(frames, 80);
  EXPECT_LE(static_cast<double>(off), 0.005 * static_cast<double>(valid));
}

// Tracking along the seam under the same conditions keeps the stripe: every frame after the
// first is searched around the previous one's line, and keeps it.
TEST(CenterLineRobust, TrackingAlongTheSeamKeepsTheStripe) {
  long valid = 0, off = 0, ref = 0, matched = 0;
  int frames = 0;
  for (JointType j : config::all_joint_types) {
    for (std::uint64_t seed : {4u, 5u}) {
      Rig rig(heavy(j, seed));
      CenterLineExtractor x(rig.img.width, rig.img.height, params());
      CenterLine line, prior;
      line.allocate(rig.img.width);
      prior.allocate(rig.img.width);
      for (int k = 0; k < 16; ++k) {
        rig.render(20 + 2.5 * k, static_cast<std::uint64_t>(k));
        auto r = rig.reference();
        exclude_effects(rig.truth, r);
        exclude_buried(rig.img, r);
        x.extract(rig.view(), k == 0 ? nullptr : &prior, line);
        const std::string what = std::string(config::to_string(j)) + " seed " + std::to_string(seed) + " frame " + std::to_string(k);
        EXPECT_EQ(line.from_prior, k > 0) << what;
        if (k > 0) {
          const Score s = score(line, r, rig.crossings());
          if (s.ref >= 100) {
            ++frames;
            EXPECT_GE(static_cast<double>(s.matched) / s.ref, 0.75) << what;
            valid += s.valid;
            off += s.off3;
            ref += s.ref;
            matched += s.matched;
          }
          // The band: rows within band_half_px of the previous line (extrapolated beyond
          // its ends), far fewer than the frame's.
          EXPECT_LE(line.roi_v1 - line.roi_v0 + 1, rig.img.height / 2) << what;
        }
        prior = line;
      }
    }
  }
  std::printf("[ figures  ] tracked, heavy: %d frames, coverage %.4f, %ld of %ld valid columns > 3 px off (%.3f %%)\n",
              frames, static_cast<double>(matched) / static_cast<double>(ref), off, valid,
              100.0 * static_cast<double>(off) / static_cast<double>(valid));
  EXPECT_GE(frames, 100);
  EXPECT_GE(static_cast<double>(matched), 0.95 * static_cast<double>(ref));
  EXPECT_LE(static_cast<double>(off), 0.005 * static_cast<double>(valid));
}

// Corrupt frames (noise, all white, torn transfers): noise and white frames give no valid
// column and every column says corrupt; a torn frame gives the stripe only where it lies
// above the tear (rows above it are intact), the columns without a point say corrupt. Never
// a valid point off the true stripe, cold or tracked.
TEST(CenterLineRobust, CorruptFramesGiveNoConfidentWrongLine) {
  sim::Scenario sc = scenario(JointType::v_groove, 9);
  sc.imaging.corrupt_frame_ratio = 1;
  Rig rig(sc);
  Rig clean(scenario(JointType::v_groove, 9));
  CenterLineExtractor x(rig.img.width, rig.img.height, params());
  CenterLine line, prior;
  line.allocate(rig.img.width);
  prior.allocate(rig.img.width);
  int kinds[4] = {};
  int torn_found = 0;
  for (int k = 0; k < 30; ++k) {
    clean.render(20 + 2 * k, static_cast<std::uint64_t>(k));
    x.extract(clean.view(), nullptr, prior);
    ASSERT_GT(prior.valid_count, 700);
    rig.render(20 + 2 * k, static_cast<std::uint64_t>(k));
    ASSERT_TRUE(rig.truth.corrupt);
    const auto kind = rig.truth.corrupt_kind;
    ++kinds[static_cast<int>(kind)];
    const auto cr = rig.crossings();
    for (bool tracked : {false, true}) {
      x.extract(rig.view(), tracked ? &prior : nullptr, line);
      const std::string what = std::string("frame ") + std::to_string(k) + " " + sim::to_string(kind) + (tracked ? " tracked" : " cold");
      EXPECT_EQ(off_truth(line, cr), 0) << what;
      if (kind == sim::CorruptKind::noise || kind == sim::CorruptKind::white) {
        EXPECT_EQ(line.valid_count, 0) << what;
        EXPECT_EQ(count_state(line, ColumnState::corrupt), line.width) << what;
      } else if (line.valid_count > 0) {
        ++torn_found;
        // Only the intact stripe above the tear.
        EXPECT_GT(line.valid_count, 700) << what;
      } else {
        EXPECT_EQ(count_state(line, ColumnState::corrupt), line.width) << what;
      }
    }
  }
  std::printf("[ figures  ] corrupt frames: %d noise, %d white, %d torn (%d results with the intact stripe above the tear)\n",
              kinds[1], kinds[2], kinds[3], torn_found);
  EXPECT_GT(kinds[1], 0);
  EXPECT_GT(kinds[2], 0);
  EXPECT_GT(kinds[3], 0);
}

// ---------------------------------------------------------------------------------------
// Runs, jumping points, holes (RTTW eq. 13, Fig. 11) on a synthetic line

TEST(CenterLineRuns, JumpsHolesAndShortRunsOnASyntheticLine) {
  hal::Image8 img(1536, 1024);
  std::vector<double> v(1536, -1.0);
  auto line_v = [](int u) { return 500.0 + 0.1 * (u - 200); };
  for (int u = 200; u <= 1300; ++u) v[static_cast<std::size_t>(u)] = line_v(u);
  for (int u = 500; u < 560; ++u) v[static_cast<std::size_t>(u)] = -1;                       // a hole
  for (int u = 700; u < 780; ++u) v[static_cast<std::size_t>(u)] = line_v(u) + 12;          // a shifted stretch
  for (int u = 900; u < 904; ++u) v[static_cast<std::size_t>(u)] = line_v(u) + 10;          // jumping points
  for (int u = 1400; u < 1425; ++u) v[static_cast<std::size_t>(u)] = 300;                    // a short streak far away
  draw_columns(img, v, 5, 200, 10);
  CenterLineExtractor x(img.width, img.height, params());
  CenterLine line;
  line.allocate(img.width);
  x.extract(GrayView{img.data(), img.width, img.height, img.stride}, nullptr, line);
  int ok_line = 0, jumps = 0;
  for (int u = 0; u < img.width; ++u) {
    const auto uz = static_cast<std::size_t>(u);
    const bool on_line = u >= 203 && u <= 1297 && !(u >= 497 && u < 563) && !(u >= 697 && u < 783) && !(u >= 897 && u < 907);
    if (on_line) {
      EXPECT_TRUE(line.ok(u)) << u << " state " << static_cast<int>(line.state[uz]);
      if (line.ok(u)) {
        EXPECT_NEAR(line.v[uz], line_v(u), 0.1) << u;
        ++ok_line;
      }
    }
    if (u >= 700 && u < 780) {
      EXPECT_FALSE(line.ok(u)) << u;  // a shifted stretch that returns: a detour, its points jumps
      jumps += line.state[uz] == ColumnState::jump ? 1 : 0;
    }
    if (u >= 900 && u < 904) {
      // Jumping points: never valid where they are (off the path they are not even measured:
      // weak, or a jump); the outer two columns may show the line of their neighbours (the
      // profile is smoothed [1 2 1] across columns), then on it.
      if (line.ok(u)) {
        EXPECT_TRUE(u == 900 || u == 903) << u;
        EXPECT_NEAR(line.v[uz], line_v(u), 0.5) << u;
      }
    }
    if (u >= 505 && u < 555) {
      EXPECT_FALSE(line.ok(u)) << u;  // the hole stays a hole
    }
    if (u >= 1390) {
      EXPECT_FALSE(line.ok(u)) << u;  // the streak is not the line
    }
  }
  EXPECT_GT(ok_line, 900);
  EXPECT_GE(jumps, 74) << "(its two end columns may be trimmed as weak)";
  EXPECT_LE(line.u_min, 204);
  EXPECT_GE(line.u_max, 1296);
}

// ---------------------------------------------------------------------------------------
// Tracking: the search is restricted to the band around the previous line

// A brighter, longer line 70 px below the stripe (outside the +-40 px band): the cold search
// takes it (it is the strongest line in the frame), the tracked search does not see it.
TEST(CenterLineTracking, BrightLineOutsideTheBandIsIgnored) {
  Rig rig(scenario(JointType::v_groove));
  rig.render(60, 1);
  CenterLineExtractor x(rig.img.width, rig.img.height, params());
  CenterLine prior, line;
  prior.allocate(rig.img.width);
  line.allocate(rig.img.width);
  x.extract(rig.view(), nullptr, prior);
  ASSERT_GT(prior.valid_count, 700);
  float vmin = 1e9f, vmax = -1e9f;
  for (int u = 0; u < prior.width; ++u) {
    if (!prior.ok(u)) continue;
    vmin = std::min(vmin, prior.v[static_cast<std::size_t>(u)]);
    vmax = std::max(vmax, prior.v[static_cast<std::size_t>(u)]);
  }
  // The decoy: full width, 3 px wide, 255, 50 px below the lowest point of the stripe.
  const double s = 3.0 / 2.3548;
  for (int u = 0; u < rig.img.width; ++u) {
    const double c = static_cast<double>(vmax) + 50 + 0.02 * (u - 768);
    for (int y = static_cast<int>(c) - 8; y <= static_cast<int>(c) + 8; ++y) {
      const double g = 255.0 * std::exp(-(y - c) * (y - c) / (2 * s * s));
      rig.img.at(u, y) = static_cast<std::uint8_t>(std::max<double>(rig.img.at(u, y), std::min(255.0, g)));
    }
  }
  const auto cr = rig.crossings();
  x.extract(rig.view(), nullptr, line);
  EXPECT_GT(off_truth(line, cr), line.valid_count / 2) << "the cold search should take the stronger decoy";
  x.extract(rig.view(), &prior, line);
  EXPECT_TRUE(line.from_prior);
  EXPECT_EQ(off_truth(line, cr), 0);
  EXPECT_GE(line.valid_count, prior.valid_count - 10);
  EXPECT_GE(line.roi_v0, static_cast<int>(vmin) - x.params().band_half_px - 1);
  EXPECT_LE(line.roi_v1, static_cast<int>(vmax) + x.params().band_half_px + 2);
  write_debug("decoy_tracked", rig.view(), line);
}

// The stripe moves between frames (the torch raised): by ~8 px it is tracked; by ~30 px it is
// inside the band but beyond prior_distance_px (RTTW eq. 16): refused (state prior); by
// ~60 px it is outside the band: lost, not mis-found.
TEST(CenterLineTracking, StripeMovedBeyondTheBandIsLost) {
  Rig rig(scenario(JointType::fillet));
  rig.render(60, 1);
  CenterLineExtractor x(rig.img.width, rig.img.height, params());
  CenterLine prior, line;
  prior.allocate(rig.img.width);
  line.allocate(rig.img.width);
  x.extract(rig.view(), nullptr, prior);
  ASSERT_GT(prior.valid_count, 600);
  const double v0 = rig.truth.seam_px.y();
  for (double dz : {2.0, 7.0, 15.0}) {
    rig.render(60, 2, 0, dz);
    const double shift = rig.truth.seam_px.y() - v0;
    const auto cr = rig.crossings();
    x.extract(rig.view(), &prior, line);
    std::printf("[ figures  ] stripe moved %.1f px: %d valid, %d refused by the prior model\n", shift, line.valid_count,
                count_state(line, ColumnState::prior));
    EXPECT_TRUE(line.from_prior);
    EXPECT_EQ(off_truth(line, cr), 0) << shift;
    if (std::abs(shift) < 15) {
      EXPECT_GE(line.valid_count, prior.valid_count * 9 / 10) << shift;
    } else if (std::abs(shift) < x.params().band_half_px) {
      ASSERT_GT(std::abs(shift), x.params().prior_distance_px + 3);
      EXPECT_LT(line.valid_count, 30) << shift;
      EXPECT_GT(count_state(line, ColumnState::prior), prior.valid_count / 2) << shift;
    } else {
      ASSERT_GT(std::abs(shift), x.params().band_half_px + 10);
      EXPECT_LT(line.valid_count, 30) << shift;
    }
    // Cold, the moved stripe is found anywhere.
    CenterLine cold;
    cold.allocate(rig.img.width);
    x.extract(rig.view(), nullptr, cold);
    EXPECT_GT(cold.valid_count, 600) << shift;
    EXPECT_EQ(off_truth(cold, cr), 0) << shift;
  }
}

// ---------------------------------------------------------------------------------------
// API

// extract() reuses the result's buffers: their data() and capacity() do not change over 100
// calls (cold, tracked, clean, heavy, corrupt). Only what this shared test binary can check
// without replacing operator new; the process-wide allocation count is measured elsewhere.
TEST(CenterLineApi, ExtractDoesNotReallocateTheResult) {
  sim::Scenario sc = heavy(JointType::v_groove, 6);
  sc.imaging.corrupt_frame_ratio = 0.2;
  Rig rig(sc);
  CenterLineExtractor x(rig.img.width, rig.img.height, params(CenterMethod::steger));
  CenterLine line, prior;
  line.allocate(rig.img.width);
  prior.allocate(rig.img.width);
  const void* p[4] = {line.v.data(), line.peak.data(), line.stripe_width.data(), line.state.data()};
  const std::size_t c[4] = {line.v.capacity(), line.peak.capacity(), line.stripe_width.capacity(), line.state.capacity()};
  const void* pp = prior.v.data();
  for (int k = 0; k < 100; ++k) {
    if (k % 10 == 0) rig.render(20 + k, static_cast<std::uint64_t>(k));
    x.extract(rig.view(), k % 3 == 0 ? nullptr : &prior, line);
    if (line.valid_count > 100) prior = line;  // as the Extractor does: copy into a sized line
    ASSERT_EQ(p[0], line.v.data());
    ASSERT_EQ(p[1], line.peak.data());
    ASSERT_EQ(p[2], line.stripe_width.data());
    ASSERT_EQ(p[3], line.state.data());
    ASSERT_EQ(c[0], line.v.capacity());
    ASSERT_EQ(c[1], line.peak.capacity());
    ASSERT_EQ(c[2], line.stripe_width.capacity());
    ASSERT_EQ(c[3], line.state.capacity());
    ASSERT_EQ(pp, prior.v.data());
  }
}

TEST(CenterLineApi, BadInputGivesNoLine) {
  CenterLineExtractor x(640, 480, params());
  CenterLine line;
  line.allocate(640);
  std::vector<std::uint8_t> px(static_cast<std::size_t>(1536 * 1024), 200);
  EXPECT_EQ(x.extract(GrayView{}, nullptr, line), 0);
  EXPECT_EQ(x.extract(GrayView{px.data(), 1536, 1024, 1536}, nullptr, line), 0) << "larger than constructed for";
  EXPECT_EQ(line.width, 1536);
  EXPECT_EQ(line.valid_count, 0);
  EXPECT_EQ(line.u_max, -1);
  EXPECT_EQ(x.extract(GrayView{px.data(), 640, 480, 600}, nullptr, line), 0) << "stride < width";
  // A smaller image than constructed for is fine (a uniform one has no stripe).
  EXPECT_EQ(x.extract(GrayView{px.data(), 320, 240, 320}, nullptr, line), 0);
  EXPECT_EQ(line.width, 320);
  // A prior of another width is ignored (cold search).
  CenterLine other;
  other.allocate(100);
  other.valid_count = 100;
  x.extract(GrayView{px.data(), 320, 240, 320}, &other, line);
  EXPECT_FALSE(line.from_prior);
}

// ---------------------------------------------------------------------------------------
// Real images (../shared/data/real-stripes): every one gives a centre line, cold and
// tracked (the cold result as the prior) alike.

TEST(CenterLineReal, EveryImageGivesACentreLine) {
  const std::string dir = test::real_stripes_dir();
  if (!test::have_real_stripes("the centre line on the real images")) GTEST_SKIP() << dir << " not found";
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() == ".png") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 13u);
  for (const auto& f : files) {
    const cv::Mat m = cv::imread(f, cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(m.empty()) << f;
    ASSERT_EQ(m.type(), CV_8UC1) << f;
    const std::string stem = std::filesystem::path(f).stem().string();
    CenterLineExtractor x(m.cols, m.rows);  // default parameters
    CenterLine line, tracked;
    line.allocate(m.cols);
    tracked.allocate(m.cols);
    x.extract(view_of(m), nullptr, line);
    x.extract(view_of(m), &line, tracked);
    // Pieces: valid stretches separated by more than max_hole_px.
    int pieces = 0, last = -1000;
    for (int u = 0; u < line.width; ++u) {
      if (!line.ok(u)) continue;
      if (u - last > x.params().max_hole_px) ++pieces;
      last = u;
    }
    int common = 0;
    double dmax = 0;
    for (int u = 0; u < line.width; ++u) {
      if (!line.ok(u) || !tracked.ok(u)) continue;
      ++common;
      dmax = std::max(dmax, static_cast<double>(std::abs(line.v[static_cast<std::size_t>(u)] - tracked.v[static_cast<std::size_t>(u)])));
    }
    std::printf("[ figures  ] %-10s %4d valid columns (%d..%d), %d piece(s), tracked %4d\n", stem.c_str(), line.valid_count,
                line.u_min, line.u_max, pieces, tracked.valid_count);
    EXPECT_GE(line.valid_count, 800) << stem;
    EXPECT_LE(pieces, 3) << stem;
    EXPECT_GE(tracked.valid_count, line.valid_count * 95 / 100) << stem;
    EXPECT_GE(common, line.valid_count * 95 / 100) << stem;
    EXPECT_LT(dmax, 0.01) << stem << ": the same image gives the same centre line";
    write_debug("real_" + stem, view_of(m), line, nullptr, 2);
  }
}
