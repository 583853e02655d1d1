// docs/config.md documents every key the loader accepts, with its default, and its
// minimal example loads.
#include "seamtrack/config/cell_config.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace cfg = seamtrack::config;

std::string read_docs() {
  std::ifstream in(std::string(SEAMTRACK_SOURCE_DIR) + "/docs/config.md");
  EXPECT_TRUE(in.good()) << "docs/config.md not found";
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

TEST(ConfigDocs, EveryDocumentedKeyIsInDocsConfigMdWithItsDefault) {
  const std::vector<std::string> lines = lines_of(read_docs());
  ASSERT_FALSE(lines.empty());
  for (const cfg::KeyDoc& k : cfg::documented_keys()) {
    SCOPED_TRACE(k.path);
    const std::string cell = "| `" + k.path + "` |";  // the key's row in a table
    const std::string* row = nullptr;
    for (const std::string& l : lines)
      if (l.rfind(cell, 0) == 0) row = &l;
    ASSERT_NE(row, nullptr) << "no table row for `" << k.path << "` in docs/config.md";
    EXPECT_THAT(*row, ::testing::HasSubstr(k.default_text()));
    const std::string range = k.range_text();
    if (!range.empty() && range != "finite") {
      EXPECT_THAT(*row, ::testing::HasSubstr(range));
    }
  }
}

TEST(ConfigDocs, DocumentsCheckConfigAndTheErrorFormat) {
  const std::string docs = read_docs();
  EXPECT_THAT(docs, ::testing::HasSubstr("seamtrackd --check-config"));
  EXPECT_THAT(docs, ::testing::HasSubstr("FILE:LINE: KEY.PATH: what is wrong (expected …)"));
}

TEST(ConfigDocs, MinimalExampleLoads) {
  const std::string docs = read_docs();
  const auto section = docs.find("## A minimal file");
  ASSERT_NE(section, std::string::npos);
  const auto start = docs.find("```yaml\n", section);
  ASSERT_NE(start, std::string::npos);
  const auto body = start + 8;
  const auto end = docs.find("```", body);
  ASSERT_NE(end, std::string::npos);
  const cfg::LoadResult r = cfg::parse_cell_config(docs.substr(body, end - body), "config.md");
  std::string errs;
  for (const auto& e : r.errors) errs += e.to_string() + "\n";
  EXPECT_TRUE(r.ok()) << errs;
}

// A file that sets every documented key (its default, or a sample value for keys without
// one) loads without errors: the loader reads every key the table documents, for every
// backend sub-mapping, and no documented default is out of its own range.
TEST(ConfigDocs, EveryDocumentedKeyIsAccepted) {
  const std::map<std::string, std::string> samples = {
      {"cell.name", "all-keys"},
      {"camera.backend", "sim"},
      {"camera.width_px", "2592"},
      {"camera.height_px", "2048"},
      {"camera.roi.width_px", "2000"},
      {"camera.roi.height_px", "600"},
      {"camera.aravis.device_id", "Basler-1"},
      {"calibration.intrinsics.fx_px", "4800"},
      {"calibration.intrinsics.fy_px", "4800"},
      {"calibration.intrinsics.cx_px", "1296"},
      {"calibration.intrinsics.cy_px", "1024"},
      {"calibration.laser_plane.a", "0"},
      {"calibration.laser_plane.b", "0.9"},
      {"calibration.laser_plane.c", "0.43"},
      {"calibration.laser_plane.d_mm", "-64"},
      {"calibration.hand_eye.tool_T_camera.xyz_mm", "[50, 0, 120]"},
      {"calibration.hand_eye.tool_T_camera.rpy_deg", "[0, 25, 90]"},
      {"joint.type", "v_groove"},
      {"joint.groove_angle_deg", "60"},
      {"tracking.travel_speed_mm_s", "8"},
      {"robot.backend", "sim"},
      {"robot.tcp.host", "127.0.0.1"},
      {"robot.tcp.port", "30003"},
      {"robot.tcp.state_port", "30003"},
      {"robot.modbus.host", "127.0.0.1"},
      {"robot.modbus.fault_register", "120"},
      {"robot.modbus.enable_coil", "0"},
      {"welder.backend", "sim"},
      {"welder.modbus.host", "127.0.0.1"},
      {"welder.modbus.arc_on_coil", "0"},
      {"welder.modbus.arc_fault_input", "1"},
      {"welder.modbus.arc_established_input", "2"},
      {"welder.modbus.heartbeat_register", "10"},
      {"welder.modbus.fault_register", "11"},
      {"welder.socketcan.node_id", "5"},
      {"welder.socketcan.command_id", "600"},
      {"welder.socketcan.heartbeat_id", "601"},
      {"welder.socketcan.status_id", "602"},
      {"welder.robot_io.arc_on_output", "1"},
      {"welder.robot_io.arc_fault_input", "2"},
      {"logging.file", "/tmp/seamtrack-all-keys.log"},
  };
  // Coefficient of the division model: not allowed with the default model (brown); the
  // joint.template keys of the other joint types: not allowed with joint.type v_groove
  // (tests/unit/test_config_joint_template.cpp loads them with their own joint types).
  auto skipped = [](const std::string& path) {
    if (path == "calibration.distortion.k") return true;
    for (const char* p : {"joint.template.fillet_", "joint.template.butt_", "joint.template.lap_",
                          "joint.template.deeper", "joint.template.min_score_margin"})
      if (path.rfind(p, 0) == 0) return true;
    return false;
  };

  // documented_keys() lists parents before their children (depth first), so the file can be
  // written in that order with indentation by depth.
  std::string text;
  std::size_t written = 0;
  for (const cfg::KeyDoc& k : cfg::documented_keys()) {
    if (skipped(k.path)) continue;
    const auto depth = static_cast<std::size_t>(std::count(k.path.begin(), k.path.end(), '.'));
    const auto dot = k.path.rfind('.');
    const std::string leaf = dot == std::string::npos ? k.path : k.path.substr(dot + 1);
    text += std::string(2 * depth, ' ') + leaf + ":";
    if (k.type != cfg::KeyType::mapping) {
      const auto it = samples.find(k.path);
      const std::string value = it != samples.end() ? it->second : k.default_value;
      ASSERT_FALSE(value.empty()) << k.path << " has no default: add a sample value to this test";
      text += " " + value;
      ++written;
    }
    text += "\n";
  }
  const cfg::LoadResult r = cfg::parse_cell_config(text, "all-keys.yaml");
  std::string errs;
  for (const auto& e : r.errors) errs += e.to_string() + "\n";
  EXPECT_TRUE(r.ok()) << errs << "---\n" << text;
  EXPECT_GT(written, 100u);
  ASSERT_TRUE(r.config.has_value());
  // Every backend sub-mapping was present, so all are loaded.
  EXPECT_TRUE(r.config->camera.aravis && r.config->camera.v4l2 && r.config->camera.sim);
  EXPECT_TRUE(r.config->robot.tcp && r.config->robot.modbus && r.config->robot.sim);
  EXPECT_TRUE(r.config->welder.modbus && r.config->welder.socketcan && r.config->welder.robot_io);
}

}  // namespace
