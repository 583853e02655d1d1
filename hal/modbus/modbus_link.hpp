#pragma once
// What the modbus robot and welder share: a libmodbus context per thread, errno -> status,
// (the preallocated error texts are hal/error_text.hpp).
//
// libmodbus contexts are not thread-safe: each is used by one thread at a time (the I/O
// thread owns its own; the stop()/arc_off() path owns another, behind a try-lock).
#include "seamtrack/hal/error_text.hpp"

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

// The error texts: seamtrack/hal/error_text.hpp.
using hal::ErrorRing;
using hal::LastError;

/// Splits seconds into libmodbus' (sec, usec).
void set_timeouts(modbus_t* ctx, double response_timeout_s) noexcept;

}  // namespace seamtrack::hal::modbus
