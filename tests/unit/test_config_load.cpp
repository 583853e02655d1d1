// Cell configuration: example files, defaults, unit conversion, derived calibration objects.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/config/schema_reader.hpp"
#include "test_support.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

namespace {

using seamtrack::test::joined;
using seamtrack::test::kMinimalCell;
using seamtrack::test::replaced;

using seamtrack::config::CellConfig;
using seamtrack::config::LoadResult;
using seamtrack::config::parse_cell_config;
using ::testing::HasSubstr;
namespace cfg = seamtrack::config;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

std::string all_errors(const LoadResult& r) {
  std::string s;
  for (const auto& e : r.errors) s += e.to_string() + "\n";
  return s;
}

CellConfig load_ok(const std::string& text) {
  const LoadResult r = parse_cell_config(text, "t.yaml");
  EXPECT_TRUE(r.ok()) << all_errors(r);
  EXPECT_TRUE(r.errors.empty());
  return r.config.value_or(CellConfig{});
}

TEST(ConfigLoad, EveryExampleConfigLoadsWithoutErrors) {
  const std::filesystem::path dir = std::filesystem::path(SEAMTRACK_SOURCE_DIR) / "config";
  std::set<std::string> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    if (entry.path().extension() == ".yaml") files.insert(entry.path().string());
  ASSERT_GE(files.size(), 2u) << "expected at least sim-cell.yaml and example-aravis-tcp.yaml";
  for (const std::string& f : files) {
    SCOPED_TRACE(f);
    const LoadResult r = cfg::load_cell_config(f);
    EXPECT_FALSE(r.unreadable);
    EXPECT_TRUE(r.ok()) << all_errors(r);
    ASSERT_TRUE(r.config.has_value());
    EXPECT_EQ(r.config->source_file, f);
    EXPECT_FALSE(cfg::summary(*r.config).empty());
  }
}

TEST(ConfigLoad, SimCellSummaryIsOneLine) {
  const LoadResult r =
      cfg::load_cell_config(std::string(SEAMTRACK_SOURCE_DIR) + "/config/sim-cell.yaml");
  ASSERT_TRUE(r.ok()) << all_errors(r);
  EXPECT_EQ(cfg::summary(*r.config),
            "cell 'sim-cell-1': camera sim 1536x1024 @ 30 Hz, robot sim, welder sim, joint "
            "v_groove");
}

TEST(ConfigLoad, HardwareExampleHasItsBackends) {
  const LoadResult r =
      cfg::load_cell_config(std::string(SEAMTRACK_SOURCE_DIR) + "/config/example-aravis-tcp.yaml");
  ASSERT_TRUE(r.ok()) << all_errors(r);
  const CellConfig& c = *r.config;
  EXPECT_EQ(c.camera.backend, cfg::CameraBackend::aravis);
  EXPECT_EQ(c.camera.width_px, 2592);
  EXPECT_EQ(c.camera.height_px, 2048);
  ASSERT_TRUE(c.camera.aravis.has_value());
  EXPECT_FALSE(c.camera.aravis->device_id.empty());
  EXPECT_EQ(c.robot.backend, cfg::RobotBackend::tcp);
  ASSERT_TRUE(c.robot.tcp.has_value());
  EXPECT_EQ(c.welder.backend, cfg::WelderBackend::modbus);
  ASSERT_TRUE(c.welder.modbus.has_value());
  EXPECT_EQ(c.realtime.policy, cfg::RealtimePolicy::enforce);
  EXPECT_THAT(cfg::summary(c), HasSubstr("camera aravis 2592x2048"));
}

TEST(ConfigLoad, MinimalFileGetsTheDocumentedDefaults) {
  const CellConfig c = load_ok(kMinimalCell);
  EXPECT_EQ(c.cell.name, "t");
  EXPECT_EQ(c.cell.description, "");
  // camera
  EXPECT_EQ(c.camera.roi.x_px, 0);
  EXPECT_EQ(c.camera.roi.y_px, 0);
  EXPECT_EQ(c.camera.roi.width_px, 1536);
  EXPECT_EQ(c.camera.roi.height_px, 1024);
  EXPECT_DOUBLE_EQ(c.camera.exposure_s, 500e-6);
  EXPECT_DOUBLE_EQ(c.camera.frame_rate_hz, 30);
  EXPECT_DOUBLE_EQ(c.camera.frame_timeout_s, 0.2);
  EXPECT_EQ(c.camera.trigger, cfg::TriggerMode::free_run);
  EXPECT_EQ(c.camera.buffer_count, 8);
  ASSERT_TRUE(c.camera.sim.has_value());  // selected backend, filled with its defaults
  EXPECT_DOUBLE_EQ(c.camera.sim->stripe_width_px, 5);
  EXPECT_FALSE(c.camera.aravis.has_value());
  EXPECT_FALSE(c.camera.v4l2.has_value());
  // calibration
  EXPECT_EQ(c.calibration.distortion.model, seamtrack::DistortionModel::none);
  // joint
  EXPECT_NEAR(c.joint.groove_angle_rad, 60 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(c.joint.root_gap_mm, 0);
  EXPECT_DOUBLE_EQ(c.joint.thickness_mm, 10);
  // tracking (the papers' values)
  EXPECT_DOUBLE_EQ(c.tracking.look_ahead_mm, 50);
  EXPECT_DOUBLE_EQ(c.tracking.downsample_distance_mm, 1);
  EXPECT_EQ(c.tracking.pauta_window, 20);
  EXPECT_DOUBLE_EQ(c.tracking.pauta_k_sigma, 2);
  EXPECT_EQ(c.tracking.fit_neighbours, 5);
  EXPECT_DOUBLE_EQ(c.tracking.control_rate_hz, 250);
  EXPECT_EQ(c.tracking.extraction, cfg::ExtractionMethod::barycentre);
  // robot, welder
  ASSERT_TRUE(c.robot.sim.has_value());
  EXPECT_DOUBLE_EQ(c.robot.sim->state_rate_hz, 125);
  EXPECT_FALSE(c.robot.tcp.has_value());
  ASSERT_TRUE(c.welder.sim.has_value());
  EXPECT_DOUBLE_EQ(c.welder.sim->arc_off_delay_s, 0.010);
  // safety, realtime, logging, control
  EXPECT_DOUBLE_EQ(c.safety.camera_timeout_s, 0.1);
  EXPECT_DOUBLE_EQ(c.safety.max_invalid_s, 0.333);
  EXPECT_EQ(c.realtime.policy, cfg::RealtimePolicy::warn);
  EXPECT_TRUE(c.realtime.lock_memory);
  EXPECT_EQ(c.realtime.supervisor.priority, 90);
  EXPECT_EQ(c.realtime.motion.cpu, -1);
  EXPECT_EQ(c.logging.level, cfg::LogLevel::info);
  EXPECT_DOUBLE_EQ(c.logging.rate_limit_s, 1.0);
  EXPECT_FALSE(c.logging.file.has_value());
  EXPECT_EQ(c.control.socket_path, "/run/seamtrack/seamtrackd.sock");
}

TEST(ConfigLoad, ConvertsUnitsToInternalUnits) {
  std::string text = kMinimalCell;
  text = replaced(text, "  height_px: 1024\n",
                  "  height_px: 1024\n  exposure_us: 250\n  frame_timeout_ms: 150\n");
  text = replaced(text, "  type: v_groove\n", "  type: v_groove\n  groove_angle_deg: 70\n");
  text = replaced(text, "  travel_speed_mm_s: 10\n",
                  "  travel_speed_mm_s: 10\n  travel_angle_deg: 15\n  work_angle_deg: -30\n");
  text = replaced(text, "  backend: sim\nwelder:",
                  "  backend: sim\n  state_timeout_ms: 30\n  max_angular_speed_deg_s: 90\n"
                  "  sim: {lag_ms: 12}\nwelder:");
  text += "safety:\n  max_deviation_deg: 3\n  heartbeat_timeout_ms: 250\n";
  text += "logging:\n  rate_limit_ms: 2500\n";
  const CellConfig c = load_ok(text);
  EXPECT_DOUBLE_EQ(c.camera.exposure_s, 250e-6);
  EXPECT_DOUBLE_EQ(c.camera.frame_timeout_s, 0.150);
  EXPECT_NEAR(c.joint.groove_angle_rad, 70 * kDeg, 1e-12);
  EXPECT_NEAR(c.tracking.travel_angle_rad, 15 * kDeg, 1e-12);
  EXPECT_NEAR(c.tracking.work_angle_rad, -30 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(c.robot.state_timeout_s, 0.030);
  EXPECT_NEAR(c.robot.max_angular_speed_rad_s, kPi / 2, 1e-12);
  ASSERT_TRUE(c.robot.sim.has_value());
  EXPECT_DOUBLE_EQ(c.robot.sim->lag_s, 0.012);
  EXPECT_NEAR(c.safety.max_deviation_rad, 3 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(c.safety.heartbeat_timeout_s, 0.25);
  EXPECT_DOUBLE_EQ(c.logging.rate_limit_s, 2.5);
}

TEST(ConfigLoad, BuildsCalibrationObjects) {
  std::string text = replaced(kMinimalCell, "{a: 0, b: 0.906308, c: 0.422618, d_mm: -63.39}",
                              "{a: 0, b: 0, c: 2, d_mm: -300}");
  text = replaced(text, "{xyz_mm: [0, 0, 100], rpy_deg: [0, 0, 0]}",
                  "{xyz_mm: [10, -20, 130], rpy_deg: [0, 0, 90]}");
  text = replaced(text, "  laser_plane:",
                  "  distortion: {model: brown, k1: -0.1, k2: 0.05, p1: 0.001, p2: -0.002, k3: "
                  "0.01}\n  laser_plane:");
  const CellConfig c = load_ok(text);
  const auto& cal = c.calibration;
  EXPECT_DOUBLE_EQ(cal.intrinsics.fx_px, 3000);
  EXPECT_DOUBLE_EQ(cal.intrinsics.cy_px, 512);
  EXPECT_EQ(cal.distortion.model, seamtrack::DistortionModel::brown);
  EXPECT_DOUBLE_EQ(cal.distortion.k1, -0.1);
  EXPECT_DOUBLE_EQ(cal.distortion.p2, -0.002);
  EXPECT_DOUBLE_EQ(cal.distortion.k3, 0.01);
  // Normalised: unit normal, d scaled with it.
  EXPECT_NEAR(cal.laser_plane.normal.z(), 1.0, 1e-12);
  EXPECT_NEAR(cal.laser_plane.normal.norm(), 1.0, 1e-12);
  EXPECT_NEAR(cal.laser_plane.d_mm, -150.0, 1e-12);
  // R = Rz(90 deg): the camera's x axis is the tool's y axis.
  const seamtrack::Vec3 x_in_tool = cal.tool_T_camera.linear() * seamtrack::Vec3::UnitX();
  EXPECT_NEAR(x_in_tool.x(), 0.0, 1e-12);
  EXPECT_NEAR(x_in_tool.y(), 1.0, 1e-12);
  EXPECT_NEAR(cal.tool_T_camera.translation().x(), 10.0, 1e-12);
  EXPECT_NEAR(cal.tool_T_camera.translation().y(), -20.0, 1e-12);
  EXPECT_NEAR(cal.tool_T_camera.translation().z(), 130.0, 1e-12);
  EXPECT_NEAR(cal.tool_T_camera_xyzrpy.rz_rad, kPi / 2, 1e-12);
  EXPECT_DOUBLE_EQ(cal.sensor_model().camera().intrinsics().fx_px, 3000);
}

TEST(ConfigLoad, DivisionDistortionModel) {
  const std::string text = replaced(kMinimalCell, "  laser_plane:",
                                    "  distortion: {model: division, k: -0.25}\n  laser_plane:");
  const CellConfig c = load_ok(text);
  EXPECT_EQ(c.calibration.distortion.model, seamtrack::DistortionModel::division);
  EXPECT_DOUBLE_EQ(c.calibration.distortion.k, -0.25);
}

TEST(ConfigLoad, AcceptsBothSensorResolutionsAndAnRoi) {
  std::string text = replaced(kMinimalCell, "  width_px: 1536\n  height_px: 1024\n",
                              "  width_px: 2592\n  height_px: 2048\n"
                              "  roi: {x_px: 100, y_px: 600, width_px: 2492, height_px: 800}\n");
  const CellConfig c = load_ok(text);
  EXPECT_EQ(c.camera.width_px, 2592);
  EXPECT_EQ(c.camera.height_px, 2048);
  EXPECT_EQ(c.camera.roi.x_px, 100);
  EXPECT_EQ(c.camera.roi.y_px, 600);
  EXPECT_EQ(c.camera.roi.width_px, 2492);
  EXPECT_EQ(c.camera.roi.height_px, 800);
  EXPECT_THAT(cfg::summary(c), HasSubstr("2592x2048"));
}

TEST(ConfigLoad, GrooveAngleDefaultsDependOnTheJointType) {
  const CellConfig fillet = load_ok(replaced(kMinimalCell, "type: v_groove", "type: fillet"));
  EXPECT_NEAR(fillet.joint.groove_angle_rad, 90 * kDeg, 1e-12);
  EXPECT_EQ(cfg::default_groove_angle_deg(cfg::JointType::fillet), 90.0);
  const CellConfig lap = load_ok(replaced(kMinimalCell, "type: v_groove", "type: lap"));
  EXPECT_EQ(lap.joint.type, cfg::JointType::lap);
  EXPECT_DOUBLE_EQ(lap.joint.groove_angle_rad, 0.0);
  EXPECT_FALSE(cfg::default_groove_angle_deg(cfg::JointType::butt).has_value());
}

TEST(ConfigLoad, SubMappingsOfOtherBackendsAreKeptAndLoaded) {
  // An integrator keeps the aravis settings while testing with the simulator.
  const std::string text = replaced(
      kMinimalCell, "  height_px: 1024\n",
      "  height_px: 1024\n  aravis: {device_id: Basler-1, pixel_format: Mono12}\n"
      "  v4l2: {}\n");
  const CellConfig c = load_ok(text);
  EXPECT_EQ(c.camera.backend, cfg::CameraBackend::sim);
  ASSERT_TRUE(c.camera.aravis.has_value());
  EXPECT_EQ(c.camera.aravis->device_id, "Basler-1");
  EXPECT_EQ(c.camera.aravis->pixel_format, cfg::AravisPixelFormat::mono12);
  EXPECT_EQ(c.camera.aravis->packet_size_bytes, 0);
  EXPECT_TRUE(c.camera.aravis->packet_resend);
  ASSERT_TRUE(c.camera.v4l2.has_value());
  EXPECT_EQ(c.camera.v4l2->device, "/dev/video0");
  EXPECT_EQ(c.camera.v4l2->pixel_format, cfg::V4l2PixelFormat::grey);
}

TEST(ConfigLoad, OptionalWelderInputsAndLogFile) {
  std::string text = replaced(kMinimalCell, "welder:\n  backend: sim\n",
                              "welder:\n  backend: modbus\n"
                              "  modbus: {host: 127.0.0.1, arc_on_coil: 4}\n"
                              "logging: {file: /tmp/seamtrack-test.log, level: debug}\n");
  const CellConfig c = load_ok(text);
  ASSERT_TRUE(c.welder.modbus.has_value());
  EXPECT_EQ(c.welder.modbus->host, "127.0.0.1");
  EXPECT_EQ(c.welder.modbus->port, 502);
  EXPECT_EQ(c.welder.modbus->unit_id, 1);
  EXPECT_EQ(c.welder.modbus->arc_on_coil, 4);
  EXPECT_FALSE(c.welder.modbus->arc_fault_input.has_value());
  EXPECT_FALSE(c.welder.sim.has_value());
  ASSERT_TRUE(c.logging.file.has_value());
  EXPECT_EQ(*c.logging.file, "/tmp/seamtrack-test.log");
  EXPECT_EQ(c.logging.level, cfg::LogLevel::debug);
}

TEST(ConfigLoad, EmptyOptionalSectionsMeanDefaults) {
  const CellConfig c = load_ok(kMinimalCell + "safety:\nrealtime:\n  threads:\nlogging: {}\n");
  EXPECT_DOUBLE_EQ(c.safety.robot_state_timeout_s, 0.1);
  EXPECT_EQ(c.realtime.capture.priority, 70);
}

TEST(ConfigLoad, MissingFileIsUnreadable) {
  const LoadResult r = cfg::load_cell_config("/nonexistent/seamtrack/cell.yaml");
  EXPECT_TRUE(r.unreadable);
  EXPECT_FALSE(r.ok());
  EXPECT_FALSE(r.config.has_value());
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_EQ(r.errors[0].file, "/nonexistent/seamtrack/cell.yaml");
  EXPECT_EQ(r.errors[0].line, 0);
  EXPECT_EQ(r.errors[0].to_string(),
            "/nonexistent/seamtrack/cell.yaml: cannot read the file (No such file or directory)");
}

TEST(ConfigLoad, DirectoryIsUnreadable) {
  const LoadResult r = cfg::load_cell_config(SEAMTRACK_SOURCE_DIR);
  EXPECT_TRUE(r.unreadable);
  ASSERT_FALSE(r.errors.empty());
  EXPECT_THAT(r.errors[0].message, HasSubstr("cannot read the file"));
}

TEST(ConfigLoad, InvalidContentIsNotUnreadable) {
  const LoadResult r = parse_cell_config("cell: [", "t.yaml");
  EXPECT_FALSE(r.unreadable);
  EXPECT_FALSE(r.ok());
}

TEST(ConfigLoad, NeverThrowsOnOddInput) {
  const char* inputs[] = {"",        "~",          "42",         "[1, 2]",     "cell: ~",
                          "cell: 1", "{a: {b: c}}", "camera: [1]", "? [a]\n: b\n", "\t\n",
                          "!!binary x", "&a [*a]",   "cell: {name: *x}"};
  for (const char* in : inputs) {
    SCOPED_TRACE(in);
    LoadResult r;
    EXPECT_NO_THROW(r = parse_cell_config(in, "odd.yaml"));
    EXPECT_FALSE(r.ok());
    EXPECT_FALSE(r.errors.empty());
  }
}

TEST(ConfigLoad, DocumentedKeysAreConsistent) {
  const auto& keys = cfg::documented_keys();
  ASSERT_FALSE(keys.empty());
  std::set<std::string> paths;
  for (const auto& k : keys) {
    SCOPED_TRACE(k.path);
    EXPECT_TRUE(paths.insert(k.path).second) << "duplicate";
    EXPECT_FALSE(k.description.empty());
    EXPECT_EQ(cfg::find_key(k.path), &k);
    const auto dot = k.path.rfind('.');
    if (dot != std::string::npos) {
      const cfg::KeyDoc* parent = cfg::find_key(k.path.substr(0, dot));
      ASSERT_NE(parent, nullptr) << "parent not documented";
      EXPECT_EQ(parent->type, cfg::KeyType::mapping);
    }
    if (k.type == cfg::KeyType::choice) {
      EXPECT_FALSE(k.choices.empty());
    }
    if (k.required) {
      EXPECT_TRUE(k.default_value.empty()) << "required key with a default";
    }
    EXPECT_FALSE(k.default_text().empty());
    EXPECT_FALSE(k.type_name().empty());
  }
  EXPECT_EQ(cfg::find_key("camera.nope"), nullptr);
  const cfg::KeyDoc* rate = cfg::find_key("camera.frame_rate_hz");
  ASSERT_NE(rate, nullptr);
  EXPECT_EQ(rate->unit, "Hz");
  EXPECT_EQ(rate->range_text(), "1 … 1000");
  EXPECT_EQ(rate->default_text(), "30");
  EXPECT_EQ(cfg::find_key("camera.backend")->range_text(), "sim, aravis, v4l2");
  EXPECT_EQ(cfg::find_key("cell.name")->default_text(), "required");
  ASSERT_NE(cfg::find_key("camera.aravis.device_id"), nullptr);
  ASSERT_NE(cfg::find_key("realtime.threads.supervisor.cpu"), nullptr);
}

}  // namespace

// ---------------------------------------------------------------------------------------
// camera.sim.scenario: the one path that may be relative (to the config file's folder).

namespace {

std::string with_scenario(const std::string& value) {
  return replaced(kMinimalCell, "  height_px: 1024\n",
                  "  height_px: 1024\n  sim:\n    scenario: " + value + "\n");
}

TEST(ConfigLoad, SimScenarioDefaultsToNone) {
  const CellConfig c = load_ok(kMinimalCell);
  ASSERT_TRUE(c.camera.sim.has_value());
  EXPECT_EQ(c.camera.sim->scenario, "");
  EXPECT_EQ(load_ok(with_scenario("\"\"")).camera.sim->scenario, "");
  EXPECT_EQ(cfg::find_key("camera.sim.scenario")->default_text(), "none");
}

TEST(ConfigLoad, SimScenarioIsResolvedAgainstTheConfigFolderAndNormalised) {
  auto scenario_of = [](const std::string& value, const std::string& file) {
    const LoadResult r = parse_cell_config(with_scenario(value), file);
    EXPECT_TRUE(r.ok()) << all_errors(r);
    return r.ok() ? r.config->camera.sim->scenario : std::string("?");
  };
  EXPECT_EQ(scenario_of("scenarios/v-groove-faults.yaml", "/etc/seamtrack/cell-3.yaml"),
            "/etc/seamtrack/scenarios/v-groove-faults.yaml");
  EXPECT_EQ(scenario_of("./../sim/./a.yaml", "/etc/seamtrack/cell-3.yaml"), "/etc/sim/a.yaml");
  EXPECT_EQ(scenario_of("/srv/scenarios/../a.yaml", "/etc/seamtrack/cell-3.yaml"), "/srv/a.yaml");
  // A relative config path: made absolute from the working directory.
  const std::string rel = scenario_of("a.yaml", "t.yaml");
  EXPECT_TRUE(std::filesystem::path(rel).is_absolute()) << rel;
  EXPECT_EQ(std::filesystem::path(rel).filename(), "a.yaml");
}

TEST(ConfigLoad, SimScenarioOfARealFileLoads) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "seamtrack-config-load-scenario";
  fs::create_directories(dir / "scenarios");
  fs::copy_file(fs::path(SEAMTRACK_SOURCE_DIR) / "config/scenarios/v-groove-faults.yaml",
                dir / "scenarios/faults.yaml", fs::copy_options::overwrite_existing);
  const fs::path cell = dir / "cell.yaml";
  {
    std::ofstream out(cell);
    out << with_scenario("scenarios/faults.yaml");
  }
  const LoadResult r = cfg::load_cell_config(cell.string());
  ASSERT_TRUE(r.ok()) << all_errors(r);
  EXPECT_EQ(r.config->camera.sim->scenario, (dir / "scenarios/faults.yaml").string());
  EXPECT_TRUE(fs::exists(r.config->camera.sim->scenario));
  fs::remove_all(dir);
}

TEST(ConfigLoad, SimScenarioErrors) {
  const LoadResult empty_value = parse_cell_config(with_scenario(""), "t.yaml");
  ASSERT_EQ(empty_value.errors.size(), 1u) << all_errors(empty_value);
  EXPECT_EQ(empty_value.errors[0].to_string(),
            "t.yaml:8: camera.sim.scenario: has no value (expected a path (absolute, or relative "
            "to this file's folder))");
  const LoadResult list = parse_cell_config(with_scenario("[a, b]"), "t.yaml");
  ASSERT_EQ(list.errors.size(), 1u) << all_errors(list);
  EXPECT_EQ(list.errors[0].to_string(),
            "t.yaml:8: camera.sim.scenario: expected a path (absolute, or relative to this "
            "file's folder), got a list");
  const LoadResult typo = parse_cell_config(
      replaced(kMinimalCell, "  height_px: 1024\n", "  height_px: 1024\n  sim:\n    scenaro: a.yaml\n"),
      "t.yaml");
  ASSERT_EQ(typo.errors.size(), 1u) << all_errors(typo);
  EXPECT_EQ(typo.errors[0].to_string(),
            "t.yaml:8: camera.sim.scenaro: unknown key (did you mean 'scenario'?)");
}

TEST(ConfigLoad, CellSchemaIsSoundAndIsTheDocumentedTable) {
  const auto& schema = cfg::cell_config_schema();
  EXPECT_EQ(&schema.keys(), &cfg::documented_keys());
  EXPECT_THAT(schema.problems(), ::testing::IsEmpty());
  EXPECT_EQ(schema.file_kind(), "cell configuration");
  EXPECT_EQ(schema.top_level_expectation(),
            "a mapping with the sections cell, camera, calibration, joint, tracking, robot, "
            "welder");
}

}  // namespace

TEST(ConfigLoad, AutoExposureIsOffUnlessTheConfigSaysOtherwise) {
  const CellConfig off = load_ok(kMinimalCell);
  EXPECT_FALSE(off.camera.auto_exposure.enabled);
  EXPECT_DOUBLE_EQ(off.camera.auto_exposure.min_exposure_s, 20e-6);
  EXPECT_DOUBLE_EQ(off.camera.auto_exposure.target_gray, 128);
  const CellConfig on = load_ok(replaced(kMinimalCell, "  height_px: 1024\n",
                                         "  height_px: 1024\n  exposure_us: 400\n"
                                         "  auto_exposure: {enabled: true, min_exposure_us: 50, target_gray: 100}\n"));
  EXPECT_TRUE(on.camera.auto_exposure.enabled);
  EXPECT_DOUBLE_EQ(on.camera.auto_exposure.min_exposure_s, 50e-6);
  EXPECT_DOUBLE_EQ(on.camera.auto_exposure.target_gray, 100);
}
