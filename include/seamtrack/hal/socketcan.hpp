#pragma once
// The SocketCAN welder (welder.backend: socketcan): arc on/off command frames, our heartbeat
// frame, the power source's status frames and the bus's error frames, over CAN_RAW.
//
// The frame encoding and decoding are plain functions (tested without a bus). The welder
// itself works on any file descriptor that reads and writes whole `struct can_frame`
// records: a CAN_RAW socket in the cell, a SOCK_SEQPACKET socketpair in the tests (this
// machine has no vcan module). docs/protocols.md describes the frames byte by byte.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/welder.hpp"

#include <linux/can.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

namespace seamtrack::hal::can {

/// The arc on/off command (welder.socketcan.command_id, arc_on_data / arc_off_data).
can_frame encode_arc_command(const config::SocketCanWelderConfig& c, bool on) noexcept;
/// Our heartbeat: 1 byte, a counter that wraps.
can_frame encode_heartbeat(const config::SocketCanWelderConfig& c, std::uint8_t counter) noexcept;

enum class FrameKind : std::uint8_t { status, bus_error, other, malformed };
struct Decoded {
  FrameKind kind = FrameKind::other;
  bool arc_on = false;  // status frames
  bool fault = false;   // status frames
  const char* what = "";  // bus errors and malformed status frames: a static description
};
/// Classifies a received frame: the power source's status frame (its arc and fault bits), a
/// CAN error frame (CAN_ERR_FLAG: bus-off, controller problems, no ACK, ...), or anything
/// else on the bus (ignored). A status frame too short for status_byte is malformed.
Decoded decode_frame(const config::SocketCanWelderConfig& c, const can_frame& f) noexcept;

/// Opens a CAN_RAW socket bound to the interface, receiving only the status id and error
/// frames. Returns the fd, or -1 with `error` naming what failed ("no CAN interface 'can0'
/// (No such device)", "cannot create a CAN socket (Address family not supported by
/// protocol): is the can kernel module loaded?").
int open_can_raw(const std::string& interface, int status_id, std::string& error);

/// Counters, readable from any thread.
struct Counters {
  std::atomic<std::uint64_t> sent{0}, send_failed{0}, status{0}, bus_errors{0}, malformed{0}, other{0};
};

class SocketCanWelder final : public Welder {
 public:
  /// fd: a CAN_RAW socket (or a test's socketpair end); owned and closed by the welder.
  SocketCanWelder(const config::SocketCanWelderConfig& c, Clock& clock, int fd);
  ~SocketCanWelder() override;
  SocketCanWelder(const SocketCanWelder&) = delete;
  SocketCanWelder& operator=(const SocketCanWelder&) = delete;

  /// Sends arc off, starts the heartbeat and the status reader, and waits up to
  /// status_timeout_ms for the first status frame (none: failure naming the id).
  StartupStatus connect() override;
  WelderCommandStatus arc_on(double t_s) noexcept override;
  /// Idempotent: sends the arc-off frame every time it is called.
  WelderCommandStatus arc_off(double t_s) noexcept override;
  /// fault when: the status frame's fault bit is set, no status frame for status_timeout_ms,
  /// a bus error frame was seen (latched until the next arc_off), or the socket failed.
  WelderState state(double t_s) const noexcept override;
  const char* last_error() const noexcept override { return error_.load(std::memory_order_acquire); }
  const Counters& counters() const noexcept { return counters_; }

 private:
  void io_main() noexcept;
  bool send(const can_frame& f) noexcept;

  const config::SocketCanWelderConfig c_;
  Clock& clock_;
  const int fd_;
  Counters counters_;
  std::atomic<bool> requested_{false}, status_arc_{false}, status_fault_{false};
  std::atomic<bool> bus_error_{false}, socket_failed_{false}, running_{false};
  std::atomic<double> last_status_s_{-1.0};
  mutable std::atomic<const char*> error_{""};
  std::thread io_;
};

}  // namespace seamtrack::hal::can
