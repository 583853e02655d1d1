// The SocketCAN welder: frame encoding and decoding, the config's defaults and errors, the
// missing-interface error, and the welder's behaviour against a fake power source on the
// other end of a SOCK_SEQPACKET socketpair (this machine has no vcan module: the welder's
// code is the same, only the fd differs).
#include "seamtrack/hal/backend_factories.hpp"
#include "seamtrack/hal/socketcan.hpp"
#include "socketcan_test_support.hpp"

#include <gtest/gtest.h>
#include <linux/can/error.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

namespace {

namespace cfg = seamtrack::config;
namespace hal = seamtrack::hal;
namespace can = seamtrack::hal::can;
using seamtrack::test::kMinimalCell;
using seamtrack::test::replaced;
using namespace std::chrono_literals;
using namespace seamtrack::test::socketcan;

TEST(SocketCanConfig, IdsDefaultFromTheNodeId) {
  const cfg::SocketCanWelderConfig c = can_config();
  EXPECT_EQ(c.command_id, 0x205);
  EXPECT_EQ(c.heartbeat_id, 0x105);
  EXPECT_EQ(c.status_id, 0x185);
  EXPECT_EQ(c.arc_on_data, std::vector<std::uint8_t>{0x01});
  EXPECT_EQ(c.arc_off_data, std::vector<std::uint8_t>{0x00});
  EXPECT_DOUBLE_EQ(c.heartbeat_period_s, 0.010);
  EXPECT_DOUBLE_EQ(c.status_timeout_s, 0.100);
}

TEST(SocketCanConfig, PayloadsAreHexBytes) {
  const cfg::SocketCanWelderConfig c = can_config("    arc_on_data: \"01 ff 2A\"\n    command_id: 300\n");
  EXPECT_EQ(c.arc_on_data, (std::vector<std::uint8_t>{0x01, 0xff, 0x2a}));
  EXPECT_EQ(c.command_id, 300);
}

TEST(SocketCanConfig, BadPayloadsAndClashingIdsAreNamed) {
  for (const char* bad : {"\"\"", "\"1g\"", "\"123\"", "\"00 00 00 00 00 00 00 00 00\"", "\"01,02\""}) {
    SCOPED_TRACE(bad);
    const auto r = load_can(std::string("    node_id: 5\n    arc_on_data: ") + bad + "\n");
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.errors.front().to_string().find("welder.socketcan.arc_on_data"), std::string::npos)
        << r.errors.front().to_string();
    if (std::string(bad) != "\"\"") {  // an empty string is refused by the string reader itself
      EXPECT_NE(r.errors.front().to_string().find("is not a CAN payload"), std::string::npos)
          << r.errors.front().to_string();
    }
  }
  const auto clash = load_can("    node_id: 5\n    status_id: 517\n");  // = 0x200 + 5, the command id
  ASSERT_FALSE(clash.ok());
  EXPECT_NE(clash.errors.front().to_string().find("must all differ"), std::string::npos);
  const auto bits = load_can("    node_id: 5\n    status_fault_bit: 0\n");
  ASSERT_FALSE(bits.ok());
  EXPECT_NE(bits.errors.front().to_string().find("same bit as status_arc_bit"), std::string::npos);
}

TEST(SocketCanFrames, ArcCommandsAndHeartbeat) {
  cfg::SocketCanWelderConfig c = can_config("    arc_on_data: \"01 00 2a\"\n");
  const can_frame on = can::encode_arc_command(c, true);
  EXPECT_EQ(on.can_id, 0x205u);
  ASSERT_EQ(on.len, 3);
  EXPECT_EQ(on.data[0], 0x01);
  EXPECT_EQ(on.data[2], 0x2a);
  const can_frame off = can::encode_arc_command(c, false);
  EXPECT_EQ(off.can_id, 0x205u);
  ASSERT_EQ(off.len, 1);
  EXPECT_EQ(off.data[0], 0x00);
  const can_frame hb = can::encode_heartbeat(c, 200);
  EXPECT_EQ(hb.can_id, 0x105u);
  ASSERT_EQ(hb.len, 1);
  EXPECT_EQ(hb.data[0], 200);
}

TEST(SocketCanFrames, StatusErrorAndOtherFrames) {
  const cfg::SocketCanWelderConfig c = can_config();
  can::Decoded d = can::decode_frame(c, status_frame(0x185, 0b01));
  EXPECT_EQ(d.kind, can::FrameKind::status);
  EXPECT_TRUE(d.arc_on);
  EXPECT_FALSE(d.fault);
  d = can::decode_frame(c, status_frame(0x185, 0b10));
  EXPECT_FALSE(d.arc_on);
  EXPECT_TRUE(d.fault);
  EXPECT_EQ(can::decode_frame(c, status_frame(0x186, 0b11)).kind, can::FrameKind::other);
  EXPECT_EQ(can::decode_frame(c, status_frame(0x185 | CAN_EFF_FLAG, 0b11)).kind, can::FrameKind::other);
  EXPECT_EQ(can::decode_frame(c, status_frame(0x185 | CAN_RTR_FLAG, 0b11)).kind, can::FrameKind::other);
  EXPECT_EQ(can::decode_frame(c, status_frame(0x185, 0, 0)).kind, can::FrameKind::malformed);
  EXPECT_EQ(can::decode_frame(c, status_frame(0x185, 0, 200)).kind, can::FrameKind::malformed);
  can_frame err{};
  err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  err.len = CAN_ERR_DLC;
  d = can::decode_frame(c, err);
  EXPECT_EQ(d.kind, can::FrameKind::bus_error);
  EXPECT_NE(std::string(d.what).find("bus off"), std::string::npos);
  err.can_id = CAN_ERR_FLAG | CAN_ERR_ACK;
  EXPECT_NE(std::string(can::decode_frame(c, err).what).find("no ACK"), std::string::npos);
}

TEST(SocketCanOpen, AMissingInterfaceIsNamed) {
  std::string err;
  EXPECT_EQ(can::open_can_raw("nosuchcan7", 0x185, err), -1);
  EXPECT_NE(err.find("no CAN interface 'nosuchcan7'"), std::string::npos) << err;

  auto r = load_can("    interface: nosuchcan7\n    node_id: 5\n");
  ASSERT_TRUE(r.ok());
  hal::WallClock clock;
  std::string ferr;
  EXPECT_EQ(hal::make_socketcan_welder(*r.config, clock, ferr), nullptr);
  EXPECT_NE(ferr.find("no CAN interface 'nosuchcan7'"), std::string::npos) << ferr;
}

TEST(SocketCanWelder, SwitchesTheArcAndSendsHeartbeats) {
  const cfg::SocketCanWelderConfig c = can_config();
  hal::WallClock clock;
  Bus bus;
  FakePowerSource psu(c, bus.theirs);
  can::SocketCanWelder w(c, clock, bus.ours);
  ASSERT_TRUE(w.connect()) << w.last_error();
  EXPECT_EQ(w.state(clock.now_s()).arc, hal::ArcState::off);

  ASSERT_EQ(w.arc_on(clock.now_s()), hal::WelderCommandStatus::ok);
  EXPECT_TRUE(w.state(clock.now_s()).arc_requested);
  EXPECT_TRUE(wait_for([&] { return w.state(clock.now_s()).arc == hal::ArcState::on; }));
  ASSERT_EQ(w.arc_off(clock.now_s()), hal::WelderCommandStatus::ok);
  ASSERT_EQ(w.arc_off(clock.now_s()), hal::WelderCommandStatus::ok);  // idempotent
  EXPECT_TRUE(wait_for([&] { return w.state(clock.now_s()).arc == hal::ArcState::off; }));
  std::this_thread::sleep_for(100ms);

  const std::vector<can_frame> rx = psu.received();
  std::vector<int> commands;
  std::vector<int> beats;
  for (const can_frame& f : rx) {
    if (f.can_id == 0x205u) commands.push_back(f.data[0]);
    if (f.can_id == 0x105u) beats.push_back(f.data[0]);
  }
  // arc off at connect, on, off, off
  EXPECT_EQ(commands, (std::vector<int>{0, 1, 0, 0}));
  // 10 ms heartbeat over >= 100 ms, a counter that counts up by one
  ASSERT_GE(beats.size(), 8u);
  for (std::size_t i = 1; i < beats.size(); ++i) EXPECT_EQ(beats[i], (beats[i - 1] + 1) % 256);
  EXPECT_GT(w.counters().status.load(), 10u);
}

TEST(SocketCanWelder, FaultBitStatusTimeoutBusErrorAndAClosedSocketAreFaults) {
  const cfg::SocketCanWelderConfig c = can_config();
  hal::WallClock clock;
  Bus bus;
  FakePowerSource psu(c, bus.theirs);
  can::SocketCanWelder w(c, clock, bus.ours);
  ASSERT_TRUE(w.connect());

  psu.fault = true;
  ASSERT_TRUE(wait_for([&] { return w.state(clock.now_s()).arc == hal::ArcState::fault; }));
  EXPECT_NE(std::string(w.last_error()).find("reports a fault"), std::string::npos);
  psu.fault = false;
  ASSERT_TRUE(wait_for([&] { return w.state(clock.now_s()).arc == hal::ArcState::off; }));

  psu.inject_bus_error = true;
  ASSERT_TRUE(wait_for([&] { return w.state(clock.now_s()).arc == hal::ArcState::fault; }));
  EXPECT_NE(std::string(w.last_error()).find("bus off"), std::string::npos);
  EXPECT_EQ(w.arc_off(clock.now_s()), hal::WelderCommandStatus::ok);  // acknowledges it
  ASSERT_TRUE(wait_for([&] { return w.state(clock.now_s()).arc == hal::ArcState::off; }));

  psu.send_status = false;  // the power source goes quiet: fault after status_timeout_ms (100)
  const auto quiet = std::chrono::steady_clock::now();
  ASSERT_TRUE(wait_for([&] { return w.state(clock.now_s()).arc == hal::ArcState::fault; }));
  const auto after = std::chrono::steady_clock::now() - quiet;
  EXPECT_GE(after, 90ms);
  EXPECT_LE(after, 400ms);
  EXPECT_NE(std::string(w.last_error()).find("no status frame"), std::string::npos);

  psu.send_status = true;
  ASSERT_TRUE(wait_for([&] { return w.state(clock.now_s()).arc == hal::ArcState::off; }));
  psu.close_now = true;
  ASSERT_TRUE(wait_for([&] { return w.state(clock.now_s()).arc == hal::ArcState::fault; }));
  EXPECT_EQ(w.arc_on(clock.now_s()), hal::WelderCommandStatus::link_down);
  EXPECT_NE(w.arc_off(clock.now_s()), hal::WelderCommandStatus::ok);
}

TEST(SocketCanWelder, ConnectFailsWithoutStatusFrames) {
  const cfg::SocketCanWelderConfig c = can_config();
  hal::WallClock clock;
  Bus bus;
  FakePowerSource psu(c, bus.theirs, /*status=*/false);
  can::SocketCanWelder w(c, clock, bus.ours);
  const hal::StartupStatus s = w.connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.message.find("no status frame (id 389)"), std::string::npos) << s.message;
}

}  // namespace
