// The modbus welder against pymodbus (fake_plc.py plays the power source: the arc-established
// input follows the arc coil after 30 ms; holding register 1000 turns its arc-fault input on).
#include "modbus_test_support.hpp"

#include "seamtrack/hal/backend_factories.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

namespace seamtrack {
namespace {

using hal::ArcState;
using hal::WelderCommandStatus;
using test::Client;
using test::FakePlc;
using test::wait_for;

const std::string kWelderKeys =
    "    arc_fault_input: 1\n    arc_established_input: 2\n    fault_register: 130\n    heartbeat_register: 131\n";

struct Rig {
  std::unique_ptr<FakePlc> plc;
  hal::WallClock clock;
  std::unique_ptr<hal::Welder> welder;
  std::unique_ptr<Client> client;
};

void start(Rig& rig, const std::string& extra = kWelderKeys) {
  rig.plc = std::make_unique<FakePlc>(std::vector<std::string>{});
  ASSERT_TRUE(rig.plc->ok()) << "fake_plc.py did not start (/usr/bin/python3 with pymodbus)";
  std::string error;
  rig.welder = hal::make_modbus_welder(test::modbus_cell(rig.plc->port(), "", extra), rig.clock, error);
  ASSERT_NE(rig.welder, nullptr) << error;
  const hal::StartupStatus s = rig.welder->connect();
  ASSERT_TRUE(s.ok) << s.message;
  rig.client = std::make_unique<Client>(rig.plc->port());
  ASSERT_TRUE(rig.client->ok());
}

TEST(ModbusWelder, CoilFollowsArcOnAndArcOff) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig));
  EXPECT_EQ(rig.welder->state(rig.clock.now_s()).arc, ArcState::off);
  EXPECT_EQ(rig.client->coil(20), 0);
  ASSERT_EQ(rig.welder->arc_on(rig.clock.now_s()), WelderCommandStatus::ok);
  EXPECT_TRUE(rig.welder->state(rig.clock.now_s()).arc_requested);
  const double t_coil = wait_for([&] { return rig.client->coil(20) == 1; }, 1.0);
  ASSERT_GE(t_coil, 0);
  EXPECT_LT(t_coil, 0.05);  // within a few cycles (10 ms)
  // The arc is "on" once the power source reports it established (30 ms in the fake).
  const double t_arc = wait_for([&] { return rig.welder->state(rig.clock.now_s()).arc == ArcState::on; }, 1.0);
  ASSERT_GE(t_arc, 0);
  std::printf("arc_on -> coil in %.1f ms, arc established in %.1f ms\n", t_coil * 1e3, t_arc * 1e3);
  // arc_off: written before it returns, on its own connection.
  ASSERT_EQ(rig.welder->arc_off(rig.clock.now_s()), WelderCommandStatus::ok);
  EXPECT_EQ(rig.client->coil(20), 0);
  EXPECT_FALSE(rig.welder->state(rig.clock.now_s()).arc_requested);
  // Idempotent.
  EXPECT_EQ(rig.welder->arc_off(rig.clock.now_s()), WelderCommandStatus::ok);
  EXPECT_EQ(rig.welder->arc_off(rig.clock.now_s()), WelderCommandStatus::ok);
  EXPECT_GE(wait_for([&] { return rig.welder->state(rig.clock.now_s()).arc == ArcState::off; }, 1.0), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(rig.client->coil(20), 0);  // and the I/O thread keeps it off
  // The heartbeat advances.
  const auto a = rig.client->regs(131, 1);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const auto b = rig.client->regs(131, 1);
  ASSERT_EQ(a.size(), 1u);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_GE((b[0] - a[0] + 65536) % 65536, 4);
}

TEST(ModbusWelder, FaultInputIsArcFaultAndSwitchesTheArcOff) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig));
  ASSERT_EQ(rig.welder->arc_on(rig.clock.now_s()), WelderCommandStatus::ok);
  ASSERT_GE(wait_for([&] { return rig.welder->state(rig.clock.now_s()).arc == ArcState::on; }, 1.0), 0);
  ASSERT_TRUE(rig.client->write_reg(1000, 1));  // the power source's arc-fault input goes on
  const double t = wait_for([&] { return rig.welder->state(rig.clock.now_s()).arc == ArcState::fault; }, 1.0);
  ASSERT_GE(t, 0);
  std::printf("fault input -> ArcState::fault in %.1f ms\n", t * 1e3);
  EXPECT_GE(wait_for([&] { return rig.client->coil(20) == 0; }, 0.1), 0);  // the backend switched it off itself
  EXPECT_FALSE(rig.welder->state(rig.clock.now_s()).arc_requested);
  EXPECT_NE(std::strstr(rig.welder->last_error(), "arc fault input 1"), nullptr) << rig.welder->last_error();
  EXPECT_EQ(rig.welder->arc_on(rig.clock.now_s()), WelderCommandStatus::failed);
  EXPECT_EQ(rig.welder->arc_off(rig.clock.now_s()), WelderCommandStatus::ok);
  // Cleared: off again, arc_on possible.
  ASSERT_TRUE(rig.client->write_reg(1000, 0));
  EXPECT_GE(wait_for([&] { return rig.welder->state(rig.clock.now_s()).arc == ArcState::off; }, 1.0), 0);
  EXPECT_EQ(rig.welder->arc_on(rig.clock.now_s()), WelderCommandStatus::ok);
}

TEST(ModbusWelder, FaultRegisterIsArcFaultWithTheCode) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig));
  ASSERT_EQ(rig.welder->arc_on(rig.clock.now_s()), WelderCommandStatus::ok);
  ASSERT_GE(wait_for([&] { return rig.client->coil(20) == 1; }, 1.0), 0);
  ASSERT_TRUE(rig.client->write_reg(130, 7));
  ASSERT_GE(wait_for([&] { return rig.welder->state(rig.clock.now_s()).arc == ArcState::fault; }, 1.0), 0);
  EXPECT_NE(std::strstr(rig.welder->last_error(), "code 7"), nullptr) << rig.welder->last_error();
  EXPECT_GE(wait_for([&] { return rig.client->coil(20) == 0; }, 0.1), 0);
}

TEST(ModbusWelder, LinkLossIsArcFaultAndArcOffStaysBounded) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig));
  ASSERT_EQ(rig.welder->arc_on(rig.clock.now_s()), WelderCommandStatus::ok);
  rig.client.reset();
  rig.plc->kill_now();
  const double t = wait_for([&] { return rig.welder->state(rig.clock.now_s()).arc == ArcState::fault; }, 1.0);
  ASSERT_GE(t, 0);
  std::printf("server killed -> ArcState::fault in %.1f ms (link_timeout_ms 200)\n", t * 1e3);
  EXPECT_LE(t, 0.2);
  const double t0 = test::mono_s();
  EXPECT_EQ(rig.welder->arc_off(rig.clock.now_s()), WelderCommandStatus::link_down);
  const double took = test::mono_s() - t0;
  std::printf("arc_off with the server gone: %.1f ms\n", took * 1e3);
  EXPECT_LT(took, 0.1);
  EXPECT_EQ(rig.welder->arc_on(rig.clock.now_s()), WelderCommandStatus::link_down);
  EXPECT_FALSE(rig.welder->state(rig.clock.now_s()).arc_requested);
}

TEST(ModbusWelder, WithoutOptionalInputsTheCoilIsTheState) {
  Rig rig;
  ASSERT_NO_FATAL_FAILURE(start(rig, ""));
  ASSERT_EQ(rig.welder->arc_on(rig.clock.now_s()), WelderCommandStatus::ok);
  EXPECT_GE(wait_for([&] { return rig.welder->state(rig.clock.now_s()).arc == ArcState::on; }, 1.0), 0);
  ASSERT_EQ(rig.welder->arc_off(rig.clock.now_s()), WelderCommandStatus::ok);
  EXPECT_GE(wait_for([&] { return rig.welder->state(rig.clock.now_s()).arc == ArcState::off; }, 1.0), 0);
}

}  // namespace
}  // namespace seamtrack
