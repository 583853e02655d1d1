// The robot.modbus and welder.modbus keys: defaults, units, and the checks of the register
// map (overlapping blocks, blocks past 65535) and of the timing.
#include "seamtrack/config/cell_config.hpp"
#include "test_support.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

namespace seamtrack {
namespace {

using ::testing::HasSubstr;

config::LoadResult load(const std::string& robot_keys, const std::string& welder_keys = "") {
  std::string text = test::replaced(test::kMinimalCell, "robot:\n  backend: sim\n",
                                    "robot:\n  backend: modbus\n  modbus:\n    host: 10.0.0.5\n" + robot_keys);
  text = test::replaced(text, "welder:\n  backend: sim\n",
                        "welder:\n  backend: modbus\n  modbus:\n    host: 10.0.0.6\n    arc_on_coil: 3\n" + welder_keys);
  return config::parse_cell_config(text, "m.yaml");
}

std::string errors_of(const config::LoadResult& r) {
  std::string s;
  for (const auto& e : r.errors) s += e.to_string() + "\n";
  return s;
}

TEST(ConfigModbus, DefaultsInInternalUnits) {
  const auto r = load("");
  ASSERT_TRUE(r.ok()) << errors_of(r);
  const auto& m = *r.config->robot.modbus;
  EXPECT_EQ(m.port, 502);
  EXPECT_DOUBLE_EQ(m.response_timeout_s, 0.020);
  EXPECT_DOUBLE_EQ(m.cycle_s, 0.008);
  EXPECT_DOUBLE_EQ(m.link_timeout_s, 0.100);
  EXPECT_DOUBLE_EQ(m.reconnect_min_s, 0.1);
  EXPECT_DOUBLE_EQ(m.reconnect_max_s, 2.0);
  EXPECT_EQ(m.value_type, config::ModbusValueType::float32);
  EXPECT_EQ(m.word_order, config::ModbusWordOrder::high_first);
  EXPECT_FALSE(m.byte_swap);
  EXPECT_EQ(m.orientation, config::ModbusOrientation::rpy);
  EXPECT_EQ(m.command_register, 0);
  EXPECT_EQ(m.heartbeat_register, 12);
  EXPECT_EQ(m.pose_register, 100);
  EXPECT_FALSE(m.fault_register);
  EXPECT_FALSE(m.enable_coil);
  const auto& w = *r.config->welder.modbus;
  EXPECT_DOUBLE_EQ(w.cycle_s, 0.010);
  EXPECT_DOUBLE_EQ(w.link_timeout_s, 0.200);
  EXPECT_FALSE(w.heartbeat_register);
  EXPECT_FALSE(w.fault_register);
  EXPECT_FALSE(w.arc_established_input);
}

TEST(ConfigModbus, ReadsEveryKey) {
  const auto r = load(
      "    value_type: int16\n    word_order: low_first\n    byte_swap: true\n    linear_scale: 10\n"
      "    angular_scale: 1000\n    orientation: rotation_vector\n    command_register: 200\n"
      "    heartbeat_register: 206\n    pose_register: 300\n    fault_register: 306\n    enable_coil: 7\n"
      "    cycle_ms: 4\n    link_timeout_ms: 50\n",
      "    heartbeat_register: 10\n    fault_register: 11\n    arc_established_input: 4\n    arc_fault_input: 5\n");
  ASSERT_TRUE(r.ok()) << errors_of(r);
  const auto& m = *r.config->robot.modbus;
  EXPECT_EQ(m.value_type, config::ModbusValueType::int16);
  EXPECT_EQ(m.word_order, config::ModbusWordOrder::low_first);
  EXPECT_TRUE(m.byte_swap);
  EXPECT_DOUBLE_EQ(m.linear_scale, 10);
  EXPECT_EQ(m.orientation, config::ModbusOrientation::rotation_vector);
  EXPECT_EQ(*m.fault_register, 306);
  EXPECT_EQ(*m.enable_coil, 7);
  EXPECT_DOUBLE_EQ(m.cycle_s, 0.004);
  EXPECT_EQ(*r.config->welder.modbus->arc_established_input, 4);
}

TEST(ConfigModbus, OverlappingRegisterBlocksAreAnError) {
  // float32: the setpoints take 0 … 11; a heartbeat at 5 is inside them.
  auto r = load("    heartbeat_register: 5\n");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(errors_of(r), HasSubstr("robot.modbus.heartbeat_register: holding registers 5 overlap command_register "
                                      "(0 … 11; expected separate register blocks)"));
  // The pose block over the setpoints.
  r = load("    pose_register: 10\n");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(errors_of(r), HasSubstr("robot.modbus.pose_register: holding registers 10 … 21 overlap command_register"));
  EXPECT_THAT(errors_of(r), HasSubstr("overlap heartbeat_register"));
  // The fault register inside the pose block.
  r = load("    fault_register: 105\n");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(errors_of(r), HasSubstr("robot.modbus.fault_register: holding registers 105 overlap pose_register (100 … 111"));
  // int16 halves the blocks: the same addresses fit.
  r = load("    value_type: int16\n    heartbeat_register: 6\n    pose_register: 7\n    fault_register: 13\n");
  EXPECT_TRUE(r.ok()) << errors_of(r);
  // Past the end of the table.
  r = load("    pose_register: 65530\n");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(errors_of(r), HasSubstr("robot.modbus.pose_register: holding registers 65530 … 65541 run past 65535"));
  // The welder's two registers and two inputs.
  r = load("", "    heartbeat_register: 9\n    fault_register: 9\n");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(errors_of(r), HasSubstr("welder.modbus.fault_register: 9 is also heartbeat_register"));
  r = load("", "    arc_fault_input: 2\n    arc_established_input: 2\n");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(errors_of(r), HasSubstr("welder.modbus.arc_established_input: 2 is also arc_fault_input"));
}

TEST(ConfigModbus, TimingIsChecked) {
  auto r = load("    cycle_ms: 20\n    link_timeout_ms: 20\n");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(errors_of(r), HasSubstr("robot.modbus.link_timeout_ms: 20 ms is not longer than one cycle"));
  r = load("    response_timeout_ms: 200\n");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(errors_of(r), HasSubstr("robot.modbus.link_timeout_ms: 100 ms is not longer than one response timeout"));
  r = load("", "    reconnect_min_ms: 500\n    reconnect_max_ms: 100\n");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(errors_of(r), HasSubstr("welder.modbus.reconnect_max_ms: 100 ms is shorter than reconnect_min_ms = 500 ms"));
  r = load("    word_order: middle\n");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(errors_of(r), HasSubstr("unknown word order 'middle'"));
}

}  // namespace
}  // namespace seamtrack
