// Simulator scenarios: the example files load, units are converted, defaults apply, every
// kind of error is reported as "file:line: key.path: message" (all of a file's errors at
// once), and every key is documented.
#include "seamtrack/config/schema_reader.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/sim/scenario.hpp"
#include "seamtrack/sim/sim_cell.hpp"
#include "test_support.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

using seamtrack::test::joined;
using seamtrack::test::replaced;
using seamtrack::test::sim_cell;

using namespace seamtrack;
using seamtrack::sim::FaultType;
using seamtrack::sim::parse_scenario;
using seamtrack::sim::Scenario;
using seamtrack::sim::ScenarioLoad;
using ::testing::HasSubstr;
using ::testing::StartsWith;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Line numbers of this text are used by the tests below: keep it as it is.
const std::string kBase = R"(seed: 7
duration_s: 20
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 0.5
  thickness_mm: 5
  seam:
    points_mm: [[400, -100, 200], [450, 0, 210], [420, 100, 230]]
imaging:
  spatter: 0.3
  pixel_noise: 3
robot:
  start_offset_mm: [0, 2, 1]
faults:
  - {at_s: 8.0, type: camera_stall}
  - {at_s: 12.0, type: robot_deviation, mm: 5}
  - {at_s: 3, type: camera_stall, duration_s: 0.5}
)";

std::vector<std::string> errors_of(const std::string& text) {
  const ScenarioLoad r = parse_scenario(text, "s.yaml");
  std::vector<std::string> out;
  for (const auto& e : r.errors) out.push_back(e.to_string());
  EXPECT_EQ(r.ok(), out.empty());
  EXPECT_EQ(r.scenario.has_value(), out.empty());
  EXPECT_FALSE(r.unreadable);
  return out;
}

Scenario load_ok(const std::string& text) {
  const ScenarioLoad r = parse_scenario(text, "s.yaml");
  std::vector<std::string> errs;
  for (const auto& e : r.errors) errs.push_back(e.to_string());
  EXPECT_TRUE(r.ok()) << joined(errs);
  return r.scenario.value_or(Scenario{});
}

/// The file has exactly one error: `expected` (the whole "file:line: path: message").
void expect_error(const std::string& text, const std::string& expected) {
  const auto errs = errors_of(text);
  ASSERT_EQ(errs.size(), 1u) << joined(errs);
  EXPECT_EQ(errs[0], expected);
}

/// The file has exactly one error; it starts with `prefix` and contains `part`.
void expect_single_error(const std::string& text, const std::string& prefix,
                         const std::string& part) {
  const auto errs = errors_of(text);
  ASSERT_EQ(errs.size(), 1u) << joined(errs);
  EXPECT_THAT(errs[0], StartsWith(prefix));
  EXPECT_THAT(errs[0], HasSubstr(part));
}

const std::string kMinimal =
    "workpiece:\n"
    "  joint: butt\n"
    "  seam:\n"
    "    points_mm: [[400, -120, 200], [400, 130, 200]]\n";

// ---------------------------------------------------------------------------------------
// Loading.

TEST(SimScenarioLoad, EveryScenarioFileLoadsAndBuildsASimCell) {
  const std::filesystem::path dir =
      std::filesystem::path(SEAMTRACK_SOURCE_DIR) / "config" / "scenarios";
  std::set<std::string> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    if (entry.path().extension() == ".yaml") files.insert(entry.path().string());
  ASSERT_GE(files.size(), 6u);
  const config::CellConfig cell = sim_cell();
  for (const std::string& f : files) {
    SCOPED_TRACE(f);
    const ScenarioLoad r = sim::load_scenario(f);
    std::vector<std::string> errs;
    for (const auto& e : r.errors) errs.push_back(e.to_string());
    EXPECT_FALSE(r.unreadable);
    ASSERT_TRUE(r.ok()) << joined(errs);
    EXPECT_EQ(r.scenario->source_file, f);
    // What loads, the simulator can build.
    hal::ManualClock clock(0);
    std::string err;
    EXPECT_NE(sim::SimCell::create(cell, *r.scenario, clock, err), nullptr) << err;
  }
}

TEST(SimScenarioLoad, TheFaultExampleHasItsValuesInInternalUnits) {
  const ScenarioLoad r =
      sim::load_scenario(std::string(SEAMTRACK_SOURCE_DIR) + "/config/scenarios/v-groove-faults.yaml");
  ASSERT_TRUE(r.ok());
  const Scenario& s = *r.scenario;
  EXPECT_EQ(s.seed, 7u);
  EXPECT_DOUBLE_EQ(s.duration_s, 25);
  EXPECT_EQ(s.workpiece.joint, config::JointType::v_groove);
  EXPECT_NEAR(s.workpiece.groove_angle_rad, 60 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(s.workpiece.root_gap_mm, 1.0);
  EXPECT_DOUBLE_EQ(s.workpiece.thickness_mm, 10);
  ASSERT_EQ(s.workpiece.seam_points_mm.size(), 4u);
  EXPECT_EQ(s.workpiece.seam_points_mm[1], Vec3(425, -30, 204));
  EXPECT_EQ(s.robot.start_offset_mm, Vec3(0, 2, 1));
  ASSERT_EQ(s.faults.size(), 2u);
  EXPECT_EQ(s.faults[0].type, FaultType::camera_stall);
  EXPECT_DOUBLE_EQ(s.faults[0].at_s, 12);
  EXPECT_DOUBLE_EQ(s.faults[0].duration_s, 0);
  EXPECT_EQ(s.faults[1].type, FaultType::robot_deviation);
  EXPECT_DOUBLE_EQ(s.faults[1].at_s, 16);
  EXPECT_DOUBLE_EQ(s.faults[1].mm, 5);
}

TEST(SimScenarioLoad, ConvertsUnitsAndKeepsTheFaultsInFileOrder) {
  const Scenario s = load_ok(replaced(kBase, "groove_angle_deg: 60", "groove_angle_deg: 90"));
  EXPECT_NEAR(s.workpiece.groove_angle_rad, kPi / 2, 1e-12);
  EXPECT_DOUBLE_EQ(s.imaging.spatter, 0.3);
  EXPECT_DOUBLE_EQ(s.imaging.pixel_noise, 3);
  ASSERT_EQ(s.faults.size(), 3u);
  EXPECT_DOUBLE_EQ(s.faults[2].at_s, 3);
  EXPECT_DOUBLE_EQ(s.faults[2].duration_s, 0.5);
  EXPECT_TRUE(s.faults[2].active_at(3.2));
  EXPECT_FALSE(s.faults[2].active_at(3.6));
}

TEST(SimScenarioLoad, MinimalFileGetsTheDocumentedDefaults) {
  const Scenario s = load_ok(kMinimal);
  EXPECT_EQ(s.seed, 1u);
  EXPECT_DOUBLE_EQ(s.duration_s, 20);
  EXPECT_EQ(s.workpiece.joint, config::JointType::butt);
  EXPECT_DOUBLE_EQ(s.workpiece.groove_angle_rad, 0);
  EXPECT_DOUBLE_EQ(s.workpiece.root_gap_mm, 1.0);
  EXPECT_DOUBLE_EQ(s.workpiece.thickness_mm, 5);
  EXPECT_DOUBLE_EQ(s.workpiece.plate_width_mm, 40);
  EXPECT_EQ(s.workpiece.up, Vec3(0, 0, 1));
  EXPECT_DOUBLE_EQ(s.imaging.spatter, 0);
  EXPECT_DOUBLE_EQ(s.imaging.arc_glare, 0);
  EXPECT_DOUBLE_EQ(s.imaging.corrupt_frame_ratio, 0);
  EXPECT_DOUBLE_EQ(s.imaging.pixel_noise, 0);
  EXPECT_DOUBLE_EQ(s.imaging.speckle, 0.1);
  EXPECT_DOUBLE_EQ(s.imaging.reflections, 0);
  EXPECT_DOUBLE_EQ(s.imaging.holes, 0);
  EXPECT_DOUBLE_EQ(s.imaging.jumps, 0);
  EXPECT_DOUBLE_EQ(s.imaging.stripe_width_px, 0);  // 0 = the cell's camera.sim.stripe_width_px
  EXPECT_DOUBLE_EQ(s.imaging.peak_gray, 320);
  EXPECT_DOUBLE_EQ(s.imaging.background_gray, 6);
  EXPECT_EQ(s.robot.start_offset_mm, Vec3::Zero());
  EXPECT_FALSE(s.robot.start_s_mm.has_value());  // before the seam's start (SimCell::start_pose)
  EXPECT_TRUE(s.faults.empty());
  EXPECT_EQ(s.source_file, "s.yaml");
}

TEST(SimScenarioLoad, DefaultsDependOnTheJointType) {
  const Scenario v = load_ok(replaced(kMinimal, "butt", "v_groove"));
  EXPECT_NEAR(v.workpiece.groove_angle_rad, 60 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(v.workpiece.root_gap_mm, 0);
  const Scenario f = load_ok(replaced(kMinimal, "butt", "fillet"));
  EXPECT_NEAR(f.workpiece.groove_angle_rad, 90 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(f.workpiece.root_gap_mm, 0);
  EXPECT_DOUBLE_EQ(f.workpiece.thickness_mm, 0);  // does not apply
  const Scenario l = load_ok(replaced(kMinimal, "butt", "lap"));
  EXPECT_DOUBLE_EQ(l.workpiece.groove_angle_rad, 0);
  EXPECT_DOUBLE_EQ(l.workpiece.thickness_mm, 5);
}

TEST(SimScenarioLoad, BlockStyleListsAndEmptyOptionalSections) {
  const Scenario s = load_ok(
      "seed: 4294967295\n"
      "workpiece:\n"
      "  joint: lap\n"
      "  up: [0, 0, 2]\n"
      "  seam:\n"
      "    points_mm:\n"
      "      - [0, 0, 0]\n"
      "      - [0, 50, 5]\n"
      "      - [10, 100, 5]\n"
      "imaging:\n"
      "robot: {}\n"
      "faults:\n"
      "  - at_s: 1\n"
      "    type: arc_fault\n");
  EXPECT_EQ(s.seed, 4294967295u);
  EXPECT_EQ(s.workpiece.seam_points_mm.size(), 3u);
  EXPECT_EQ(s.workpiece.up, Vec3(0, 0, 2));
  ASSERT_EQ(s.faults.size(), 1u);
  EXPECT_EQ(s.faults[0].type, FaultType::arc_fault);
  EXPECT_TRUE(load_ok(kMinimal + "faults:\n").faults.empty());
  EXPECT_TRUE(load_ok(kMinimal + "faults: []\n").faults.empty());
}

// ---------------------------------------------------------------------------------------
// Errors.

TEST(SimScenarioErrors, BaseFileHasNoErrors) { EXPECT_TRUE(errors_of(kBase).empty()); }

TEST(SimScenarioErrors, UnknownKeySuggestsTheClosestKnownKey) {
  expect_error(replaced(kBase, "seed: 7", "sed: 7"),
               "s.yaml:1: sed: unknown key (did you mean 'seed'?)");
  expect_error(replaced(kBase, "  groove_angle_deg: 60", "  groove_angle: 60"),
               "s.yaml:5: workpiece.groove_angle: unknown key (did you mean 'groove_angle_deg'?)");
  expect_error(replaced(kBase, "  pixel_noise: 3", "  pixel_nose: 3"),
               "s.yaml:12: imaging.pixel_nose: unknown key (did you mean 'pixel_noise'?)");
  // In a list element, and a key of another section.
  expect_error(replaced(kBase, "{at_s: 3, type: camera_stall, duration_s: 0.5}",
                        "{at_s: 3, type: camera_stall, duraton_s: 0.5}"),
               "s.yaml:18: faults[2].duraton_s: unknown key (did you mean 'duration_s'?)");
  expect_error(replaced(kBase, "  pixel_noise: 3", "  pixel_noise: 3\n  seed: 3"),
               "s.yaml:13: imaging.seed: unknown key (did you mean 'seed'?)");
  expect_single_error(replaced(kBase, "  spatter: 0.3", "  colour: red"),
                      "s.yaml:11: imaging.colour: unknown key (expected one of: spatter, ",
                      "background_gray)");
}

TEST(SimScenarioErrors, MissingWorkpieceAndOtherRequiredKeys) {
  const std::string no_workpiece = "seed: 7\nimaging:\n  spatter: 0.3\n";
  expect_error(no_workpiece, "s.yaml: workpiece: missing required key (expected a mapping)");
  expect_error(replaced(kBase, "  joint: v_groove\n", ""),
               "s.yaml:3: workpiece.joint: missing required key (expected one of: v_groove, "
               "fillet, lap, butt)");
  expect_error(replaced(kBase, "    points_mm: [[400, -100, 200], [450, 0, 210], [420, 100, 230]]\n",
                        "    {}\n"),
               "s.yaml:8: workpiece.seam.points_mm: missing required key (expected a list of at "
               "least 2 lists of 3 numbers in mm, -10000 … 10000)");
}

TEST(SimScenarioErrors, WrongType) {
  expect_error(replaced(kBase, "duration_s: 20", "duration_s: twenty"),
               "s.yaml:2: duration_s: expected a number, got 'twenty'");
  expect_error(replaced(kBase, "seed: 7", "seed: 7.5"),
               "s.yaml:1: seed: expected an integer, got '7.5'");
  expect_error(replaced(kBase, "  spatter: 0.3", "  spatter: \"0.3\""),
               "s.yaml:11: imaging.spatter: expected a number, got the string '0.3'");
  expect_error(replaced(kBase, "robot:\n  start_offset_mm: [0, 2, 1]", "robot: [0, 2, 1]"),
               "s.yaml:13: robot: expected a mapping, got a list");
  expect_error(replaced(kBase, "[[400, -100, 200], [450, 0, 210], [420, 100, 230]]", "400"),
               "s.yaml:9: workpiece.seam.points_mm: expected a list of at least 2 lists of 3 "
               "numbers in mm, -10000 … 10000, got '400'");
  expect_error(replaced(kBase, "  start_offset_mm: [0, 2, 1]", "  start_offset_mm: [0, 2]"),
               "s.yaml:14: robot.start_offset_mm: has 2 elements (expected a list of 3 numbers in "
               "mm, -50 … 50)");
}

TEST(SimScenarioErrors, OutOfRange) {
  expect_error(replaced(kBase, "  spatter: 0.3", "  spatter: 2"),
               "s.yaml:11: imaging.spatter: 2 is out of range (expected 0 … 1)");
  expect_error(replaced(kBase, "seed: 7", "seed: -1"),
               "s.yaml:1: seed: -1 is out of range (expected 0 … 4294967295)");
  expect_error(replaced(kBase, "duration_s: 20", "duration_s: 0"),
               "s.yaml:2: duration_s: 0 is out of range (expected 0.1 … 86400)");
  expect_error(replaced(kBase, "  start_offset_mm: [0, 2, 1]", "  start_offset_mm: [0, 60, 1]"),
               "s.yaml:14: robot.start_offset_mm[1]: 60 is out of range (expected -50 … 50)");
  // The groove angle's range depends on the joint.
  expect_error(replaced(kBase, "groove_angle_deg: 60", "groove_angle_deg: 160"),
               "s.yaml:5: workpiece.groove_angle_deg: 160 is out of range for joint type "
               "'v_groove' (expected 20 … 150)");
  expect_error(replaced(kBase, "groove_angle_deg: 60", "groove_angle_deg: 10"),
               "s.yaml:5: workpiece.groove_angle_deg: 10 is out of range (expected 20 … 150 "
               "(v_groove), 30 … 170 (fillet))");
  expect_error(replaced(kBase, "  pixel_noise: 3", "  stripe_width_px: 0.5"),
               "s.yaml:12: imaging.stripe_width_px: 0.5 is out of range (expected 0 (the cell's) "
               "or 1 … 40)");
}

TEST(SimScenarioErrors, NonFiniteNumber) {
  expect_error(replaced(kBase, "duration_s: 20", "duration_s: .inf"),
               "s.yaml:2: duration_s: .inf is not a finite number (expected a finite number, "
               "0.1 … 86400)");
  expect_error(replaced(kBase, "[450, 0, 210]", "[450, .nan, 210]"),
               "s.yaml:9: workpiece.seam.points_mm[1]: y = .nan is not a finite number (expected "
               "a finite number, -10000 … 10000)");
}

TEST(SimScenarioErrors, UnknownJointAndFaultType) {
  expect_error(replaced(kBase, "joint: v_groove", "joint: t_joint"),
               "s.yaml:4: workpiece.joint: unknown joint type 't_joint' (expected one of: "
               "v_groove, fillet, lap, butt)");
  expect_error(replaced(kBase, "type: robot_deviation, mm: 5", "type: meteor"),
               "s.yaml:17: faults[1].type: unknown fault type 'meteor' (expected one of: "
               "camera_stall, camera_disconnect, robot_deviation, robot_link_loss, arc_fault, camera_garbage, thread_stall)");
}

TEST(SimScenarioErrors, FaultElementErrors) {
  expect_error(replaced(kBase, "{at_s: 12.0, type: robot_deviation, mm: 5}",
                        "{at_s: 25, type: robot_deviation, mm: 5}"),
               "s.yaml:17: faults[1].at_s: 25 s is after the end of the run (expected at most "
               "duration_s = 20 s)");
  // Against the default duration too.
  expect_error(replaced(replaced(kBase, "duration_s: 20\n", ""), "at_s: 8.0", "at_s: 21"),
               "s.yaml:15: faults[0].at_s: 21 s is after the end of the run (expected at most "
               "duration_s = 20 s)");
  expect_error(replaced(kBase, "{at_s: 8.0, type: camera_stall}", "{at_s: -1, type: camera_stall}"),
               "s.yaml:16: faults[0].at_s: -1 is out of range (expected 0 … 86400)");
  expect_error(replaced(kBase, "{at_s: 8.0, type: camera_stall}", "{type: camera_stall}"),
               "s.yaml:16: faults[0].at_s: missing required key (expected a number in s, 0 … "
               "86400)");
  expect_error(replaced(kBase, "{at_s: 8.0, type: camera_stall}", "camera_stall"),
               "s.yaml:16: faults[0]: expected a mapping, got 'camera_stall'");
  expect_error(replaced(kBase, "{at_s: 8.0, type: camera_stall}", "{at_s: 8, at_s: 9, type: camera_stall}"),
               "s.yaml:16: faults[0].at_s: duplicate key (first given on line 16)");
  expect_error(kMinimal + "faults: {at_s: 1, type: arc_fault}\n",
               "s.yaml:5: faults: expected a list of mappings, got a mapping");
}

TEST(SimScenarioErrors, DeviationNeedsMmAndOthersRefuseIt) {
  expect_error(replaced(kBase, "type: robot_deviation, mm: 5", "type: robot_deviation"),
               "s.yaml:17: faults[1].mm: missing required key (expected a number in mm, 0.01 … "
               "500, required when type is robot_deviation)");
  expect_error(replaced(kBase, "{at_s: 8.0, type: camera_stall}", "{at_s: 8.0, type: camera_stall, mm: 3}"),
               "s.yaml:16: faults[0].mm: does not apply to fault type 'camera_stall' (expected it "
               "only with type robot_deviation)");
  expect_error(replaced(kBase, "robot_deviation, mm: 5", "robot_deviation, mm: 0"),
               "s.yaml:17: faults[1].mm: 0 is out of range (expected 0.01 … 500)");
}

TEST(SimScenarioErrors, SeamPointErrorsNameThePoint) {
  expect_error(replaced(kBase, "[450, 0, 210]", "[450, 0]"),
               "s.yaml:9: workpiece.seam.points_mm[1]: has 2 elements (expected a list of 3 "
               "numbers in mm, -10000 … 10000)");
  expect_error(replaced(kBase, "[450, 0, 210]", "[450, x, 210]"),
               "s.yaml:9: workpiece.seam.points_mm[1]: expected a number for y, got 'x'");
  expect_error(replaced(kBase, "[450, 0, 210]", "[450, 0, 20000]"),
               "s.yaml:9: workpiece.seam.points_mm[1]: z = 20000 is out of range (expected "
               "-10000 … 10000)");
  expect_error(replaced(kBase, "[450, 0, 210]", "450"),
               "s.yaml:9: workpiece.seam.points_mm[1]: expected a list of 3 numbers in mm, "
               "-10000 … 10000, got '450'");
  // A repeated point, in block style: the element's own line.
  expect_error(replaced(kBase, "    points_mm: [[400, -100, 200], [450, 0, 210], [420, 100, 230]]",
                        "    points_mm:\n      - [400, -100, 200]\n      - [400, -100, 200]"),
               "s.yaml:11: workpiece.seam.points_mm[1]: [400, -100, 200] repeats "
               "workpiece.seam.points_mm[0] (expected consecutive points at least 0.001 mm "
               "apart)");
  expect_single_error(replaced(kBase, "[450, 0, 210]", "[400, -100, 200.0001]"),
                      "s.yaml:9: workpiece.seam.points_mm[1]: [400, -100, 200] is only 0.0001 mm "
                      "from workpiece.seam.points_mm[0]",
                      "(expected consecutive points at least 0.001 mm apart)");
}

TEST(SimScenarioErrors, TooFewSeamPoints) {
  expect_error(replaced(kBase, "[[400, -100, 200], [450, 0, 210], [420, 100, 230]]",
                        "[[400, -100, 200]]"),
               "s.yaml:9: workpiece.seam.points_mm: has 1 element (expected a list of at least 2 "
               "lists of 3 numbers in mm, -10000 … 10000)");
  expect_error(replaced(kBase, "[[400, -100, 200], [450, 0, 210], [420, 100, 230]]", "[]"),
               "s.yaml:9: workpiece.seam.points_mm: has 0 elements (expected a list of at least 2 "
               "lists of 3 numbers in mm, -10000 … 10000)");
}

TEST(SimScenarioErrors, SeamAlongTheUpVector) {
  expect_error(replaced(kBase, "[[400, -100, 200], [450, 0, 210], [420, 100, 230]]",
                        "[[400, -100, 200], [400, -100, 300]]"),
               "s.yaml:9: workpiece.seam.points_mm[1]: the seam from workpiece.seam.points_mm[0] "
               "to here runs along workpiece.up = [0, 0, 1] (expected a seam across the up "
               "vector; the plates' normal is taken from it)");
  expect_error(replaced(kBase, "  thickness_mm: 5", "  thickness_mm: 5\n  up: [0, 0, 0]"),
               "s.yaml:8: workpiece.up: [0, 0, 0] is not a direction (expected a non-zero vector)");
}

TEST(SimScenarioErrors, KeysThatDoNotApplyToTheJoint) {
  expect_error(replaced(replaced(kBase, "joint: v_groove", "joint: butt"), "  root_gap_mm: 0.5\n", ""),
               "s.yaml:5: workpiece.groove_angle_deg: does not apply to joint type 'butt' "
               "(expected it only with v_groove or fillet)");
  const auto errs = errors_of(replaced(kBase, "joint: v_groove", "joint: lap"));
  ASSERT_EQ(errs.size(), 2u) << joined(errs);
  EXPECT_EQ(errs[0], "s.yaml:5: workpiece.groove_angle_deg: does not apply to joint type 'lap' "
                     "(expected it only with v_groove or fillet)");
  EXPECT_EQ(errs[1], "s.yaml:6: workpiece.root_gap_mm: does not apply to joint type 'lap' "
                     "(expected it only with v_groove or butt)");
}

TEST(SimScenarioErrors, KeysThatDoNotApplyAreAllReported) {
  const auto errs = errors_of(replaced(kBase, "joint: v_groove", "joint: fillet"));
  ASSERT_EQ(errs.size(), 2u) << joined(errs);
  EXPECT_EQ(errs[0], "s.yaml:6: workpiece.root_gap_mm: does not apply to joint type 'fillet' "
                     "(expected it only with v_groove or butt)");
  EXPECT_EQ(errs[1], "s.yaml:7: workpiece.thickness_mm: does not apply to joint type 'fillet' "
                     "(expected it only with v_groove, butt or lap)");
}

TEST(SimScenarioErrors, ChecksAcrossKeys) {
  expect_single_error(
      replaced(replaced(kBase, "thickness_mm: 5", "thickness_mm: 50"), "groove_angle_deg: 60",
               "groove_angle_deg: 150"),
      "s.yaml:3: workpiece.plate_width_mm: 40 mm is not wider than the groove's half-width at the "
      "top (expected more than root_gap_mm / 2 + thickness_mm · tan(groove_angle_deg / 2) = ",
      " mm)");
  expect_error(replaced(kMinimal, "  joint: butt\n", "  joint: butt\n  plate_width_mm: 5\n"),
               "s.yaml:3: workpiece.plate_width_mm: 5 mm leaves no room for the feature points "
               "(expected more than 5 mm: they lie that far from the seam)");
  expect_error(replaced(kMinimal, "  joint: butt\n", "  joint: butt\n  root_gap_mm: 10\n"),
               "s.yaml:3: workpiece.root_gap_mm: 10 mm is too wide for a butt joint (expected less "
               "than 10 mm: the feature points lie 5 mm from the seam, beyond half the gap)");
  expect_error(replaced(kBase, "  start_offset_mm: [0, 2, 1]", "  start_s_mm: 1000"),
               "s.yaml:14: robot.start_s_mm: 1000 mm is not before the end of the seam (expected "
               "less than its length, 222.8 mm)");
}

TEST(SimScenarioErrors, DuplicateKey) {
  expect_error("seed: 1\n" + kBase, "s.yaml:2: seed: duplicate key (first given on line 1)");
}

TEST(SimScenarioErrors, YamlSyntaxErrorReportsItsLine) {
  expect_single_error(replaced(kBase, "  spatter: 0.3", "  spatter: [0.3"), "s.yaml:",
                      "YAML syntax error");
  expect_single_error("workpiece:\n  joint: v_groove\n bad: 1\n", "s.yaml:3: YAML syntax error: ",
                      "(expected valid YAML");
}

TEST(SimScenarioErrors, FileLevelProblems) {
  expect_error("", "s.yaml: the file is empty (expected a mapping with at least the section "
                   "workpiece)");
  expect_error("- workpiece\n", "s.yaml:1: the top level is a list (expected a mapping with at "
                                "least the section workpiece)");
  expect_error(kMinimal + "---\n" + kMinimal,
               "s.yaml:5: a second YAML document starts here (expected exactly one document; "
               "remove the '---' separator)");
}

TEST(SimScenarioErrors, AllErrorsOfAFileAreReportedInLineOrder) {
  std::string text = kBase;
  text = replaced(text, "duration_s: 20", "duration_s: -3");                        // 2
  text = replaced(text, "joint: v_groove", "joint: t_joint");                       // 4
  text = replaced(text, "[450, 0, 210]", "[450, .inf, 210]");                       // 9
  text = replaced(text, "  spatter: 0.3", "  spatter: 3");                          // 11
  text = replaced(text, "type: robot_deviation, mm: 5", "type: meteor");            // 17
  text = replaced(text, "type: camera_stall, duration_s: 0.5", "type: camera_stall, mm: 1");  // 18
  const auto errs = errors_of(text);
  ASSERT_EQ(errs.size(), 6u) << joined(errs);
  EXPECT_THAT(errs[0], StartsWith("s.yaml:2: duration_s: "));
  EXPECT_THAT(errs[1], StartsWith("s.yaml:4: workpiece.joint: unknown joint type"));
  EXPECT_THAT(errs[2], StartsWith("s.yaml:9: workpiece.seam.points_mm[1]: y = .inf"));
  EXPECT_THAT(errs[3], StartsWith("s.yaml:11: imaging.spatter: 3 is out of range"));
  EXPECT_THAT(errs[4], StartsWith("s.yaml:17: faults[1].type: unknown fault type 'meteor'"));
  EXPECT_THAT(errs[5], StartsWith("s.yaml:18: faults[2].mm: does not apply"));
}

TEST(SimScenarioErrors, UnreadableFile) {
  const ScenarioLoad r = sim::load_scenario("/nonexistent/seamtrack/scenario.yaml");
  EXPECT_TRUE(r.unreadable);
  EXPECT_FALSE(r.ok());
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_EQ(r.errors[0].to_string(),
            "/nonexistent/seamtrack/scenario.yaml: cannot read the file (No such file or "
            "directory)");
  const ScenarioLoad d = sim::load_scenario(SEAMTRACK_SOURCE_DIR);
  EXPECT_TRUE(d.unreadable);
  ASSERT_FALSE(d.errors.empty());
  EXPECT_THAT(d.errors[0].message, HasSubstr("cannot read the file"));
  // Bad content is not "unreadable".
  EXPECT_FALSE(parse_scenario("workpiece: [", "s.yaml").unreadable);
}

TEST(SimScenarioErrors, NeverThrowsOrHangsOnOddInput) {
  // ",": yaml-cpp 0.7's LoadAll loops forever on it; the reader never calls LoadAll.
  const char* inputs[] = {"",          "~",           "42",          "[1, 2]",
                          ",",         ", a",         "workpiece: ~", "faults: [1, [2]]",
                          "? [a]\n: b\n", "\t\n",     "!!binary x",  "&a [*a]",
                          "workpiece: {seam: {points_mm: *x}}",
                          "workpiece: {joint: lap, seam: {points_mm: [[], [1], ~, {a: 1}]}}"};
  for (const char* in : inputs) {
    SCOPED_TRACE(in);
    ScenarioLoad r;
    EXPECT_NO_THROW(r = parse_scenario(in, "odd.yaml"));
    EXPECT_FALSE(r.ok());
    EXPECT_FALSE(r.errors.empty());
  }
}

// ---------------------------------------------------------------------------------------
// The key table and its documentation.

TEST(SimScenarioDocs, TheKeyTableIsSound) {
  const config::Schema& schema = sim::scenario_schema();
  EXPECT_EQ(schema.file_kind(), "scenario");
  EXPECT_THAT(schema.problems(), ::testing::IsEmpty());
  const config::KeyDoc* faults = schema.find("faults");
  ASSERT_NE(faults, nullptr);
  EXPECT_TRUE(schema.is_sequence(*faults));
  EXPECT_EQ(schema.type_name(*faults), "list of mappings");
  const config::KeyDoc* pts = schema.find("workpiece.seam.points_mm");
  ASSERT_NE(pts, nullptr);
  EXPECT_EQ(schema.min_items(*pts), 2u);
  EXPECT_EQ(schema.type_name(*pts), "list of [3 numbers]");
  EXPECT_THAT(schema.children_of("faults[]"),
              ::testing::ElementsAre("at_s", "type", "duration_s", "mm", "thread"));
}

TEST(SimScenario, ThreadStallNamesItsThread) {
  const std::string base = replaced(kBase, "{at_s: 3, type: camera_stall, duration_s: 0.5}",
                                    "{at_s: 3, type: thread_stall, thread: planner, duration_s: 0.5}");
  const sim::ScenarioLoad ok = sim::parse_scenario(base, "s.yaml");
  ASSERT_TRUE(ok.ok()) << (ok.errors.empty() ? "" : ok.errors[0].to_string());
  const sim::FaultSchedule fs(ok.scenario->faults);
  EXPECT_EQ(fs.stalled_until(sim::StallThread::planner, 2.9), 2.9);
  EXPECT_DOUBLE_EQ(fs.stalled_until(sim::StallThread::planner, 3.1), 3.5);
  EXPECT_EQ(fs.stalled_until(sim::StallThread::motion, 3.1), 3.1);
  expect_error(replaced(base, ", thread: planner", ""),
               "s.yaml:18: faults[2].thread: missing required key (expected one of: capture, extraction, planner, "
               "motion, supervisor, required when type is thread_stall)");
  expect_error(replaced(base, "thread: planner", "thread: welder"),
               "s.yaml:18: faults[2].thread: unknown thread 'welder' (expected one of: capture, extraction, planner, "
               "motion, supervisor)");
  expect_error(replaced(kBase, "{at_s: 3, type: camera_stall, duration_s: 0.5}",
                        "{at_s: 3, type: camera_stall, thread: motion}"),
               "s.yaml:18: faults[2].thread: does not apply to fault type 'camera_stall' (expected it only with type "
               "thread_stall)");
}

TEST(SimScenario, MoreWorkpiecesLoadWithTheirOwnErrorsAndTheSameJoint) {
  const auto ex = sim::load_scenario(std::string(SEAMTRACK_SOURCE_DIR) + "/config/scenarios/fillet-two-seams.yaml");
  ASSERT_TRUE(ex.ok()) << (ex.errors.empty() ? "" : ex.errors[0].to_string());
  ASSERT_EQ(ex.scenario->more_workpieces.size(), 1u);
  EXPECT_EQ(ex.scenario->more_workpieces[0].joint, config::JointType::fillet);
  EXPECT_LT((ex.scenario->more_workpieces[0].seam_points_mm[1] - Vec3(390, 100, 200)).norm(), 1e-12);
  const std::string base =
      "workpiece:\n  joint: fillet\n  seam:\n    points_mm: [[380, -100, 200], [380, 100, 200]]\n"
      "more_workpieces:\n  - joint: fillet\n    seam:\n      points_mm: [[390, -100, 200], [390, 100, 200]]\n";
  ASSERT_TRUE(sim::parse_scenario(base, "s.yaml").ok());
  expect_error(replaced(base, "  - joint: fillet", "  - joint: lap"),
               "s.yaml:6: more_workpieces[0].joint: 'lap' is not the joint of workpiece (expected 'fillet': the "
               "cell's extractor is set for one joint type)");
  expect_single_error(replaced(base, "[[390, -100, 200], [390, 100, 200]]", "[[390, -100, 200]]"),
                      "s.yaml:8: more_workpieces[0].seam.points_mm:", "at least 2");
}

/// The scenario key tables live in docs/simulator.md.
std::string scenario_docs(std::string& which) {
  for (const char* name : {"docs/simulator.md"}) {
    std::ifstream in(std::string(SEAMTRACK_SOURCE_DIR) + "/" + name);
    if (!in.good()) continue;
    std::stringstream ss;
    ss << in.rdbuf();
    // The "## Scenarios" section only: other tables of the page are not key tables.
    const std::string all = ss.str();
    const auto begin = all.find("\n## Scenarios");
    if (begin == std::string::npos) continue;
    const auto end = all.find("\n## ", begin + 1);
    const std::string section = all.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
    if (section.find("| `workpiece.seam.points_mm` |") != std::string::npos) {
      which = name;
      return section;
    }
  }
  return {};
}

TEST(SimScenarioDocs, EveryKeyIsDocumentedWithItsTypeDefaultAndRange) {
  std::string which;
  const std::string docs = scenario_docs(which);
  ASSERT_FALSE(docs.empty())
      << "docs/simulator.md has no scenario key table";
  std::vector<std::string> lines;
  std::istringstream in(docs);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  const config::Schema& schema = sim::scenario_schema();
  std::set<std::string> documented;
  for (const config::KeyDoc& k : schema.keys()) {
    SCOPED_TRACE(k.path);
    const std::string cell = "| `" + k.path + "` |";
    const std::string* row = nullptr;
    for (const std::string& l : lines)
      if (l.rfind(cell, 0) == 0) row = &l;
    ASSERT_NE(row, nullptr) << "no table row for `" << k.path << "` in " << which;
    EXPECT_THAT(*row, HasSubstr("| " + schema.type_name(k) + " |"));
    EXPECT_THAT(*row, HasSubstr(k.default_text()));
    const std::string range = k.range_text();
    if (!range.empty() && range != "finite") {
      EXPECT_THAT(*row, HasSubstr(range));
    }
    documented.insert(cell);
  }
  // And no row for a key that does not exist.
  for (const std::string& l : lines) {
    if (l.rfind("| `", 0) != 0) continue;
    const auto end = l.find("` |");
    if (end == std::string::npos) continue;
    EXPECT_TRUE(documented.count(l.substr(0, end + 3)) != 0) << "documented but unknown: " << l;
  }
}

TEST(SimScenarioDocs, EveryDocumentedKeyIsAccepted) {
  // Every key with its default or a sample value (v_groove and a robot_deviation fault, so
  // every key applies).
  const std::map<std::string, std::string> samples = {
      {"workpiece.joint", "v_groove"},
      {"workpiece.groove_angle_deg", "60"},
      {"workpiece.root_gap_mm", "0.5"},
      {"workpiece.seam.points_mm", "[[400, -100, 200], [450, 0, 210]]"},
      {"more_workpieces[].joint", "v_groove"},
      {"more_workpieces[].groove_angle_deg", "60"},
      {"more_workpieces[].root_gap_mm", "0.5"},
      {"more_workpieces[].seam.points_mm", "[[400, 100, 200], [450, 200, 210]]"},
      {"faults[].at_s", "1"},
      {"faults[].type", "robot_deviation"},
      {"faults[].mm", "2"},
      {"robot.start_s_mm", "0"},
  };
  std::string text;
  std::size_t written = 0;
  for (const config::KeyDoc& k : sim::scenario_schema().keys()) {
    // thread applies to thread_stall only, mm to robot_deviation only: thread is tested in
    // SimScenario.ThreadStallNamesItsThread.
    if (k.path == "faults[].thread") continue;
    std::string path = k.path;
    // A list element's keys: the first one opens the element ("  - "), nested ones indent.
    std::string list_first;
    for (const auto& [list, first] : {std::pair<std::string, std::string>{"faults[].", "at_s"},
                                      std::pair<std::string, std::string>{"more_workpieces[].", "joint"}})
      if (path.rfind(list, 0) == 0) {
        path = path.substr(list.size());
        list_first = first;
      }
    const bool element = !list_first.empty();
    const auto depth = static_cast<std::size_t>(std::count(path.begin(), path.end(), '.'));
    const auto dot = path.rfind('.');
    const std::string leaf = dot == std::string::npos ? path : path.substr(dot + 1);
    const std::string indent = element ? (path == list_first ? "  - " : "    ") + std::string(2 * depth, ' ')
                                       : std::string(2 * depth, ' ');
    text += indent + leaf + ":";
    if (k.type != config::KeyType::mapping) {
      const auto it = samples.find(k.path);
      const std::string value = it != samples.end() ? it->second : k.default_value;
      ASSERT_FALSE(value.empty()) << k.path << " has no default: add a sample value to this test";
      text += " " + value;
      ++written;
    }
    text += "\n";
  }
  const ScenarioLoad r = parse_scenario(text, "all-keys.yaml");
  std::vector<std::string> errs;
  for (const auto& e : r.errors) errs.push_back(e.to_string());
  EXPECT_TRUE(r.ok()) << joined(errs) << "---\n" << text;
  EXPECT_GT(written, 20u);
  ASSERT_TRUE(r.scenario.has_value());
  ASSERT_EQ(r.scenario->faults.size(), 1u);
  EXPECT_DOUBLE_EQ(r.scenario->faults[0].mm, 2);
}

}  // namespace
