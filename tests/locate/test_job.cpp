// Job files: loading, and each error path naming the key, weld or file.
#include "seamtrack/job/job.hpp"
#include "seamtrack/locate/locate.hpp"
#include "seamtrack/locate/synth.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <numbers>

namespace {

using namespace seamtrack;
namespace fs = std::filesystem;
constexpr double kDeg = std::numbers::pi / 180.0;

/// A folder with two mesh files (plate.stl, bar.stl) for the job texts below.
const std::string& mesh_dir() {
  static const std::string dir = [] {
    const fs::path d = fs::temp_directory_path() / ("seamtrack_job_test_" + std::to_string(::getpid()));
    fs::create_directories(d);
    EXPECT_EQ(locate::write_mesh((d / "plate.stl").string(), locate::box_mesh({0, 0, 0}, {100, 100, 10})), "");
    EXPECT_EQ(locate::write_mesh((d / "bar.stl").string(), locate::box_mesh({10, 40, 10}, {90, 50, 60})), "");
    std::ofstream((d / "notmesh.txt")) << "x";
    return d.string();
  }();
  return dir;
}

const char* kGood = R"(name: test
model:
  parts:
    - {name: plate, file: plate.stl}
    - {name: bar, file: bar.stl}
welds:
  - name: w1
    part: bar
    joint: fillet
    start_mm: [20, 40, 10]
    end_mm: [80, 40, 10]
    start_posture_rpy_deg: [-135, 0, 0]
    travel_angle_deg: 5
    work_angle_deg: 45
    pitch_mm: 15
    posture_change: {at_mm: [50, 40, 10], travel_angle_deg: 10, work_angle_deg: 40, pitch_mm: 14}
localisation:
  voxel_mm: 2
  min_fitness: 0.7
)";

job::JobLoad parse(const std::string& text) { return job::parse_job(text, "job.yaml", mesh_dir()); }

std::string all_errors(const job::JobLoad& l) {
  std::string s;
  for (const auto& e : l.errors) s += e.to_string() + "\n";
  return s;
}

TEST(JobFile, LoadsEveryKey) {
  const auto l = parse(kGood);
  ASSERT_TRUE(l.ok()) << all_errors(l);
  const job::Job& j = *l.job;
  EXPECT_EQ(j.name, "test");
  ASSERT_EQ(j.parts.size(), 2u);
  EXPECT_EQ(j.reference_part, "plate");  // the first part by default
  EXPECT_EQ(j.parts[1].file, (fs::path(mesh_dir()) / "bar.stl").lexically_normal().string());
  ASSERT_EQ(j.welds.size(), 1u);
  const job::Weld& w = j.welds[0];
  EXPECT_EQ(w.part, "bar");
  EXPECT_EQ(w.joint, config::JointType::fillet);
  EXPECT_TRUE(w.end_mm.isApprox(Vec3(80, 40, 10)));
  EXPECT_TRUE(w.start_posture.isApprox(rotation_from_rpy(-135 * kDeg, 0, 0), 1e-12));
  EXPECT_TRUE(w.scan_direction.isApprox(Vec3::UnitX()));  // default: start toward end
  EXPECT_NEAR(w.travel_angle_rad, 5 * kDeg, 1e-12);
  EXPECT_NEAR(w.work_angle_rad, 45 * kDeg, 1e-12);
  EXPECT_EQ(w.pitch_mm, 15);
  ASSERT_TRUE(w.posture_change);
  EXPECT_NEAR(w.posture_change->work_angle_rad, 40 * kDeg, 1e-12);
  EXPECT_EQ(j.locate.voxel_mm, 2);
  EXPECT_EQ(j.locate.min_fitness, 0.7);
  EXPECT_EQ(j.locate.coarse_voxel_mm, job::LocateParams{}.coarse_voxel_mm);
}

struct Bad {
  const char* from;
  const char* to;
  const char* expect;  // in the messages
};

class JobFileErrors : public ::testing::TestWithParam<Bad> {};

TEST_P(JobFileErrors, NameWhatIsWrong) {
  std::string text = kGood;
  const Bad b = GetParam();
  const auto pos = text.find(b.from);
  ASSERT_NE(pos, std::string::npos) << b.from;
  text.replace(pos, std::string(b.from).size(), b.to);
  const auto l = parse(text);
  EXPECT_FALSE(l.ok());
  EXPECT_NE(all_errors(l).find(b.expect), std::string::npos) << all_errors(l);
}

INSTANTIATE_TEST_SUITE_P(
    All, JobFileErrors,
    ::testing::Values(
        Bad{"file: bar.stl", "file: missing.stl", "model.parts[1].file: "},
        Bad{"file: bar.stl", "file: notmesh.txt", "is not a mesh file"},
        Bad{"{name: bar, file: bar.stl}", "{name: plate, file: bar.stl}", "named twice"},
        Bad{"    part: bar\n", "    part: nosuch\n", "welds[0].part: no part is named 'nosuch'"},
        Bad{"joint: fillet", "joint: weird", "unknown joint type 'weird'"},
        Bad{"end_mm: [80, 40, 10]", "end_mm: [20, 40, 10]", "welds[0].end_mm"},
        Bad{"end_mm: [80, 40, 10]", "end_mm: [80, 40]", "welds[0].end_mm"},
        Bad{"    pitch_mm: 15\n", "", "welds[0].pitch_mm: missing required key"},
        Bad{"travel_angle_deg: 5", "travel_angle_deg: 95", "welds[0].travel_angle_deg"},
        Bad{"at_mm: [50, 40, 10]", "at_mm: [50, 60, 10]", "off the segment"},
        Bad{"    pitch_mm: 15\n", "    pitch_mm: 15\n    colour: red\n", "welds[0].colour: unknown key"},
        Bad{"  voxel_mm: 2\n", "  voxel_mm: 20\n", "coarse_voxel_mm"},
        Bad{"  min_fitness: 0.7\n", "  min_fitness: 2\n", "localisation.min_fitness"},
        Bad{"model:\n", "modle:\n", "modle: unknown key"},
        Bad{"  parts:\n", "  reference_part: bolt\n  parts:\n", "model.reference_part: no part is named 'bolt'"}));

TEST(JobFile, FileLevelErrors) {
  EXPECT_FALSE(parse("").ok());
  EXPECT_FALSE(parse("[1, 2]").ok());
  EXPECT_FALSE(parse("name: [").ok());
  const auto missing = job::load_job("/nonexistent/job.yaml");
  EXPECT_TRUE(missing.unreadable);
  ASSERT_FALSE(missing.errors.empty());
  EXPECT_NE(missing.errors[0].to_string().find("/nonexistent/job.yaml"), std::string::npos);
  const auto no_welds = parse("model:\n  parts:\n    - {name: plate, file: plate.stl}\n");
  EXPECT_NE(all_errors(no_welds).find("welds"), std::string::npos) << all_errors(no_welds);
}

TEST(JobFile, ExampleJobLoads) {
  const auto l = job::load_job(std::string(SEAMTRACK_SOURCE_DIR) + "/config/jobs/panel.yaml");
  ASSERT_TRUE(l.ok()) << all_errors(l);
  EXPECT_EQ(l.job->parts.size(), 4u);
  EXPECT_EQ(l.job->welds.size(), 6u);
}

TEST(LocateBlocks, MeshRoundTripAndSampling) {
  const locate::MeshRead m = locate::read_mesh(mesh_dir() + "/plate.stl");
  ASSERT_TRUE(m.mesh) << m.error;
  EXPECT_NEAR(m.mesh->area_mm2(), 2 * 100 * 100 + 4 * 100 * 10, 1e-6);
  EXPECT_FALSE(locate::read_mesh(mesh_dir() + "/notmesh.txt").mesh);
  EXPECT_FALSE(locate::read_mesh(mesh_dir() + "/none.stl").mesh);
  const locate::OrientedCloud c = locate::sample_mesh(*m.mesh, 2, 1);
  EXPECT_NEAR(static_cast<double>(c.points.size()), 24000.0 / 4, 10);
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const Vec3& p = c.points[i];
    ASSERT_TRUE(p.x() >= -1e-9 && p.x() <= 100 + 1e-9 && p.z() >= -1e-9 && p.z() <= 10 + 1e-9);
    ASSERT_NEAR(c.normals[i].norm(), 1, 1e-9);
  }
  const locate::Cloud v = locate::voxel_down_sample(c.points, 5);
  EXPECT_LT(v.size(), c.points.size());
}

TEST(LocateBlocks, MeasuredCloudFilters) {
  job::LocateParams p;
  p.max_depth_mm = 1000;
  p.voxel_mm = 2;
  p.outlier_radius_mm = 6;
  p.outlier_min_neighbours = 4;
  locate::Cloud c;
  for (int i = 0; i < 50; ++i)
    for (int j = 0; j < 50; ++j) c.emplace_back(i, j, 500);  // a 50 x 50 mm patch, 1 mm apart
  c.emplace_back(0, 0, 1500);                                 // beyond Z_d
  c.emplace_back(0, 0, -5);                                   // behind the camera
  c.emplace_back(200, 200, 600);                              // isolated outlier
  c.emplace_back(std::nan(""), 0, 500);
  locate::FilterStats s;
  const locate::Cloud f = locate::filter_measured(c, p, &s);
  EXPECT_EQ(s.input, 2504u);
  EXPECT_EQ(s.after_pass_through, 2501u);
  EXPECT_EQ(s.after_voxel, 26u * 26u + 1u);
  EXPECT_EQ(s.after_outliers, 26u * 26u);  // Open3D's grid starts half a voxel below the minimum
  EXPECT_EQ(f.size(), 26u * 26u);
  for (const Vec3& q : f) EXPECT_LT(q.x(), 60);
}

TEST(LocateBlocks, WeldsMoveWithTheirPart) {
  const auto l = parse(kGood);
  ASSERT_TRUE(l.ok());
  locate::Result r;
  r.base_T_cad = make_transform(rot_z(0.5), Vec3(100, 200, 0));
  locate::PartResult bar;
  bar.name = "bar";
  bar.base_T_part = r.base_T_cad * make_transform(Mat3::Identity(), Vec3(3, -2, 0));
  r.parts.push_back(bar);
  const auto w = locate::welds_in_base(*l.job, r);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_TRUE(w[0].start_mm.isApprox(bar.base_T_part * Vec3(20, 40, 10)));
  EXPECT_TRUE(w[0].end_mm.isApprox(bar.base_T_part * Vec3(80, 40, 10)));
  EXPECT_TRUE(w[0].start_posture.isApprox(rot_z(0.5) * rotation_from_rpy(-135 * kDeg, 0, 0)));
  ASSERT_TRUE(w[0].posture_change_mm);
  EXPECT_TRUE(w[0].posture_change_mm->isApprox(bar.base_T_part * Vec3(50, 40, 10)));
}

}  // namespace
