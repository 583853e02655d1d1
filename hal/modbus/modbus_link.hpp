#pragma once
// What the modbus robot and welder share: a libmodbus context per thread, errno -> status,
// and preallocated error texts.
//
// libmodbus contexts are not thread-safe: each is used by one thread at a time (the I/O
// thread owns its own; the stop()/arc_off() path owns another, behind a try-lock).
#include <modbus.h>

#include <atomic>
#include <cstdarg>
#include <cstdint>
#include <string>

namespace seamtrack::hal::modbus {

struct Endpoint {
  std::string host;
  int port = 502;
  int unit_id = 1;
  double response_timeout_s = 0.02;
};

/// A configured, unconnected context (start-up: allocates); nullptr with `error` set.
modbus_t* new_context(const Endpoint& ep, std::string& error);
/// Start-up: both contexts of a backend, created and connected: `io` for the I/O thread and
/// `second` for the stop / arc-off path. "" on success, else the message, which names `who`
/// (the config section, e.g. "robot.modbus"), what the second connection is for and that
/// `peer` must accept two clients.
std::string open_pair(const Endpoint& ep, const std::string& who, const char* second_purpose, const char* peer,
                      modbus_t*& io, modbus_t*& second);
/// modbus_close + modbus_free; null is fine.
void free_context(modbus_t*& ctx) noexcept;

/// After a failed libmodbus call: true when the connection cannot be trusted any more
/// (socket errors, timeouts, a malformed or foreign reply), so it is closed and reopened;
/// false for a Modbus exception reply (the server answered: it refused the request).
bool is_transport_error(int err) noexcept;
/// The server closed the connection or refused it (a dead peer, not a late reply).
bool is_peer_gone(int err) noexcept;
/// A short name of the error class for messages.
const char* error_class(int err) noexcept;

/// Preallocated message texts written by one thread: format() fills the next of a few
/// fixed buffers and returns it (a reader holding an older pointer keeps a valid text until
/// the ring wraps). No allocation.
class ErrorRing {
 public:
  /// Formats into the next buffer; returns `current` unchanged when the text equals it.
  const char* format(const char* current, const char* fmt, ...) noexcept __attribute__((format(printf, 3, 4)));

 private:
  static constexpr int kSlots = 8;
  static constexpr int kLen = 320;
  char buf_[kSlots][kLen] = {};
  unsigned next_ = 0;
};

/// The last error of a backend: one pointer, written by any of its threads.
class LastError {
 public:
  const char* get() const noexcept { return p_.load(std::memory_order_acquire); }
  void set(const char* s) noexcept { p_.store(s, std::memory_order_release); }

 private:
  std::atomic<const char*> p_{""};
};

/// Splits seconds into libmodbus' (sec, usec).
void set_timeouts(modbus_t* ctx, double response_timeout_s) noexcept;

}  // namespace seamtrack::hal::modbus
