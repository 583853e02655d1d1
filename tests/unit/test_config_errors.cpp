// Cell configuration: every kind of error, reported as "file:line: key.path: message", all
// of a file's errors at once.
#include "seamtrack/config/cell_config.hpp"
#include "test_support.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace {

using seamtrack::test::joined;
using seamtrack::test::kMinimalCell;
using seamtrack::test::replaced;

using seamtrack::config::LoadResult;
using seamtrack::config::parse_cell_config;
using ::testing::HasSubstr;
using ::testing::StartsWith;

std::vector<std::string> errors_of(const std::string& text) {
  const LoadResult r = parse_cell_config(text, "t.yaml");
  std::vector<std::string> out;
  for (const auto& e : r.errors) out.push_back(e.to_string());
  EXPECT_EQ(r.ok(), out.empty());
  EXPECT_EQ(r.config.has_value(), out.empty());
  EXPECT_FALSE(r.unreadable);
  return out;
}

/// The file has exactly one error; it starts with `prefix` and contains `part`.
void expect_single_error(const std::string& text, const std::string& prefix,
                         const std::string& part) {
  const auto errs = errors_of(text);
  ASSERT_EQ(errs.size(), 1u) << joined(errs);
  EXPECT_THAT(errs[0], StartsWith(prefix));
  EXPECT_THAT(errs[0], HasSubstr(part));
}

TEST(ConfigErrors, MinimalFileHasNoErrors) { EXPECT_TRUE(errors_of(kMinimalCell).empty()); }

TEST(ConfigErrors, UnknownKeySuggestsTheClosestKnownKey) {
  expect_single_error(replaced(kMinimalCell, "  height_px: 1024\n", "  height_px: 1024\n  frame_rate: 30\n"),
                      "t.yaml:7: camera.frame_rate: ",
                      "unknown key (did you mean 'frame_rate_hz'?)");
  // A typo.
  expect_single_error(replaced(kMinimalCell, "  height_px: 1024\n", "  height_px: 1024\n  exposre_us: 30\n"),
                      "t.yaml:7: camera.exposre_us: ",
                      "unknown key (did you mean 'exposure_us'?)");
  // The wrong unit.
  expect_single_error(
      replaced(kMinimalCell, "  height_px: 1024\n", "  height_px: 1024\n  frame_timeout_s: 0.2\n"),
      "t.yaml:7: camera.frame_timeout_s: ", "did you mean 'frame_timeout_ms'?");
  // A top-level section.
  expect_single_error(kMinimalCell + "safty:\n  max_deviation_mm: 3\n", "t.yaml:20: safty: ",
                      "unknown key (did you mean 'safety'?)");
}

TEST(ConfigErrors, UnknownKeyInTheWrongSectionPointsToIt) {
  expect_single_error(replaced(kMinimalCell, "  backend: sim\nwelder:", "  backend: sim\n  port: 5\nwelder:"),
                      "t.yaml:18: robot.port: ", "did you mean 'robot.");
  expect_single_error(kMinimalCell + "logging:\n  lock_memory: true\n", "t.yaml:21: logging.lock_memory: ",
                      "unknown key (did you mean 'realtime.lock_memory'?)");
}

TEST(ConfigErrors, UnknownKeyWithoutCloseMatchListsTheKnownOnes) {
  expect_single_error(replaced(kMinimalCell, "  name: t\n", "  name: t\n  colour: red\n"),
                      "t.yaml:3: cell.colour: ", "unknown key (expected one of: name, description)");
}

TEST(ConfigErrors, MissingRequiredKey) {
  expect_single_error(replaced(kMinimalCell, "  width_px: 1536\n", ""), "t.yaml:3: camera.width_px: ",
                      "missing required key (expected an integer in px, 16 … 16384)");
  expect_single_error(replaced(kMinimalCell, "fy_px: 3000, ", ""),
                      "t.yaml:8: calibration.intrinsics.fy_px: ", "missing required key");
  expect_single_error(replaced(kMinimalCell, "  backend: sim\nwelder:", "  state_timeout_ms: 20\nwelder:"),
                      "t.yaml:16: robot.backend: ",
                      "missing required key (expected one of: sim, tcp, modbus)");
}

TEST(ConfigErrors, MissingRequiredSectionHasNoLine) {
  expect_single_error(replaced(kMinimalCell, "tracking:\n  travel_speed_mm_s: 10\n", ""),
                      "t.yaml: tracking: ", "missing required key (expected a mapping)");
}

TEST(ConfigErrors, WrongType) {
  expect_single_error(replaced(kMinimalCell, "width_px: 1536", "width_px: wide"),
                      "t.yaml:5: camera.width_px: ", "expected an integer, got 'wide'");
  expect_single_error(replaced(kMinimalCell, "width_px: 1536", "width_px: 1536.5"),
                      "t.yaml:5: camera.width_px: ", "expected an integer, got '1536.5'");
  expect_single_error(replaced(kMinimalCell, "travel_speed_mm_s: 10", "travel_speed_mm_s: fast"),
                      "t.yaml:15: tracking.travel_speed_mm_s: ", "expected a number, got 'fast'");
  expect_single_error(replaced(kMinimalCell, "travel_speed_mm_s: 10", "travel_speed_mm_s: \"10\""),
                      "t.yaml:15: tracking.travel_speed_mm_s: ",
                      "expected a number, got the string '10'");
  expect_single_error(replaced(kMinimalCell, "travel_speed_mm_s: 10", "travel_speed_mm_s: [10]"),
                      "t.yaml:15: tracking.travel_speed_mm_s: ", "expected a number, got a list");
  expect_single_error(replaced(kMinimalCell, "travel_speed_mm_s: 10", "travel_speed_mm_s:"),
                      "t.yaml:15: tracking.travel_speed_mm_s: ", "has no value (expected a number");
  expect_single_error(replaced(kMinimalCell, "joint:\n  type: v_groove\n", "joint: v_groove\n"),
                      "t.yaml:12: joint: ", "expected a mapping, got 'v_groove'");
  expect_single_error(kMinimalCell + "realtime:\n  lock_memory: maybe\n",
                      "t.yaml:21: realtime.lock_memory: ", "expected true or false, got 'maybe'");
  expect_single_error(replaced(kMinimalCell, "xyz_mm: [0, 0, 100]", "xyz_mm: [0, 100]"),
                      "t.yaml:11: calibration.hand_eye.tool_T_camera.xyz_mm: ",
                      "has 2 elements (expected a list of 3 numbers");
  expect_single_error(replaced(kMinimalCell, "rpy_deg: [0, 0, 0]", "rpy_deg: [0, x, 0]"),
                      "t.yaml:11: calibration.hand_eye.tool_T_camera.rpy_deg[1]: ",
                      "expected a number, got 'x'");
}

TEST(ConfigErrors, OutOfRange) {
  expect_single_error(
      replaced(kMinimalCell, "  height_px: 1024\n", "  height_px: 1024\n  frame_rate_hz: 5000\n"),
      "t.yaml:7: camera.frame_rate_hz: ", "5000 is out of range (expected 1 … 1000)");
  expect_single_error(replaced(kMinimalCell, "  travel_speed_mm_s: 10\n",
                               "  travel_speed_mm_s: 10\n  control_rate_hz: 100\n"),
                      "t.yaml:16: tracking.control_rate_hz: ",
                      "100 is out of range (expected 125 … 1000)");
  expect_single_error(replaced(kMinimalCell, "rpy_deg: [0, 0, 0]", "rpy_deg: [0, 0, 400]"),
                      "t.yaml:11: calibration.hand_eye.tool_T_camera.rpy_deg[2]: ",
                      "400 is out of range (expected -360 … 360)");
  expect_single_error(kMinimalCell + "realtime:\n  threads:\n    motion: {priority: 120}\n",
                      "t.yaml:22: realtime.threads.motion.priority: ",
                      "120 is out of range (expected 0 … 99)");
}

TEST(ConfigErrors, NonFiniteNumber) {
  expect_single_error(replaced(kMinimalCell, "travel_speed_mm_s: 10", "travel_speed_mm_s: .nan"),
                      "t.yaml:15: tracking.travel_speed_mm_s: ", ".nan is not a finite number");
  expect_single_error(replaced(kMinimalCell, "d_mm: -63.39", "d_mm: -.inf"),
                      "t.yaml:9: calibration.laser_plane.d_mm: ", "-.inf is not a finite number");
}

TEST(ConfigErrors, UnknownBackend) {
  expect_single_error(replaced(kMinimalCell, "  backend: sim\n  width_px", "  backend: foo\n  width_px"),
                      "t.yaml:4: camera.backend: ",
                      "unknown camera backend 'foo' (expected one of: sim, aravis, v4l2)");
  expect_single_error(replaced(kMinimalCell, "welder:\n  backend: sim", "welder:\n  backend: fronius"),
                      "t.yaml:19: welder.backend: ",
                      "unknown welder backend 'fronius' (expected one of: sim, modbus, socketcan, "
                      "robot_io)");
}

TEST(ConfigErrors, UnknownEnumValue) {
  expect_single_error(replaced(kMinimalCell, "type: v_groove", "type: tee"), "t.yaml:13: joint.type: ",
                      "unknown joint type 'tee' (expected one of: v_groove, fillet, lap, butt)");
  expect_single_error(
      replaced(kMinimalCell, "  height_px: 1024\n", "  height_px: 1024\n  trigger: software\n"),
      "t.yaml:7: camera.trigger: ", "(expected one of: free_run, hardware)");
  expect_single_error(kMinimalCell + "logging: {level: verbose}\n", "t.yaml:20: logging.level: ",
                      "(expected one of: trace, debug, info, warn, error, critical, off)");
  expect_single_error(
      replaced(kMinimalCell, "  height_px: 1024\n",
               "  height_px: 1024\n  aravis:\n    device_id: cam\n    pixel_format: Mono9\n"),
      "t.yaml:9: camera.aravis.pixel_format: ",
      "unknown aravis pixel format 'Mono9' (expected one of: Mono8, Mono10, Mono12, Mono16)");
}

TEST(ConfigErrors, YamlSyntaxErrorReportsItsLine) {
  const auto errs = errors_of(replaced(kMinimalCell, "  height_px: 1024\n", "  height_px: 1024\n bad: 1\n"));
  ASSERT_EQ(errs.size(), 1u) << joined(errs);
  EXPECT_THAT(errs[0], StartsWith("t.yaml:7: YAML syntax error"));
  const auto errs2 = errors_of(replaced(kMinimalCell, "[0, 0, 100]", "[0, 0, 100"));
  ASSERT_EQ(errs2.size(), 1u) << joined(errs2);
  EXPECT_THAT(errs2[0], StartsWith("t.yaml:"));
  EXPECT_THAT(errs2[0], HasSubstr("YAML syntax error"));
}

TEST(ConfigErrors, EmptyFileAndWrongTopLevel) {
  expect_single_error("", "t.yaml: ", "the file is empty (expected a mapping with the sections cell");
  expect_single_error("# nothing\n", "t.yaml: ", "the file is empty");
  expect_single_error("- cell\n- camera\n", "t.yaml:1: ", "the top level is a list");
  expect_single_error(kMinimalCell + "---\ncell: {name: b}\n", "t.yaml:20: ",
                      "a second YAML document starts here");
  // yaml-cpp 0.7 would loop forever on this in YAML::LoadAll (issue #1040).
  expect_single_error(",\ncell: {name: b}\n", "t.yaml:", "(expected");
}

TEST(ConfigErrors, AllErrorsOfAFileAreReportedInLineOrder) {
  std::string text = replaced(kMinimalCell, "  backend: sim\n  width_px", "  backend: foo\n  width_px");
  text = replaced(text, "  height_px: 1024\n", "  height_px: 1024\n  frame_rate: 30\n");
  text = replaced(text, "fx_px: 3000", "fx_px: -1");
  text = replaced(text, "type: v_groove", "type: tee");
  text = replaced(text, "tracking:\n  travel_speed_mm_s: 10\n", "tracking:\n  speed: 10\n");
  text += "realtime:\n  threads:\n    gpu: {priority: 1}\n";
  const auto errs = errors_of(text);
  ASSERT_EQ(errs.size(), 7u) << joined(errs);
  EXPECT_THAT(errs[0], StartsWith("t.yaml:4: camera.backend: unknown camera backend 'foo'"));
  EXPECT_THAT(errs[1], StartsWith("t.yaml:7: camera.frame_rate: unknown key"));
  EXPECT_THAT(errs[2], StartsWith("t.yaml:9: calibration.intrinsics.fx_px: -1 is out of range"));
  EXPECT_THAT(errs[3], StartsWith("t.yaml:14: joint.type: unknown joint type 'tee'"));
  EXPECT_THAT(errs[4], StartsWith("t.yaml:15: tracking.travel_speed_mm_s: missing required key"));
  EXPECT_THAT(errs[5], StartsWith("t.yaml:16: tracking.speed: unknown key"));
  EXPECT_THAT(errs[6], StartsWith("t.yaml:23: realtime.threads.gpu: unknown key"));
}

TEST(ConfigErrors, DuplicateKey) {
  expect_single_error(replaced(kMinimalCell, "  name: t\n", "  name: t\n  name: u\n"),
                      "t.yaml:3: cell.name: ", "duplicate key (first given on line 2)");
}

TEST(ConfigErrors, RoiMustFitInsideTheSensor) {
  expect_single_error(
      replaced(kMinimalCell, "  height_px: 1024\n",
               "  height_px: 1024\n  roi: {x_px: 100, y_px: 0, width_px: 1500, height_px: 400}\n"),
      "t.yaml:7: camera.roi.width_px: ",
      "x_px + width_px = 1600 is outside the sensor (expected at most camera.width_px = 1536)");
  expect_single_error(replaced(kMinimalCell, "  height_px: 1024\n", "  height_px: 1024\n  roi: {x_px: 0, height_px: 100}\n"),
                      "t.yaml:7: camera.roi.width_px: ", "missing required key");
}

TEST(ConfigErrors, CrossChecks) {
  expect_single_error(replaced(kMinimalCell, "cx_px: 768", "cx_px: 2000"),
                      "t.yaml:8: calibration.intrinsics.cx_px: ",
                      "2000 is outside the sensor (expected 0 … camera.width_px = 1536)");
  expect_single_error(
      replaced(kMinimalCell, "  height_px: 1024\n", "  height_px: 1024\n  frame_timeout_ms: 20\n"),
      "t.yaml:7: camera.frame_timeout_ms: ",
      "20 ms is not longer than one frame period (expected more than 1000 / frame_rate_hz = "
      "33.33 ms)");
  expect_single_error(replaced(kMinimalCell, "travel_speed_mm_s: 10", "travel_speed_mm_s: 300"),
                      "t.yaml:15: tracking.travel_speed_mm_s: ",
                      "(expected at most robot.max_linear_speed_mm_s = 100)");
  expect_single_error(kMinimalCell + "safety: {camera_timeout_ms: 20}\n",
                      "t.yaml:20: safety.camera_timeout_ms: ",
                      "is not longer than one frame period");
}

TEST(ConfigErrors, LaserPlaneWithZeroNormal) {
  expect_single_error(replaced(kMinimalCell, "{a: 0, b: 0.906308, c: 0.422618, d_mm: -63.39}",
                               "{a: 0, b: 0, c: 0, d_mm: -63.39}"),
                      "t.yaml:9: calibration.laser_plane: ",
                      "the normal (a, b, c) = (0, 0, 0) is zero (expected a non-zero normal)");
  expect_single_error(replaced(kMinimalCell, "d_mm: -63.39", "d_mm: 0"),
                      "t.yaml:9: calibration.laser_plane.d_mm: ", "from the camera centre");
}

TEST(ConfigErrors, CoefficientOfAnotherDistortionModel) {
  expect_single_error(replaced(kMinimalCell, "  laser_plane:",
                               "  distortion: {model: division, k: -0.2, k1: 0.1}\n  laser_plane:"),
                      "t.yaml:9: calibration.distortion.k1: ",
                      "does not apply to distortion model 'division'");
}

// safety.max_invalid_frames (a count of frames) became safety.max_invalid_ms (issue 21): the old
// key is refused with the new one's name and how to convert it.
TEST(ConfigErrors, TheOldFrameCountOfInvalidFramesNamesItsReplacement) {
  const auto errs = errors_of(kMinimalCell + std::string("safety:\n  max_invalid_frames: 10\n"));
  ASSERT_FALSE(errs.empty());
  EXPECT_THAT(errs[0], HasSubstr("safety.max_invalid_frames: is now safety.max_invalid_ms"));
  EXPECT_THAT(errs[0], HasSubstr("10 frames at 30 frames/s = 333 ms"));
}

TEST(ConfigErrors, GrooveAngleForAJointWithoutOne) {
  expect_single_error(replaced(kMinimalCell, "type: v_groove", "type: lap\n  groove_angle_deg: 45"),
                      "t.yaml:14: joint.groove_angle_deg: ", "does not apply to joint type 'lap'");
}

TEST(ConfigErrors, SelectedBackendNeedsItsSubMapping) {
  expect_single_error(replaced(kMinimalCell, "  backend: sim\n  width_px", "  backend: aravis\n  width_px"),
                      "t.yaml:3: camera.aravis: ",
                      "missing required key (expected a mapping, required when camera.backend is "
                      "aravis)");
  expect_single_error(replaced(kMinimalCell, "robot:\n  backend: sim", "robot:\n  backend: tcp\n  tcp: {port: 30003}"),
                      "t.yaml:18: robot.tcp.host: ", "missing required key");
}

TEST(ConfigErrors, SubMappingsOfOtherBackendsAreValidated) {
  expect_single_error(
      replaced(kMinimalCell, "  height_px: 1024\n", "  height_px: 1024\n  v4l2: {device: video0}\n"),
      "t.yaml:7: camera.v4l2.device: ", "'video0' is not an absolute path");
  expect_single_error(
      replaced(kMinimalCell, "robot:\n  backend: sim", "robot:\n  backend: sim\n  tcp: {host: 'a b', port: 1}"),
      "t.yaml:18: robot.tcp.host: ", "is not a host name or IP address");
}

TEST(ConfigErrors, InvalidNames) {
  expect_single_error(replaced(kMinimalCell, "name: t", "name: cell 3"), "t.yaml:2: cell.name: ",
                      "is not a valid cell name");
  expect_single_error(replaced(kMinimalCell, "name: t", "name: \"\""), "t.yaml:2: cell.name: ",
                      "is empty (expected a string)");
}

TEST(ConfigErrors, ToStringFormat) {
  seamtrack::config::ConfigError e{"cell.yaml", 12, "camera.frame_rate_hz", "bad (expected good)"};
  EXPECT_EQ(e.to_string(), "cell.yaml:12: camera.frame_rate_hz: bad (expected good)");
  e.line = 0;
  EXPECT_EQ(e.to_string(), "cell.yaml: camera.frame_rate_hz: bad (expected good)");
  e.key_path.clear();
  EXPECT_EQ(e.to_string(), "cell.yaml: bad (expected good)");
}

}  // namespace

TEST(ConfigErrors, AutoExposureShortestLongerThanTheExposure) {
  const auto errs = errors_of(replaced(kMinimalCell, "  height_px: 1024\n",
                                       "  height_px: 1024\n  exposure_us: 300\n"
                                       "  auto_exposure: {enabled: true, min_exposure_us: 400}\n"));
  ASSERT_EQ(errs.size(), 1u) << joined(errs);
  EXPECT_THAT(errs[0], HasSubstr("camera.auto_exposure.min_exposure_us: 400 us is longer than camera.exposure_us = 300 us"));
}
