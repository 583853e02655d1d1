#pragma once
// Encoders and decoders of the tcp robot backend's two dialects (docs/protocols.md,
// sections "tcp-ur" and "tcp-generic"). Pure functions: no I/O, no allocation, no
// exceptions; every decoder validates what it returns (finite, inside the workspace, a
// rotation) so that the backend, the tests and the fuzzers call exactly the same code.
//
// Units: the decoders return mm, s, rad; the encoders take mm/s, rad/s, mm/s² and write the
// device's units (UR: m/s, rad/s, m/s²; generic: mm/s, rad/s).
#include "seamtrack/core/pose.hpp"
#include "seamtrack/hal/robot.hpp"

#include <cstddef>
#include <cstdint>
#include <span>

namespace seamtrack::hal::tcp {

/// Box that every received position must lie in (robot.workspace), base frame, mm.
struct Workspace {
  Vec3 min_mm = Vec3::Constant(-3000);
  Vec3 max_mm = Vec3::Constant(3000);
};

enum class DecodeStatus : std::uint8_t {
  ok,
  bad_size,           // ur: message size field outside the accepted range
  bad_syntax,         // generic: not a line of the grammar (or too long)
  not_finite,         // a NaN or an infinity where a number belongs
  outside_workspace,  // position outside robot.workspace
  bad_rotation,       // rotation vector longer than 2π (no controller reports that)
  bad_field,          // an integer field (bits, modes, sequence) that is not one
  unknown_message,    // generic: a well-formed line of a kind this version does not know
};
const char* to_string(DecodeStatus s) noexcept;

/// A pose as the decoders return it: position (mm) and rotation vector (axis × angle, rad),
/// both in the base frame, already validated.
struct PoseReading {
  Vec3 position_mm = Vec3::Zero();
  Vec3 rotation_vector_rad = Vec3::Zero();
  Transform base_T_tool() const;
};

/// Common checks: finite, inside `ws`, |rv| <= 2π.
DecodeStatus validate_pose(const PoseReading& p, const Workspace& ws) noexcept;

// ---------------------------------------------------------------------------------------
// ur: Universal Robots, real-time interface (port 30003) of CB3 3.5+ and e-Series 5.x.
namespace ur {

// Byte offsets in one real-time message (from its first byte, the size field included).
inline constexpr std::size_t kOffsetMessageSize = 0;     // int32, big-endian, whole message
inline constexpr std::size_t kOffsetTime = 4;            // double: controller uptime, s
inline constexpr std::size_t kOffsetToolVectorActual = 444;  // 6 doubles: x y z (m), rx ry rz (rad)
inline constexpr std::size_t kOffsetDigitalInputs = 684;     // double holding the input bits
inline constexpr std::size_t kOffsetRobotMode = 756;         // double
inline constexpr std::size_t kOffsetSafetyMode = 812;        // double
inline constexpr std::size_t kOffsetDigitalOutputs = 1044;   // double holding the output bits
inline constexpr std::size_t kOffsetProgramState = 1052;     // double
/// Smallest message accepted (ends after Program state); CB3 3.5 sends 1108, e-Series 1116
/// or more. The largest accepted (a bound against a corrupt size field).
inline constexpr std::size_t kMinMessageBytes = 1060;
inline constexpr std::size_t kMaxMessageBytes = 4096;
/// Standard digital outputs (set_standard_digital_out): 0 … 7. Input and output bits read
/// back: 0 … 7 standard, 8 … 15 configurable, 16 … 17 tool.
inline constexpr int kStandardOutputs = 8;
inline constexpr int kIoBits = 18;

inline constexpr int kRobotModeRunning = 7;
inline constexpr int kSafetyModeNormal = 1;
inline constexpr int kSafetyModeReduced = 2;

struct State {
  double controller_time_s = 0;
  PoseReading pose;  // mm, rad
  std::uint32_t digital_inputs = 0;
  std::uint32_t digital_outputs = 0;
  int robot_mode = 0;
  int safety_mode = 0;
  /// Running and in normal or reduced safety mode: the robot follows speedl.
  bool ready() const noexcept {
    return robot_mode == kRobotModeRunning &&
           (safety_mode == kSafetyModeNormal || safety_mode == kSafetyModeReduced);
  }
};

/// Reads the size field at the start of `buf`. Returns the whole message's size in bytes
/// (kMinMessageBytes … kMaxMessageBytes), 0 when fewer than 4 bytes are there, or -1 when
/// the size is outside the accepted range (the stream cannot be resynchronised).
long message_size(std::span<const std::uint8_t> buf) noexcept;

/// Decodes one whole message (exactly message_size() bytes) into `out` (unchanged unless ok).
DecodeStatus decode_state(std::span<const std::uint8_t> msg, const Workspace& ws, State& out) noexcept;

/// Writes a message of `size` bytes (>= kMinMessageBytes) holding `s`, zeros elsewhere, for
/// tests, fuzz seeds and fake controllers. Returns size, or 0 if `out` is too small.
std::size_t encode_state(const State& s, std::size_t size, std::span<std::uint8_t> out) noexcept;

// URScript lines ('\n'-terminated). Each returns the length written (no terminating NUL is
// counted), or 0 when `out` is too small or an argument is not finite.
/// speedl([vx, vy, vz, wx, wy, wz], a, t): m/s, rad/s, m/s², s.
std::size_t encode_speedl(const Twist& cmd, double accel_mm_s2, double time_s, std::span<char> out) noexcept;
/// stopl(a): m/s².
std::size_t encode_stopl(double accel_mm_s2, std::span<char> out) noexcept;
/// A secondary program (does not interrupt the running speedl):
/// "sec seamtrack_io():\n  set_standard_digital_out(n, True)\nend\n". n in 0 … 7.
std::size_t encode_set_digital_out(int index, bool value, std::span<char> out) noexcept;

}  // namespace ur

// ---------------------------------------------------------------------------------------
// generic: seamtrack's line protocol, version 1.
namespace generic {

inline constexpr int kVersion = 1;
inline constexpr std::size_t kMaxLineBytes = 256;  // '\n' included
inline constexpr int kIoBits = 64;

enum class ControllerStatus : std::uint8_t { ready, halt };

struct Hello {
  int version = 0;
};
struct PoseReply {
  std::uint32_t sequence = 0;  // last V/S sequence the controller acted on (0: none yet)
  PoseReading pose;            // mm, rad
  std::uint64_t digital_inputs = 0;
  std::uint64_t digital_outputs = 0;
  ControllerStatus status = ControllerStatus::ready;
};
enum class LineKind : std::uint8_t { hello, pose };
struct Reply {
  LineKind kind = LineKind::pose;
  Hello hello;
  PoseReply pose;
};

/// Decodes one line from the controller, without its '\n' (a trailing '\r' is accepted).
DecodeStatus decode_line(std::span<const char> line, const Workspace& ws, Reply& out) noexcept;

// Lines to the controller ('\n'-terminated). Each returns the length written, or 0 when
// `out` is too small or an argument is not finite.
std::size_t encode_hello(std::span<char> out) noexcept;                     // HELLO seamtrack 1
std::size_t encode_velocity(std::uint32_t seq, const Twist& cmd, std::span<char> out) noexcept;  // V ...
std::size_t encode_stop(std::uint32_t seq, std::span<char> out) noexcept;   // S seq
std::size_t encode_heartbeat(std::uint32_t seq, std::span<char> out) noexcept;  // H seq
std::size_t encode_set_output(int index, bool value, std::span<char> out) noexcept;  // O i 0|1

// The controller's side, for tests, fuzz seeds and fake controllers.
std::size_t encode_controller_hello(int version, std::span<char> out) noexcept;  // HELLO name v
std::size_t encode_pose_reply(const PoseReply& r, std::span<char> out) noexcept;  // P ...

/// A parsed line from the client (what a controller receives); for the fake controllers of
/// the tests and for integrators' reference.
struct Command {
  char kind = 0;  // 'V', 'S', 'H', 'O', or 'L' for the HELLO line
  std::uint32_t sequence = 0;
  Twist twist;
  int index = 0;
  bool value = false;
  int version = 0;
};
DecodeStatus decode_command(std::span<const char> line, Command& out) noexcept;

}  // namespace generic

/// Splits a byte stream into '\n'-terminated lines without allocation: feed() appends
/// received bytes, next() hands out whole lines (without the '\n'). A line longer than
/// kMaxLineBytes is discarded up to its '\n' and reported once as an overlong line.
class LineSplitter {
 public:
  static constexpr std::size_t kCapacity = 4096;
  /// Appends; returns how many bytes were taken (less than n only when the buffer is full
  /// of incomplete data, which next() then discards as overlong).
  std::size_t feed(const char* data, std::size_t n) noexcept;
  enum class Next : std::uint8_t { none, line, overlong };
  Next next(std::span<const char>& line) noexcept;
  void clear() noexcept { begin_ = end_ = 0; discarding_ = false; }

 private:
  char buf_[kCapacity];
  std::size_t begin_ = 0, end_ = 0;
  bool discarding_ = false;
};

}  // namespace seamtrack::hal::tcp
