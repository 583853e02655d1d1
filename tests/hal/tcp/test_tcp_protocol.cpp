// The tcp backend's encoders and decoders (pure functions; docs/protocols.md).
#include "seamtrack/hal/tcp_protocol.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace {

namespace tcp = seamtrack::hal::tcp;
namespace ur = seamtrack::hal::tcp::ur;
namespace gen = seamtrack::hal::tcp::generic;
using seamtrack::Vec3;
using seamtrack::hal::Twist;

std::string str(const char* b, std::size_t n) { return std::string(b, n); }

Twist twist(double vx, double vy, double vz, double wx, double wy, double wz) {
  Twist t;
  t.linear_mm_s = Vec3(vx, vy, vz);
  t.angular_rad_s = Vec3(wx, wy, wz);
  return t;
}

ur::State ur_state() {
  ur::State s;
  s.controller_time_s = 12.5;
  s.pose.position_mm = Vec3(412.5, -100.25, 300);
  s.pose.rotation_vector_rad = Vec3(0.1, 3.0, -0.2);
  s.digital_inputs = 0x20005;
  s.digital_outputs = 0x81;
  s.robot_mode = ur::kRobotModeRunning;
  s.safety_mode = ur::kSafetyModeNormal;
  return s;
}

std::vector<std::uint8_t> ur_bytes(const ur::State& s, std::size_t size = 1116) {
  std::vector<std::uint8_t> b(size);
  EXPECT_EQ(ur::encode_state(s, size, b), size);
  return b;
}

void put_double(std::vector<std::uint8_t>& b, std::size_t off, double v) {
  std::uint64_t u = 0;
  std::memcpy(&u, &v, 8);
  for (int i = 7; i >= 0; --i) {
    b[off + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(u & 0xFF);
    u >>= 8;
  }
}

TEST(TcpProtocolUr, SpeedlIsInMetresPerSecond) {
  char buf[256];
  const std::size_t n = ur::encode_speedl(twist(10, -20, 0.5, 0.01, 0, -0.25), 800, 0.1, buf);
  EXPECT_EQ(str(buf, n), "speedl([0.01,-0.02,0.0005,0.01,0,-0.25],0.8,0.1)\n");
  // Fixed point, never an exponent; below 1 nm/s is 0 (no "-0").
  const std::size_t m = ur::encode_speedl(twist(1e-4, -1e-7, 123.456789, 0, 0, 0), 1000, 0.008, buf);
  EXPECT_EQ(str(buf, m), "speedl([0.0000001,0,0.123456789,0,0,0],1,0.008)\n");
}

TEST(TcpProtocolUr, StoplAndDigitalOut) {
  char buf[256];
  EXPECT_EQ(str(buf, ur::encode_stopl(1000, buf)), "stopl(1)\n");
  EXPECT_EQ(str(buf, ur::encode_set_digital_out(3, true, buf)),
            "sec seamtrack_io():\n  set_standard_digital_out(3,True)\nend\n");
  EXPECT_EQ(str(buf, ur::encode_set_digital_out(0, false, buf)),
            "sec seamtrack_io():\n  set_standard_digital_out(0,False)\nend\n");
  EXPECT_EQ(ur::encode_set_digital_out(8, true, buf), 0U);
  EXPECT_EQ(ur::encode_set_digital_out(-1, true, buf), 0U);
}

TEST(TcpProtocolUr, EncodersRefuseNonFiniteAndSmallBuffers) {
  char buf[256];
  EXPECT_EQ(ur::encode_speedl(twist(std::nan(""), 0, 0, 0, 0, 0), 800, 0.1, buf), 0U);
  EXPECT_EQ(ur::encode_speedl(twist(0, 0, 0, 0, std::numeric_limits<double>::infinity(), 0), 800, 0.1, buf), 0U);
  char small[10];
  EXPECT_EQ(ur::encode_speedl(twist(1, 2, 3, 0, 0, 0), 800, 0.1, small), 0U);
}

TEST(TcpProtocolUr, StateRoundTripInMillimetres) {
  const auto b = ur_bytes(ur_state());
  EXPECT_EQ(ur::message_size(b), 1116);
  ur::State out;
  ASSERT_EQ(ur::decode_state(b, tcp::Workspace{}, out), tcp::DecodeStatus::ok);
  EXPECT_NEAR(out.pose.position_mm.x(), 412.5, 1e-9);
  EXPECT_NEAR(out.pose.position_mm.y(), -100.25, 1e-9);
  EXPECT_NEAR(out.pose.rotation_vector_rad.y(), 3.0, 1e-12);
  EXPECT_EQ(out.digital_inputs, 0x20005U);
  EXPECT_EQ(out.digital_outputs, 0x81U);
  EXPECT_TRUE(out.ready());
  EXPECT_DOUBLE_EQ(out.controller_time_s, 12.5);
  // The metre value on the wire at the documented offset.
  std::uint64_t u = 0;
  for (int i = 0; i < 8; ++i) u = (u << 8) | b[ur::kOffsetToolVectorActual + static_cast<std::size_t>(i)];
  double x_m = 0;
  std::memcpy(&x_m, &u, 8);
  EXPECT_DOUBLE_EQ(x_m, 0.4125);
}

TEST(TcpProtocolUr, MessageSizeBounds) {
  std::vector<std::uint8_t> b = {0, 0, 4};
  EXPECT_EQ(ur::message_size(b), 0);  // not enough bytes yet
  b = {0, 0, 0x04, 0x23};             // 1059
  EXPECT_EQ(ur::message_size(b), -1);
  b = {0, 0, 0x04, 0x24};  // 1060
  EXPECT_EQ(ur::message_size(b), 1060);
  b = {0, 0, 0x10, 0x01};  // 4097
  EXPECT_EQ(ur::message_size(b), -1);
  b = {0xFF, 0xFF, 0xFF, 0xFF};
  EXPECT_EQ(ur::message_size(b), -1);
  // A message whose length differs from its size field.
  auto m = ur_bytes(ur_state());
  m.pop_back();
  ur::State out;
  EXPECT_EQ(ur::decode_state(m, tcp::Workspace{}, out), tcp::DecodeStatus::bad_size);
}

TEST(TcpProtocolUr, RejectsBadValues) {
  const tcp::Workspace ws;
  ur::State out;
  {
    auto b = ur_bytes(ur_state());
    put_double(b, ur::kOffsetToolVectorActual + 8, std::nan(""));
    EXPECT_EQ(ur::decode_state(b, ws, out), tcp::DecodeStatus::not_finite);
  }
  {
    auto b = ur_bytes(ur_state());
    put_double(b, ur::kOffsetToolVectorActual + 16, 3.5);  // 3500 mm > 3000
    EXPECT_EQ(ur::decode_state(b, ws, out), tcp::DecodeStatus::outside_workspace);
  }
  {
    auto b = ur_bytes(ur_state());
    put_double(b, ur::kOffsetToolVectorActual + 24, 7.0);  // |rv| > 2π
    EXPECT_EQ(ur::decode_state(b, ws, out), tcp::DecodeStatus::bad_rotation);
  }
  {
    auto b = ur_bytes(ur_state());
    put_double(b, ur::kOffsetDigitalInputs, 2.5);
    EXPECT_EQ(ur::decode_state(b, ws, out), tcp::DecodeStatus::bad_field);
  }
  {
    auto b = ur_bytes(ur_state());
    put_double(b, ur::kOffsetSafetyMode, std::numeric_limits<double>::infinity());
    EXPECT_EQ(ur::decode_state(b, ws, out), tcp::DecodeStatus::not_finite);
  }
  {
    auto s = ur_state();
    s.safety_mode = 3;  // protective stop: decodes, but not ready
    auto b = ur_bytes(s, ur::kMinMessageBytes);
    ASSERT_EQ(ur::decode_state(b, ws, out), tcp::DecodeStatus::ok);
    EXPECT_FALSE(out.ready());
  }
}

TEST(TcpProtocolGeneric, CommandLines) {
  char buf[256];
  EXPECT_EQ(str(buf, gen::encode_hello(buf)), "HELLO seamtrack 1\n");
  EXPECT_EQ(str(buf, gen::encode_velocity(7, twist(10, -2.5, 0, 0, 0, 0.125), buf)), "V 7 10 -2.5 0 0 0 0.125\n");
  EXPECT_EQ(str(buf, gen::encode_stop(8, buf)), "S 8\n");
  EXPECT_EQ(str(buf, gen::encode_heartbeat(9, buf)), "H 9\n");
  EXPECT_EQ(str(buf, gen::encode_set_output(5, true, buf)), "O 5 1\n");
  EXPECT_EQ(str(buf, gen::encode_set_output(63, false, buf)), "O 63 0\n");
  EXPECT_EQ(gen::encode_set_output(64, false, buf), 0U);
  EXPECT_EQ(gen::encode_velocity(1, twist(std::nan(""), 0, 0, 0, 0, 0), buf), 0U);
}

TEST(TcpProtocolGeneric, CommandRoundTrip) {
  char buf[256];
  const std::size_t n = gen::encode_velocity(4294967295U, twist(1.5, -2, 3e-3, 0.1, -0.2, 0.3), buf);
  gen::Command c;
  ASSERT_EQ(gen::decode_command(std::span<const char>(buf, n - 1), c), tcp::DecodeStatus::ok);
  EXPECT_EQ(c.kind, 'V');
  EXPECT_EQ(c.sequence, 4294967295U);
  EXPECT_DOUBLE_EQ(c.twist.linear_mm_s.z(), 3e-3);
  EXPECT_DOUBLE_EQ(c.twist.angular_rad_s.y(), -0.2);
  const std::string o = "O 12 1";
  ASSERT_EQ(gen::decode_command(o, c), tcp::DecodeStatus::ok);
  EXPECT_EQ(c.index, 12);
  EXPECT_TRUE(c.value);
  EXPECT_EQ(gen::decode_command(std::string_view("X 1"), c), tcp::DecodeStatus::unknown_message);
}

TEST(TcpProtocolGeneric, PoseReplyRoundTrip) {
  gen::PoseReply r;
  r.sequence = 42;
  r.pose.position_mm = Vec3(400.125, -100, 250);
  r.pose.rotation_vector_rad = Vec3(0, 3.1, 0.05);
  r.digital_inputs = 0x8000000000000001ULL;
  r.digital_outputs = 6;
  r.status = gen::ControllerStatus::ready;
  char buf[256];
  const std::size_t n = gen::encode_pose_reply(r, buf);
  ASSERT_GT(n, 0U);
  EXPECT_EQ(str(buf, n), "P 42 400.125 -100 250 0 3.1 0.05 9223372036854775809 6 READY\n");
  gen::Reply out;
  ASSERT_EQ(gen::decode_line(std::span<const char>(buf, n - 1), tcp::Workspace{}, out), tcp::DecodeStatus::ok);
  EXPECT_EQ(out.kind, gen::LineKind::pose);
  EXPECT_EQ(out.pose.sequence, 42U);
  EXPECT_DOUBLE_EQ(out.pose.pose.position_mm.x(), 400.125);
  EXPECT_EQ(out.pose.digital_inputs, 0x8000000000000001ULL);
  EXPECT_EQ(out.pose.status, gen::ControllerStatus::ready);
  ASSERT_EQ(gen::decode_line(std::string_view("HELLO kuka-krc4_plc 1\r"), tcp::Workspace{}, out),
            tcp::DecodeStatus::ok);
  EXPECT_EQ(out.kind, gen::LineKind::hello);
  EXPECT_EQ(out.hello.version, 1);
  ASSERT_EQ(gen::decode_line(std::string_view("P 0 1 2 3 0 0 0 0 0 HALT"), tcp::Workspace{}, out),
            tcp::DecodeStatus::ok);
  EXPECT_EQ(out.pose.status, gen::ControllerStatus::halt);
}

TEST(TcpProtocolGeneric, RejectsBadLines) {
  const tcp::Workspace ws;
  gen::Reply out;
  const auto dec = [&](std::string_view s) { return gen::decode_line(s, ws, out); };
  EXPECT_EQ(dec("P 1 nan 0 0 0 0 0 0 0 READY"), tcp::DecodeStatus::not_finite);
  EXPECT_EQ(dec("P 1 inf 0 0 0 0 0 0 0 READY"), tcp::DecodeStatus::not_finite);
  EXPECT_EQ(dec("P 1 1e999 0 0 0 0 0 0 0 READY"), tcp::DecodeStatus::not_finite);
  EXPECT_EQ(dec("P 1 5000 0 0 0 0 0 0 0 READY"), tcp::DecodeStatus::outside_workspace);
  EXPECT_EQ(dec("P 1 0 0 0 7 0 0 0 0 READY"), tcp::DecodeStatus::bad_rotation);
  EXPECT_EQ(dec("P 1 0 0 0 0 0 0 0 0 OK"), tcp::DecodeStatus::bad_field);
  EXPECT_EQ(dec("P -1 0 0 0 0 0 0 0 0 READY"), tcp::DecodeStatus::bad_field);
  EXPECT_EQ(dec("P 1 0 0 0 0 0 0 -3 0 READY"), tcp::DecodeStatus::bad_field);
  EXPECT_EQ(dec("P 1 0 0 0 0 0 0 0 0"), tcp::DecodeStatus::bad_syntax);
  EXPECT_EQ(dec("P 1 0 0 0 0 0 0 0 0 READY extra"), tcp::DecodeStatus::bad_syntax);
  EXPECT_EQ(dec("P 1  0 0 0 0 0 0 0 0 READY"), tcp::DecodeStatus::bad_syntax);
  EXPECT_EQ(dec("P 1 0x10 0 0 0 0 0 0 0 READY"), tcp::DecodeStatus::bad_syntax);
  EXPECT_EQ(dec(" P 1 0 0 0 0 0 0 0 0 READY"), tcp::DecodeStatus::bad_syntax);
  EXPECT_EQ(dec("P 1 0 0 0 0 0 0 0 0 READY "), tcp::DecodeStatus::bad_syntax);
  EXPECT_EQ(dec(std::string_view("P 1 0 0\0 0 0 0 0 0 0 READY", 27)), tcp::DecodeStatus::bad_syntax);
  EXPECT_EQ(dec(""), tcp::DecodeStatus::bad_syntax);
  EXPECT_EQ(dec("HELLO x 0"), tcp::DecodeStatus::bad_field);
  EXPECT_EQ(dec("HELLO x"), tcp::DecodeStatus::bad_syntax);
  EXPECT_EQ(dec("Q 1"), tcp::DecodeStatus::unknown_message);
  EXPECT_EQ(dec(std::string(300, 'P')), tcp::DecodeStatus::bad_syntax);
}

TEST(TcpProtocolLineSplitter, SplitsAcrossFeedsAndDropsOverlongLines) {
  tcp::LineSplitter s;
  std::span<const char> line;
  const std::string a = "HELLO a 1\r\nP 1 2";
  s.feed(a.data(), a.size());
  ASSERT_EQ(s.next(line), tcp::LineSplitter::Next::line);
  EXPECT_EQ(std::string(line.data(), line.size()), "HELLO a 1\r");
  EXPECT_EQ(s.next(line), tcp::LineSplitter::Next::none);
  const std::string b = " 3\n";
  s.feed(b.data(), b.size());
  ASSERT_EQ(s.next(line), tcp::LineSplitter::Next::line);
  EXPECT_EQ(std::string(line.data(), line.size()), "P 1 2 3");
  // An overlong line, fed in pieces without a newline, is reported once and skipped.
  const std::string longpart(200, 'x');
  s.feed(longpart.data(), longpart.size());
  EXPECT_EQ(s.next(line), tcp::LineSplitter::Next::none);
  s.feed(longpart.data(), longpart.size());
  EXPECT_EQ(s.next(line), tcp::LineSplitter::Next::overlong);
  s.feed(longpart.data(), longpart.size());
  EXPECT_EQ(s.next(line), tcp::LineSplitter::Next::none);
  const std::string tail = "yyy\nH 1\n";
  s.feed(tail.data(), tail.size());
  ASSERT_EQ(s.next(line), tcp::LineSplitter::Next::line);
  EXPECT_EQ(std::string(line.data(), line.size()), "H 1");
  // An overlong line that arrives whole.
  const std::string whole = std::string(300, 'z') + "\nS 2\n";
  s.feed(whole.data(), whole.size());
  EXPECT_EQ(s.next(line), tcp::LineSplitter::Next::overlong);
  ASSERT_EQ(s.next(line), tcp::LineSplitter::Next::line);
  EXPECT_EQ(std::string(line.data(), line.size()), "S 2");
}

}  // namespace
