// Unit tests of each reconstruction stage and of the scan format's errors.
#include "seamtrack/recon/recon.hpp"
#include "seamtrack/recon/scan.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <numbers>
#include <random>

namespace seamtrack::recon {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(ReconPoses, InterpolatedPerProfileEq1) {
  const Transform a = make_transform(rotation_from_rpy(0, 0, 0), Vec3(0, 0, 0));
  const Transform b = make_transform(rotation_from_rpy(0, 0, 0.4), Vec3(10, -20, 4));
  const std::vector<Transform> p = profile_poses(a, b, 5);
  ASSERT_EQ(p.size(), 5u);
  EXPECT_LT((p[0].matrix() - a.matrix()).norm(), 1e-12);
  EXPECT_LT((p[4].matrix() - b.matrix()).norm(), 1e-12);
  EXPECT_LT((p[2].translation() - Vec3(5, -10, 2)).norm(), 1e-12);
  EXPECT_NEAR(rotation_angle_between(a.linear(), p[1].linear()), 0.1, 1e-12);
  EXPECT_NEAR(rotation_angle_between(p[1].linear(), p[3].linear()), 0.2, 1e-12);
  EXPECT_EQ(profile_poses(a, b, 1).size(), 1u);
  EXPECT_TRUE(profile_poses(a, b, 0).empty());
}

TEST(ReconCloud, ProfilesGoToTheBaseFrameOnAGrid) {
  Scan scan;
  Segment s;
  s.start_pose = make_transform(Mat3::Identity(), Vec3(100, 0, 0));
  s.end_pose = make_transform(Mat3::Identity(), Vec3(100, 2, 0));
  Profile p0, p1, p2;
  p0.points = {{10, Vec3(0, 0, 50)}, {12, Vec3(1, 0, 50)}};
  p1.points = {{11, Vec3(0.5, 0, 50)}};
  p2.points = {};
  s.profiles = {p0, p1, p2};
  scan.segments = {s};
  const Transform tool_T_cam = make_transform(rot_z(kPi / 2), Vec3(0, 0, -100));
  const Cloud c = base_cloud(scan, tool_T_cam);
  EXPECT_EQ(c.rows, 3);
  EXPECT_EQ(c.cols, 3);
  EXPECT_EQ(c.col0, 10);
  EXPECT_EQ(c.valid_count(), 3u);
  EXPECT_TRUE(c.ok(0, 0));
  EXPECT_FALSE(c.ok(0, 1));
  EXPECT_TRUE(c.ok(1, 1));
  EXPECT_FALSE(c.ok(2, 1));
  // Camera (1, 0, 50) -> tool (0, 1, -50) -> base (100, 1, -50) for the first profile.
  EXPECT_LT((c.at(0, 2) - Vec3(100, 1, -50)).norm(), 1e-9);
  // The middle profile's pose is half way: y + 1.
  EXPECT_LT((c.at(1, 1) - Vec3(100, 1.5, -50)).norm(), 1e-9);
  // Tool-frame profiles skip the hand-eye transform.
  scan.frame = ProfileFrame::tool;
  EXPECT_LT((base_cloud(scan, tool_T_cam).at(0, 2) - Vec3(101, 0, 50)).norm(), 1e-9);
}

/// A cloud of `rows` profiles with a height step of `step` at lateral y = step_y(i) (0.1 mm columns).
Cloud step_cloud(int rows, int cols, double step, double noise, const std::function<double(int)>& step_y) {
  Cloud c;
  c.rows = rows;
  c.cols = cols;
  c.p.resize(static_cast<std::size_t>(rows * cols));
  c.valid.assign(static_cast<std::size_t>(rows * cols), 1);
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, noise);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const double y = 0.1 * j - 0.1 * cols / 2;
      const double z = (y < step_y(i) ? step : 0.0) + (noise > 0 ? n(rng) : 0.0);
      c.p[static_cast<std::size_t>(i * cols + j)] = Vec3(0.25 * i, y, z);
    }
  }
  c.segment.assign(static_cast<std::size_t>(rows), 0);
  c.pose.assign(static_cast<std::size_t>(rows), Transform::Identity());
  return c;
}

TEST(ReconGray, HeightDifferenceImageEq2) {
  const Cloud c = step_cloud(4, 20, 3.0, 0.0, [](int) { return 0.05; });
  double dz = 0;
  const cv::Mat g = height_difference_image(c, Vec3::UnitZ(), 1, &dz);
  EXPECT_NEAR(dz, 3.0, 1e-12);
  ASSERT_EQ(g.rows, 4);
  ASSERT_EQ(g.cols, 20);
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 20; ++j) EXPECT_EQ(g.at<unsigned char>(i, j), j == 11 ? 255 : 0) << i << "," << j;
  }
  // A missing point: no difference on either side of it.
  Cloud c2 = c;
  c2.valid[11] = 0;
  const cv::Mat g2 = height_difference_image(c2, Vec3::UnitZ(), 1);
  EXPECT_EQ(g2.at<unsigned char>(0, 11), 0);
  EXPECT_EQ(g2.at<unsigned char>(0, 12), 0);
  EXPECT_EQ(g2.at<unsigned char>(1, 11), 255);
  // Over k = 3 columns the step is 3 pixels wide.
  const cv::Mat g3 = height_difference_image(c, Vec3::UnitZ(), 3);
  for (int j = 0; j < 20; ++j) EXPECT_EQ(g3.at<unsigned char>(2, j), j >= 11 && j <= 13 ? 255 : 0) << j;
}

TEST(ReconImage, PipelineKeepsTheSeamAndDropsSpecks) {
  cv::Mat g(200, 300, CV_8UC1, cv::Scalar(5));
  for (int i = 0; i < 200; ++i) {
    const int j = 140 + i / 20;
    g.at<unsigned char>(i, j) = 250;
    g.at<unsigned char>(i, j + 1) = 250;
  }
  // Specks: single bright pixels the median removes, and a small blob the component filter removes.
  g.at<unsigned char>(30, 40) = 255;
  g.at<unsigned char>(90, 250) = 255;
  cv::rectangle(g, cv::Rect(60, 150, 4, 4), cv::Scalar(255), cv::FILLED);
  const ImageStages st = process_image(g);
  EXPECT_GE(st.otsu_threshold, 5);
  EXPECT_LT(st.otsu_threshold, 250);
  EXPECT_EQ(st.components_kept, 1);
  EXPECT_GE(st.components_found, 2);
  EXPECT_EQ(st.filtered.at<unsigned char>(151, 61), 0);
  int rows_with_edges = 0;
  for (int i = 0; i < 200; ++i) {
    int n = 0;
    for (int j = 0; j < 300; ++j) {
      if (st.thin.at<unsigned char>(i, j) == 0) continue;
      ++n;
      EXPECT_NEAR(j, 140 + i / 20, 5) << "row " << i;
    }
    rows_with_edges += n > 0;
  }
  EXPECT_GT(rows_with_edges, 180);
}

TEST(ReconEdges, LapStepRefinedOnTheCloud) {
  auto y_of = [](int i) { return 0.8 * std::sin(i / 30.0) + 0.013; };
  const Cloud c = step_cloud(120, 400, 3.4, 0.0, y_of);
  const ImageStages st = process_image(height_difference_image(c, Vec3::UnitZ()));
  const EdgePoints e = edge_points(c, st.thin, config::JointType::lap, Vec3::UnitZ());
  ASSERT_GT(e.size(), 100u);
  for (std::size_t k = 0; k < e.size(); ++k) {
    const int i = e.rows[k];
    // The step lies between two columns: the edge is within half a column (0.05 mm) of it.
    EXPECT_NEAR(e.b[k].y(), y_of(i), 0.051) << "row " << i;
    EXPECT_NEAR(e.b[k].z(), 0.0, 1e-9);
    EXPECT_NEAR(e.a[k].z(), 3.4, 1e-9);
    EXPECT_NEAR(e.a[k].y(), e.b[k].y(), 1e-9);
    EXPECT_LT((e.seam[k] - e.b[k]).norm(), 1e-12);
  }
}

TEST(ReconEdges, VGrooveCornersAreLineIntersections) {
  // A 60 deg V, 10 mm deep, 1 mm flat root, centred at y = c(i).
  auto c_of = [](int i) { return 0.5 * std::cos(i / 25.0); };
  const double a = 0.5 + 10 * std::tan(kPi / 6);
  Cloud c;
  c.rows = 100;
  c.cols = 600;
  c.p.resize(60000);
  c.valid.assign(60000, 1);
  for (int i = 0; i < c.rows; ++i) {
    for (int j = 0; j < c.cols; ++j) {
      const double y = 0.1 * j - 30 - c_of(i);
      const double ay = std::abs(y);
      const double z = ay >= a ? 0.0 : ay <= 0.5 ? -10.0 : -10.0 + (ay - 0.5) / std::tan(kPi / 6);
      c.p[static_cast<std::size_t>(i * c.cols + j)] = Vec3(0.25 * i, y + c_of(i), z);
    }
  }
  const ImageStages st = process_image(height_difference_image(c, Vec3::UnitZ()));
  const EdgePoints e = edge_points(c, st.thin, config::JointType::v_groove, Vec3::UnitZ());
  ASSERT_GT(e.size(), 90u);
  for (std::size_t k = 0; k < e.size(); ++k) {
    const double ci = c_of(e.rows[k]);
    EXPECT_NEAR(e.a[k].y(), ci - a, 1e-6);
    EXPECT_NEAR(e.b[k].y(), ci + a, 1e-6);
    EXPECT_NEAR(e.seam[k].y(), ci, 1e-6);
    EXPECT_NEAR(e.seam[k].z(), 0.0, 1e-6);
  }
}

TEST(ReconSpline, PEqualOneInterpolatesAndTinyPGivesTheLeastSquaresLine) {
  std::vector<double> t;
  std::vector<Vec3> y;
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 0.3);
  for (int i = 0; i < 50; ++i) {
    t.push_back(i * 0.5 + 0.01 * (i % 3));
    y.push_back(Vec3(t.back(), 2 + 0.5 * t.back() + n(rng), std::sin(t.back())));
  }
  auto s1 = SmoothingSpline::fit(t, y, 1.0);
  ASSERT_TRUE(s1);
  for (std::size_t i = 0; i < t.size(); ++i) EXPECT_LT((s1->point(t[i]) - y[i]).norm(), 1e-8);
  // Natural ends: f'' = 0 at both ends.
  EXPECT_LT(s1->d2(t.front()).norm(), 1e-9);
  EXPECT_LT(s1->d2(t.back()).norm(), 1e-9);
  // p -> 0: the straight least-squares line (here in y).
  auto s0 = SmoothingSpline::fit(t, y, 1e-12);
  ASSERT_TRUE(s0);
  double st = 0, sy = 0, stt = 0, sty = 0;
  const double nn = static_cast<double>(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    st += t[i];
    sy += y[i].y();
    stt += t[i] * t[i];
    sty += t[i] * y[i].y();
  }
  const double slope = (nn * sty - st * sy) / (nn * stt - st * st), icpt = (sy - slope * st) / nn;
  for (double x : {0.0, 7.3, 24.5}) EXPECT_NEAR(s0->point(x).y(), icpt + slope * x, 1e-5) << x;
  // Continuity of the first derivative at the sites (eq. 9).
  auto sm = SmoothingSpline::fit(t, y, 0.05);
  ASSERT_TRUE(sm);
  for (std::size_t i = 1; i + 1 < t.size(); ++i) {
    const Vec3 left = (sm->point(t[i]) - sm->point(t[i] - 1e-6)) / 1e-6;
    const Vec3 right = (sm->point(t[i] + 1e-6) - sm->point(t[i])) / 1e-6;
    EXPECT_LT((left - right).norm(), 1e-4);
  }
  // Bad input.
  std::string err;
  EXPECT_FALSE(SmoothingSpline::fit(t, y, 0.0, &err));
  EXPECT_NE(err.find("p must be"), std::string::npos);
  EXPECT_FALSE(SmoothingSpline::fit({0, 1}, {Vec3::Zero(), Vec3::Ones()}, 0.5, &err));
  EXPECT_FALSE(SmoothingSpline::fit({0, 1, 1}, {Vec3::Zero(), Vec3::Ones(), Vec3::Ones()}, 0.5, &err));
  EXPECT_NE(err.find("increase"), std::string::npos);
}

TEST(ReconSpline, SmoothingReducesNoiseOnAnArc) {
  const double R = 120;
  std::vector<Vec3> pts, truth;
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0, 0.1);
  for (int i = 0; i < 1000; ++i) {
    const double a = i * 0.25 / R;
    truth.push_back(Vec3(R * std::sin(a), R * (1 - std::cos(a)), 0.05 * i * 0.25));
    pts.push_back(truth.back() + Vec3(n(rng), n(rng), n(rng)));
  }
  for (CurveKind k : {CurveKind::smoothing_spline, CurveKind::bspline}) {
    CurveParams cp;
    cp.kind = k;
    cp.bspline_m = 20;
    std::vector<double> sites;
    auto c = fit_curve(pts, cp, &sites);
    ASSERT_TRUE(c) << to_string(k);
    ASSERT_EQ(sites.size(), pts.size());
    double sq = 0;
    for (std::size_t i = 100; i < 900; ++i) {
      const double t = nearest_parameter(*c, truth[i], sites[i]);
      sq += (c->point(t) - truth[i]).squaredNorm();
    }
    const double rms = std::sqrt(sq / 800);
    EXPECT_LT(rms, 0.05) << to_string(k);  // the noise is 0.17 mm (3D)
    // Curvature: on the noise-free arc exact; with the noise right on average (pointwise the
    // residual noise's curvature is of the order of 1/R here).
    const double kappa_true = 1 / R * std::cos(std::atan(0.05)) * std::cos(std::atan(0.05));
    std::vector<double> clean_sites;
    auto clean = fit_curve(truth, cp, &clean_sites);
    ASSERT_TRUE(clean);
    EXPECT_NEAR(clean->curvature(clean_sites[500]), kappa_true, 0.02 * kappa_true) << to_string(k);
    Vec3 kv = Vec3::Zero();
    for (std::size_t i = 200; i < 800; ++i) {
      const Vec3 d1 = c->d1(sites[i]);
      kv += (c->d2(sites[i]) - c->d2(sites[i]).dot(d1) * d1 / d1.squaredNorm()) / d1.squaredNorm();
    }
    EXPECT_NEAR((kv / 600).norm(), kappa_true, 0.2 * kappa_true) << to_string(k);
    const Stats dev = stats_of(fit_deviation(*c, pts, sites));
    EXPECT_GT(dev.mean, 0.05);
    EXPECT_LT(dev.mean, 0.25);
  }
}

TEST(ReconBSpline, ReproducesASmoothCurveAndItsDerivatives) {
  std::vector<double> t;
  std::vector<Vec3> y;
  for (int i = 0; i <= 400; ++i) {
    t.push_back(i * 0.1);
    y.push_back(Vec3(t.back(), std::sin(t.back() / 6), 0.01 * t.back() * t.back()));
  }
  auto b = BSpline::fit(t, y, 5);
  ASSERT_TRUE(b);
  EXPECT_EQ(b->control_points(), 80);
  for (double x : {1.0, 10.05, 20.0, 39.0}) {
    EXPECT_LT((b->point(x) - Vec3(x, std::sin(x / 6), 0.01 * x * x)).norm(), 1e-4) << x;
    EXPECT_LT((b->d1(x) - Vec3(1, std::cos(x / 6) / 6, 0.02 * x)).norm(), 1e-3) << x;
    EXPECT_LT((b->d2(x) - Vec3(0, -std::sin(x / 6) / 36, 0.02)).norm(), 1e-2) << x;
  }
  std::string err;
  EXPECT_FALSE(BSpline::fit(t, y, 0, &err));
  EXPECT_FALSE(BSpline::fit({0, 1, 2}, {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()}, 1, &err));
}

TEST(ReconLines, FitAndIntersectXY) {
  std::vector<Vec3> pts;
  for (int i = 0; i < 100; ++i) pts.push_back(Vec3(10 + 0.01 * i, -20 + 0.4 * i, 3 + 0.001 * (i % 2)));
  pts.push_back(Vec3(30, 0, 0));  // an outlier
  const auto l = fit_line(pts);
  ASSERT_TRUE(l);
  EXPECT_EQ(l->n, 100);
  EXPECT_LT(l->rms_mm, 0.01);
  // A straight curve along x at y = 1: crosses the line at x = 10 + 0.01 * (21 / 0.4).
  std::vector<Vec3> c;
  for (int i = 0; i < 50; ++i) c.push_back(Vec3(i, 1, 0));
  auto curve = fit_curve(c, CurveParams{});
  ASSERT_TRUE(curve);
  const auto t = intersect_xy(*curve, *l, -5, 20);
  ASSERT_TRUE(t);
  EXPECT_NEAR(curve->point(*t).x(), 10 + 0.01 * (21 / 0.4), 1e-3);
  EXPECT_NEAR(curve->point(*t).y(), 1, 1e-6);
  // A line the curve never crosses.
  Line3 far;
  far.point = Vec3(100, 0, 0);
  far.dir = Vec3::UnitY();
  EXPECT_FALSE(intersect_xy(*curve, far, -5, 20));
}

TEST(ReconEdgeLines, FirstAndLastValidRowsHalfAStepOut) {
  Cloud c = step_cloud(40, 30, 0.0, 0.0, [](int) { return -100.0; });
  for (int i = 0; i < 40; ++i) {
    for (int j = 0; j < 30; ++j) {
      const bool on = i >= 5 + j / 10 && i <= 30;
      c.valid[static_cast<std::size_t>(i * 30 + j)] = on ? 1 : 0;
    }
  }
  const std::vector<Vec3> s = workpiece_edge_points(c, true, 0, 29);
  ASSERT_EQ(s.size(), 30u);
  EXPECT_NEAR(s[0].x(), 0.25 * 5 - 0.125, 1e-12);
  EXPECT_NEAR(s[29].x(), 0.25 * 7 - 0.125, 1e-12);
  const std::vector<Vec3> e = workpiece_edge_points(c, false, 0, 29);
  ASSERT_EQ(e.size(), 30u);
  EXPECT_NEAR(e[3].x(), 0.25 * 30 + 0.125, 1e-12);
}

TEST(ReconTruth, DistanceToPolylineAndEvaluate) {
  const std::vector<Vec3> poly = {Vec3(0, 0, 0), Vec3(10, 0, 0), Vec3(10, 10, 0)};
  EXPECT_NEAR(distance_to_polyline(poly, Vec3(5, 1, 0)), 1, 1e-12);
  EXPECT_NEAR(distance_to_polyline(poly, Vec3(11, 5, 0)), 1, 1e-12);
  EXPECT_NEAR(distance_to_polyline(poly, Vec3(-3, 4, 0)), 5, 1e-12);
  SeamModel m;
  m.joint = config::JointType::v_groove;
  m.path = {PathPoint{0, Vec3(0, 0.1, 0), Vec3::UnitX(), 0}, PathPoint{1, Vec3(1, -0.1, 0), Vec3::UnitX(), 0}};
  m.start = Vec3(0, 0.3, 0);
  m.end = Vec3(10, 10.4, 0);
  m.gap = {GapSample{0, Vec3(0, 0, 0), 1.2}};
  Truth t;
  t.seam = poly;
  t.gap_mm = {1.0, 1.0, 1.0};
  t.start = Vec3::Zero();
  t.end = Vec3(10, 10, 0);
  const Accuracy a = evaluate(m, t);
  EXPECT_NEAR(a.seam_mm.rms, 0.1, 1e-12);
  EXPECT_NEAR(a.start_mm, 0.3, 1e-12);
  EXPECT_NEAR(a.end_mm, 0.4, 1e-12);
  EXPECT_NEAR(a.gap_error_mm.mean, 0.2, 1e-12);
}

// ---- the scan format ----

const char* kIndex = R"(format: seamtrack-scan-1
profile_frame: camera
joint: {type: lap, thickness_mm: 3}
segments:
  - file: segment-000.csv
    profiles: 3
    start_pose: {xyz_mm: [1, 2, 3], rpy_deg: [180, 0, 90]}
    end_pose: {xyz_mm: [1, 12, 3], rpy_deg: [180, 0, 90]}
)";

TEST(ReconScanFormat, IndexParsesAndRoundTrips) {
  ScanIndex idx;
  std::vector<ParseError> errors;
  ASSERT_TRUE(parse_scan_index(kIndex, "scan.yaml", idx, errors)) << (errors.empty() ? "" : errors[0].to_string());
  ASSERT_EQ(idx.segments.size(), 1u);
  EXPECT_EQ(idx.segments[0].profiles, 3);
  EXPECT_EQ(idx.segments[0].file, "segment-000.csv");
  ASSERT_TRUE(idx.joint);
  EXPECT_EQ(idx.joint->type, config::JointType::lap);
  EXPECT_LT((idx.segments[0].end_pose.translation() - Vec3(1, 12, 3)).norm(), 1e-12);
  EXPECT_LT((idx.segments[0].start_pose.linear() - rotation_from_rpy(kPi, 0, kPi / 2)).norm(), 1e-12);
  ScanIndex again;
  ASSERT_TRUE(parse_scan_index(format_scan_index(idx), "again.yaml", again, errors));
  EXPECT_LT((again.segments[0].start_pose.matrix() - idx.segments[0].start_pose.matrix()).norm(), 1e-8);
}

TEST(ReconScanFormat, IndexErrorsNameFileAndLine) {
  auto errors_of = [](const std::string& text) {
    ScanIndex idx;
    std::vector<ParseError> errors;
    EXPECT_FALSE(parse_scan_index(text, "scan.yaml", idx, errors));
    std::string all;
    for (const auto& e : errors) all += e.to_string() + "\n";
    return all;
  };
  std::string t = kIndex;
  t.replace(t.find("[1, 12, 3]"), 10, "[1, 1x2, 3]");
  EXPECT_NE(errors_of(t).find("scan.yaml:8: segments[0].end_pose.xyz_mm[1]: '1x2' is not a finite number"),
            std::string::npos)
      << errors_of(t);
  t = kIndex;
  t.replace(t.find("profiles: 3"), 11, "profiles: 1");
  EXPECT_NE(errors_of(t).find("scan.yaml:6: segments[0].profiles: expected a whole number >= 2"), std::string::npos)
      << errors_of(t);
  t = kIndex;
  t.replace(t.find("seamtrack-scan-1"), 16, "other");
  EXPECT_NE(errors_of(t).find("scan.yaml:1: format: expected 'seamtrack-scan-1'"), std::string::npos) << errors_of(t);
  t = kIndex;
  t.replace(t.find("type: lap"), 9, "type: fillet");
  EXPECT_NE(errors_of(t).find("joint.type: 'fillet' is not one of lap, v_groove"), std::string::npos);
  EXPECT_NE(errors_of("segments: [").find("scan.yaml:"), std::string::npos);
  EXPECT_NE(errors_of("format: seamtrack-scan-1\nsegmnts: []\n").find("scan.yaml:2: segmnts: unknown key"), std::string::npos);
  EXPECT_NE(errors_of("format: seamtrack-scan-1\nsegments:\n  - file: a.csv\n").find("start_pose is required"),
            std::string::npos);
}

TEST(ReconScanFormat, ProfilesCsvParsesAndRoundTrips) {
  std::vector<Profile> p;
  std::vector<ParseError> errors;
  const std::string csv = "profile,column,x_mm,y_mm,z_mm\n0,10,1.5,2,150\n0,11,1.6,2,150.5\r\n# comment\n2,3,0,0,1e2\n";
  ASSERT_TRUE(parse_profiles_csv(csv, "s.csv", 3, p, errors));
  ASSERT_EQ(p.size(), 3u);
  EXPECT_EQ(p[0].points.size(), 2u);
  EXPECT_TRUE(p[1].points.empty());
  EXPECT_EQ(p[2].points[0].column, 3);
  EXPECT_DOUBLE_EQ(p[2].points[0].p.z(), 100);
  std::vector<Profile> q;
  ASSERT_TRUE(parse_profiles_csv(format_profiles_csv(p), "t.csv", 3, q, errors));
  EXPECT_LT((q[0].points[1].p - p[0].points[1].p).norm(), 1e-4);
}

TEST(ReconScanFormat, ProfilesCsvErrorsNameFileAndLine) {
  auto first_error = [](const std::string& csv, int profiles = 2) {
    std::vector<Profile> p;
    std::vector<ParseError> errors;
    EXPECT_FALSE(parse_profiles_csv(csv, "segment-000.csv", profiles, p, errors));
    return errors.empty() ? std::string() : errors[0].to_string();
  };
  const std::string h = "profile,column,x_mm,y_mm,z_mm\n";
  EXPECT_EQ(first_error(h + "0,1,1,2,3\n0,2,1,abc,3\n"), "segment-000.csv:3: y_mm: 'abc' is not a finite number");
  EXPECT_EQ(first_error(h + "0,1,1,2,nan\n"), "segment-000.csv:2: z_mm: 'nan' is not a finite number");
  EXPECT_EQ(first_error(h + "0,1.5,1,2,3\n"), "segment-000.csv:2: column: '1.5' is not a whole number");
  EXPECT_EQ(first_error(h + "0,1,1,2\n"), "segment-000.csv:2: expected 5 fields (profile,column,x_mm,y_mm,z_mm), got 4");
  EXPECT_EQ(first_error(h + "5,1,1,2,3\n"),
            "segment-000.csv:2: profile: 5 is outside 0..1 (scan.yaml gives 2 profiles for this segment)");
  EXPECT_EQ(first_error(h + "0,4,1,2,3\n0,4,1,2,3\n"), "segment-000.csv:3: column: 4 does not increase within profile 0");
  EXPECT_EQ(first_error("x,y,z\n"), "segment-000.csv:1: expected the header 'profile,column,x_mm,y_mm,z_mm', got 'x,y,z'");
  EXPECT_EQ(first_error(""), "segment-000.csv: empty file (expected the header 'profile,column,x_mm,y_mm,z_mm')");
}

}  // namespace
}  // namespace seamtrack::recon
