// The tcp robot backend's encoders and decoders (docs/protocols.md). Pure: no I/O, no heap,
// no exceptions; numbers through std::to_chars / std::from_chars (locale-independent).
#include "seamtrack/hal/tcp_protocol.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <string_view>
#include <system_error>

namespace seamtrack::hal::tcp {

namespace {

constexpr double kTwoPi = 6.283185307179586;

// Appends text to a fixed buffer; `ok` turns false (and stays) when it does not fit.
class Out {
 public:
  explicit Out(std::span<char> s) : s_(s) {}
  Out& str(std::string_view t) {
    if (!ok_ || t.size() > s_.size() - n_) {
      ok_ = false;
      return *this;
    }
    std::memcpy(s_.data() + n_, t.data(), t.size());
    n_ += t.size();
    return *this;
  }
  Out& num(double v) {
    if (!std::isfinite(v)) ok_ = false;
    if (!ok_) return *this;
    // Fixed point, 9 decimals (nm/s on the UR wire), trailing zeros removed: no exponent,
    // which URScript and simple PLC parsers may not read.
    char tmp[48];
    const auto r = std::abs(v) < 1e15 ? std::to_chars(tmp, tmp + sizeof tmp, v, std::chars_format::fixed, 9)
                                      : std::to_chars(tmp, tmp + sizeof tmp, v, std::chars_format::general, 17);
    if (r.ec != std::errc()) {
      ok_ = false;
      return *this;
    }
    std::string_view t(tmp, static_cast<std::size_t>(r.ptr - tmp));
    if (t.find('.') != std::string_view::npos && t.find('e') == std::string_view::npos) {
      while (t.back() == '0') t.remove_suffix(1);
      if (t.back() == '.') t.remove_suffix(1);
    }
    if (t == "-0") t = "0";
    return str(t);
  }
  template <typename I>
  Out& integer(I v) {
    if (!ok_) return *this;
    const auto r = std::to_chars(s_.data() + n_, s_.data() + s_.size(), v);
    if (r.ec != std::errc()) {
      ok_ = false;
      return *this;
    }
    n_ = static_cast<std::size_t>(r.ptr - s_.data());
    return *this;
  }
  std::size_t done() const { return ok_ ? n_ : 0; }

 private:
  std::span<char> s_;
  std::size_t n_ = 0;
  bool ok_ = true;
};

// Splits a line into tokens separated by exactly one space. False when a token is empty
// (leading, trailing or doubled space) or there are more than N.
template <std::size_t N>
bool split(std::string_view line, std::array<std::string_view, N>& tok, std::size_t& count) {
  count = 0;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= line.size(); ++i) {
    if (i == line.size() || line[i] == ' ') {
      if (i == start || count == N) return false;
      tok[count++] = line.substr(start, i - start);
      start = i + 1;
    }
  }
  return count > 0;
}

bool printable_or_space(std::string_view s) {
  return std::all_of(s.begin(), s.end(), [](char c) { return c >= ' ' && c < 127; });
}

// A decimal number as from_chars reads it; "nan"/"inf" parse (and are caught as not finite).
enum class Num : std::uint8_t { ok, syntax, not_finite };
Num parse_double(std::string_view t, double& v) {
  if (t.empty() || t.size() > 64) return Num::syntax;
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v, std::chars_format::general);
  if (r.ec == std::errc::result_out_of_range) return Num::not_finite;
  if (r.ec != std::errc() || r.ptr != t.data() + t.size()) return Num::syntax;
  return std::isfinite(v) ? Num::ok : Num::not_finite;
}

template <typename U>
bool parse_unsigned(std::string_view t, U& v) {
  if (t.empty() || t.size() > 20 || t[0] == '-' || t[0] == '+') return false;
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v, 10);
  return r.ec == std::errc() && r.ptr == t.data() + t.size();
}

std::uint64_t load_be64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return v;
}
void store_be64(std::uint8_t* p, std::uint64_t v) {
  for (int i = 7; i >= 0; --i) {
    p[i] = static_cast<std::uint8_t>(v & 0xFFU);
    v >>= 8;
  }
}
double load_double(std::span<const std::uint8_t> m, std::size_t off) {
  return std::bit_cast<double>(load_be64(m.data() + off));
}
void store_double(std::span<std::uint8_t> m, std::size_t off, double v) {
  store_be64(m.data() + off, std::bit_cast<std::uint64_t>(v));
}

// A double that must hold a whole number in [lo, hi].
bool whole(double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi && std::floor(v) == v; }

}  // namespace

const char* to_string(DecodeStatus s) noexcept {
  switch (s) {
    case DecodeStatus::ok: return "ok";
    case DecodeStatus::bad_size: return "bad message size";
    case DecodeStatus::bad_syntax: return "bad syntax";
    case DecodeStatus::not_finite: return "non-finite value";
    case DecodeStatus::outside_workspace: return "position outside robot.workspace";
    case DecodeStatus::bad_rotation: return "invalid rotation";
    case DecodeStatus::bad_field: return "invalid integer field";
    case DecodeStatus::unknown_message: return "unknown message";
  }
  return "unknown";
}

Transform PoseReading::base_T_tool() const {
  return make_transform(matrix_from_rotation_vector(rotation_vector_rad), position_mm);
}

DecodeStatus validate_pose(const PoseReading& p, const Workspace& ws) noexcept {
  if (!p.position_mm.allFinite() || !p.rotation_vector_rad.allFinite()) return DecodeStatus::not_finite;
  if ((p.position_mm.array() < ws.min_mm.array()).any() || (p.position_mm.array() > ws.max_mm.array()).any())
    return DecodeStatus::outside_workspace;
  if (p.rotation_vector_rad.norm() > kTwoPi) return DecodeStatus::bad_rotation;
  return DecodeStatus::ok;
}

// ---------------------------------------------------------------------------------------
namespace ur {

long message_size(std::span<const std::uint8_t> buf) noexcept {
  if (buf.size() < 4) return 0;
  const std::uint32_t u = (std::uint32_t{buf[0]} << 24) | (std::uint32_t{buf[1]} << 16) |
                          (std::uint32_t{buf[2]} << 8) | std::uint32_t{buf[3]};
  if (u < kMinMessageBytes || u > kMaxMessageBytes) return -1;
  return static_cast<long>(u);
}

DecodeStatus decode_state(std::span<const std::uint8_t> msg, const Workspace& ws, State& out) noexcept {
  const long size = message_size(msg);
  if (size <= 0 || static_cast<std::size_t>(size) != msg.size()) return DecodeStatus::bad_size;
  State s;
  s.controller_time_s = load_double(msg, kOffsetTime);
  if (!std::isfinite(s.controller_time_s)) return DecodeStatus::not_finite;
  double v[6];
  for (std::size_t i = 0; i < 6; ++i) v[i] = load_double(msg, kOffsetToolVectorActual + 8 * i);
  s.pose.position_mm = Vec3(v[0], v[1], v[2]) * 1000.0;
  s.pose.rotation_vector_rad = Vec3(v[3], v[4], v[5]);
  const DecodeStatus p = validate_pose(s.pose, ws);
  if (p != DecodeStatus::ok) return p;
  const double di = load_double(msg, kOffsetDigitalInputs);
  const double dout = load_double(msg, kOffsetDigitalOutputs);
  const double rm = load_double(msg, kOffsetRobotMode);
  const double sm = load_double(msg, kOffsetSafetyMode);
  if (!std::isfinite(di) || !std::isfinite(dout) || !std::isfinite(rm) || !std::isfinite(sm))
    return DecodeStatus::not_finite;
  constexpr double kBitsMax = 4294967295.0;
  if (!whole(di, 0, kBitsMax) || !whole(dout, 0, kBitsMax) || !whole(rm, -10, 100) || !whole(sm, 0, 100))
    return DecodeStatus::bad_field;
  s.digital_inputs = static_cast<std::uint32_t>(di);
  s.digital_outputs = static_cast<std::uint32_t>(dout);
  s.robot_mode = static_cast<int>(rm);
  s.safety_mode = static_cast<int>(sm);
  out = s;
  return DecodeStatus::ok;
}

std::size_t encode_state(const State& s, std::size_t size, std::span<std::uint8_t> out) noexcept {
  if (size < kMinMessageBytes || size > kMaxMessageBytes || out.size() < size) return 0;
  std::span<std::uint8_t> m = out.first(size);
  std::fill(m.begin(), m.end(), std::uint8_t{0});
  const auto u = static_cast<std::uint32_t>(size);
  m[0] = static_cast<std::uint8_t>(u >> 24);
  m[1] = static_cast<std::uint8_t>(u >> 16);
  m[2] = static_cast<std::uint8_t>(u >> 8);
  m[3] = static_cast<std::uint8_t>(u);
  store_double(m, kOffsetTime, s.controller_time_s);
  for (std::size_t i = 0; i < 3; ++i) {
    store_double(m, kOffsetToolVectorActual + 8 * i, s.pose.position_mm[static_cast<Eigen::Index>(i)] / 1000.0);
    store_double(m, kOffsetToolVectorActual + 24 + 8 * i, s.pose.rotation_vector_rad[static_cast<Eigen::Index>(i)]);
  }
  store_double(m, kOffsetDigitalInputs, static_cast<double>(s.digital_inputs));
  store_double(m, kOffsetDigitalOutputs, static_cast<double>(s.digital_outputs));
  store_double(m, kOffsetRobotMode, static_cast<double>(s.robot_mode));
  store_double(m, kOffsetSafetyMode, static_cast<double>(s.safety_mode));
  store_double(m, kOffsetProgramState, 1.0);
  return size;
}

std::size_t encode_speedl(const Twist& cmd, double accel_mm_s2, double time_s, std::span<char> out) noexcept {
  Out o(out);
  o.str("speedl([");
  for (Eigen::Index i = 0; i < 3; ++i) o.num(cmd.linear_mm_s[i] / 1000.0).str(",");
  for (Eigen::Index i = 0; i < 3; ++i) o.num(cmd.angular_rad_s[i]).str(i < 2 ? "," : "");
  o.str("],").num(accel_mm_s2 / 1000.0).str(",").num(time_s).str(")\n");
  return o.done();
}

std::size_t encode_stopl(double accel_mm_s2, std::span<char> out) noexcept {
  Out o(out);
  o.str("stopl(").num(accel_mm_s2 / 1000.0).str(")\n");
  return o.done();
}

std::size_t encode_set_digital_out(int index, bool value, std::span<char> out) noexcept {
  if (index < 0 || index >= kStandardOutputs) return 0;
  Out o(out);
  o.str("sec seamtrack_io():\n  set_standard_digital_out(").integer(index).str(value ? ",True)\nend\n" : ",False)\nend\n");
  return o.done();
}

}  // namespace ur

// ---------------------------------------------------------------------------------------
namespace generic {

namespace {
std::string_view strip(std::span<const char> line) {
  std::string_view s(line.data(), line.size());
  if (!s.empty() && s.back() == '\r') s.remove_suffix(1);
  return s;
}
}  // namespace

DecodeStatus decode_line(std::span<const char> line, const Workspace& ws, Reply& out) noexcept {
  const std::string_view s = strip(line);
  if (s.size() >= kMaxLineBytes || !printable_or_space(s)) return DecodeStatus::bad_syntax;
  std::array<std::string_view, 12> t{};
  std::size_t n = 0;
  if (!split(s, t, n)) return DecodeStatus::bad_syntax;
  if (t[0] == "HELLO") {
    if (n != 3 || t[1].size() > 32) return DecodeStatus::bad_syntax;
    int v = 0;
    if (!parse_unsigned(t[2], v) || v < 1 || v > 999) return DecodeStatus::bad_field;
    out.kind = LineKind::hello;
    out.hello.version = v;
    return DecodeStatus::ok;
  }
  if (t[0] == "P") {
    if (n != 11) return DecodeStatus::bad_syntax;
    PoseReply r;
    if (!parse_unsigned(t[1], r.sequence)) return DecodeStatus::bad_field;
    double v[6];
    for (std::size_t i = 0; i < 6; ++i) {
      const Num k = parse_double(t[2 + i], v[i]);
      if (k == Num::syntax) return DecodeStatus::bad_syntax;
      if (k == Num::not_finite) return DecodeStatus::not_finite;
    }
    r.pose.position_mm = Vec3(v[0], v[1], v[2]);
    r.pose.rotation_vector_rad = Vec3(v[3], v[4], v[5]);
    const DecodeStatus p = validate_pose(r.pose, ws);
    if (p != DecodeStatus::ok) return p;
    if (!parse_unsigned(t[8], r.digital_inputs) || !parse_unsigned(t[9], r.digital_outputs))
      return DecodeStatus::bad_field;
    if (t[10] == "READY")
      r.status = ControllerStatus::ready;
    else if (t[10] == "HALT")
      r.status = ControllerStatus::halt;
    else
      return DecodeStatus::bad_field;
    out.kind = LineKind::pose;
    out.pose = r;
    return DecodeStatus::ok;
  }
  return DecodeStatus::unknown_message;
}

std::size_t encode_hello(std::span<char> out) noexcept {
  Out o(out);
  o.str("HELLO seamtrack ").integer(kVersion).str("\n");
  return o.done();
}

std::size_t encode_velocity(std::uint32_t seq, const Twist& cmd, std::span<char> out) noexcept {
  Out o(out);
  o.str("V ").integer(seq);
  for (Eigen::Index i = 0; i < 3; ++i) o.str(" ").num(cmd.linear_mm_s[i]);
  for (Eigen::Index i = 0; i < 3; ++i) o.str(" ").num(cmd.angular_rad_s[i]);
  o.str("\n");
  return o.done();
}

std::size_t encode_stop(std::uint32_t seq, std::span<char> out) noexcept {
  Out o(out);
  o.str("S ").integer(seq).str("\n");
  return o.done();
}

std::size_t encode_heartbeat(std::uint32_t seq, std::span<char> out) noexcept {
  Out o(out);
  o.str("H ").integer(seq).str("\n");
  return o.done();
}

std::size_t encode_set_output(int index, bool value, std::span<char> out) noexcept {
  if (index < 0 || index >= kIoBits) return 0;
  Out o(out);
  o.str("O ").integer(index).str(value ? " 1\n" : " 0\n");
  return o.done();
}

std::size_t encode_controller_hello(int version, std::span<char> out) noexcept {
  Out o(out);
  o.str("HELLO fake-controller ").integer(version).str("\n");
  return o.done();
}

std::size_t encode_pose_reply(const PoseReply& r, std::span<char> out) noexcept {
  Out o(out);
  o.str("P ").integer(r.sequence);
  for (Eigen::Index i = 0; i < 3; ++i) o.str(" ").num(r.pose.position_mm[i]);
  for (Eigen::Index i = 0; i < 3; ++i) o.str(" ").num(r.pose.rotation_vector_rad[i]);
  o.str(" ").integer(r.digital_inputs).str(" ").integer(r.digital_outputs);
  o.str(r.status == ControllerStatus::ready ? " READY\n" : " HALT\n");
  return o.done();
}

DecodeStatus decode_command(std::span<const char> line, Command& out) noexcept {
  const std::string_view s = strip(line);
  if (s.size() >= kMaxLineBytes || !printable_or_space(s)) return DecodeStatus::bad_syntax;
  std::array<std::string_view, 8> t{};
  std::size_t n = 0;
  if (!split(s, t, n)) return DecodeStatus::bad_syntax;
  Command c;
  if (t[0] == "HELLO") {
    if (n != 3) return DecodeStatus::bad_syntax;
    c.kind = 'L';
    if (!parse_unsigned(t[2], c.version)) return DecodeStatus::bad_field;
  } else if (t[0] == "V") {
    if (n != 8) return DecodeStatus::bad_syntax;
    c.kind = 'V';
    if (!parse_unsigned(t[1], c.sequence)) return DecodeStatus::bad_field;
    double v[6];
    for (std::size_t i = 0; i < 6; ++i) {
      const Num k = parse_double(t[2 + i], v[i]);
      if (k != Num::ok) return k == Num::syntax ? DecodeStatus::bad_syntax : DecodeStatus::not_finite;
    }
    c.twist.linear_mm_s = Vec3(v[0], v[1], v[2]);
    c.twist.angular_rad_s = Vec3(v[3], v[4], v[5]);
  } else if (t[0] == "S" || t[0] == "H") {
    if (n != 2) return DecodeStatus::bad_syntax;
    c.kind = t[0][0];
    if (!parse_unsigned(t[1], c.sequence)) return DecodeStatus::bad_field;
  } else if (t[0] == "O") {
    if (n != 3) return DecodeStatus::bad_syntax;
    c.kind = 'O';
    if (!parse_unsigned(t[1], c.index) || c.index >= kIoBits) return DecodeStatus::bad_field;
    if (t[2] != "0" && t[2] != "1") return DecodeStatus::bad_field;
    c.value = t[2] == "1";
  } else {
    return DecodeStatus::unknown_message;
  }
  out = c;
  return DecodeStatus::ok;
}

}  // namespace generic

// ---------------------------------------------------------------------------------------
std::size_t LineSplitter::feed(const char* data, std::size_t n) noexcept {
  if (begin_ > 0 && end_ + n > kCapacity) {  // compact
    std::memmove(buf_, buf_ + begin_, end_ - begin_);
    end_ -= begin_;
    begin_ = 0;
  }
  const std::size_t take = std::min(n, kCapacity - end_);
  if (take > 0) std::memcpy(buf_ + end_, data, take);
  end_ += take;
  return take;
}

LineSplitter::Next LineSplitter::next(std::span<const char>& line) noexcept {
  for (;;) {
    const char* b = buf_ + begin_;
    const std::size_t avail = end_ - begin_;
    const void* nl = avail > 0 ? std::memchr(b, '\n', avail) : nullptr;
    if (!nl) {
      // No complete line: an incomplete one that is already too long is dropped.
      if (avail >= generic::kMaxLineBytes) {
        begin_ = end_ = 0;
        const bool first = !discarding_;
        discarding_ = true;
        if (first) return Next::overlong;
      }
      if (begin_ == end_) begin_ = end_ = 0;
      return Next::none;
    }
    const auto len = static_cast<std::size_t>(static_cast<const char*>(nl) - b);
    begin_ += len + 1;
    if (discarding_) {  // the tail of an overlong line
      discarding_ = false;
      continue;
    }
    if (len + 1 > generic::kMaxLineBytes) return Next::overlong;
    line = std::span<const char>(b, len);
    return Next::line;
  }
}

}  // namespace seamtrack::hal::tcp
