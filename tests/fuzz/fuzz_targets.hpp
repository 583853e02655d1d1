#pragma once
// The bodies of the tcp protocol fuzz targets, shared by the libFuzzer entry points
// (fuzz_*.cpp, -DSEAMTRACK_FUZZ=ON) and by the replay test of seamtrack_hal_tcp_tests, which
// runs every file of tests/fuzz/corpus/ and tests/fuzz/regressions/ through them. They feed
// the bytes to the parsers the way the backend does and check what a decoder accepts: an
// invariant that fails aborts (a crash for libFuzzer, a failed test for the replay).
#include "seamtrack/hal/tcp_protocol.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

namespace seamtrack::fuzz {

inline void require(bool ok) {
  if (!ok) std::abort();
}

inline void check_pose(const hal::tcp::PoseReading& p, const hal::tcp::Workspace& ws) {
  require(p.position_mm.allFinite() && p.rotation_vector_rad.allFinite());
  require((p.position_mm.array() >= ws.min_mm.array()).all() && (p.position_mm.array() <= ws.max_mm.array()).all());
  require(p.rotation_vector_rad.norm() <= 6.3);
  const Transform t = p.base_T_tool();
  require(t.matrix().allFinite());
  require((t.linear() * t.linear().transpose() - Mat3::Identity()).norm() < 1e-9);
}

/// The UR real-time stream: framed as the backend frames it (size field, then the message).
inline int fuzz_ur_state(const std::uint8_t* data, std::size_t size) {
  namespace ur = hal::tcp::ur;
  const hal::tcp::Workspace ws;
  std::span<const std::uint8_t> rest(data, size);
  ur::State st;
  // The whole input as one message (usually a bad size), then as a stream.
  if (ur::decode_state(rest, ws, st) == hal::tcp::DecodeStatus::ok) check_pose(st.pose, ws);
  while (!rest.empty()) {
    const long n = ur::message_size(rest);
    if (n <= 0) break;
    const auto sz = static_cast<std::size_t>(n);
    require(sz >= ur::kMinMessageBytes && sz <= ur::kMaxMessageBytes);
    if (rest.size() < sz) break;
    if (ur::decode_state(rest.first(sz), ws, st) == hal::tcp::DecodeStatus::ok) {
      check_pose(st.pose, ws);
      // What was decoded encodes back to a message that decodes the same.
      static std::uint8_t again[ur::kMaxMessageBytes];
      require(ur::encode_state(st, sz, again) == sz);
      ur::State st2;
      require(ur::decode_state(std::span<const std::uint8_t>(again, sz), ws, st2) == hal::tcp::DecodeStatus::ok);
      require(st2.digital_inputs == st.digital_inputs && st2.digital_outputs == st.digital_outputs);
      require((st2.pose.position_mm - st.pose.position_mm).norm() <= 1e-9 * (1 + st.pose.position_mm.norm()));
    }
    rest = rest.subspan(sz);
  }
  return 0;
}

/// The generic protocol: the bytes split into lines by LineSplitter (fed in chunks whose size
/// the first byte picks), each line through both decoders.
inline int fuzz_generic_line(const std::uint8_t* data, std::size_t size) {
  namespace g = hal::tcp::generic;
  const hal::tcp::Workspace ws;
  static hal::tcp::LineSplitter splitter;
  splitter.clear();
  const std::size_t chunk = size > 0 ? 1 + data[0] % 64 : 1;
  const char* p = reinterpret_cast<const char*>(data);
  std::size_t off = 0;
  while (off < size) {
    const std::size_t n = splitter.feed(p + off, std::min(chunk, size - off));
    off += n;
    std::span<const char> line;
    for (;;) {
      const auto k = splitter.next(line);
      if (k == hal::tcp::LineSplitter::Next::none) break;
      if (k == hal::tcp::LineSplitter::Next::overlong) continue;
      require(line.size() < g::kMaxLineBytes);
      g::Reply r;
      if (g::decode_line(line, ws, r) == hal::tcp::DecodeStatus::ok && r.kind == g::LineKind::pose) {
        check_pose(r.pose.pose, ws);
        char buf[g::kMaxLineBytes * 2];
        const std::size_t len = g::encode_pose_reply(r.pose, buf);
        require(len > 1 && buf[len - 1] == '\n');
        g::Reply r2;
        const auto d2 = g::decode_line(std::span<const char>(buf, len - 1), ws, r2);
        // Printing rounds to 9 decimals: a value on a limit may round just beyond it.
        require(d2 == hal::tcp::DecodeStatus::ok || d2 == hal::tcp::DecodeStatus::bad_rotation ||
                d2 == hal::tcp::DecodeStatus::outside_workspace);
        if (d2 == hal::tcp::DecodeStatus::ok) {
          require(r2.pose.sequence == r.pose.sequence && r2.pose.digital_inputs == r.pose.digital_inputs);
          require((r2.pose.pose.position_mm - r.pose.pose.position_mm).norm() < 1e-6 * (1 + r.pose.pose.position_mm.norm()));
        }
      }
      g::Command c;
      if (g::decode_command(line, c) == hal::tcp::DecodeStatus::ok && c.kind == 'V')
        require(c.twist.linear_mm_s.allFinite() && c.twist.angular_rad_s.allFinite());
    }
    if (n == 0) break;  // cannot happen: next() frees the buffer when it is full
  }
  return 0;
}

}  // namespace seamtrack::fuzz
