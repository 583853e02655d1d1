#pragma once
// Digital I/O of a robot controller (or PLC) reached through a robot backend: what the
// robot_io welder switches the arc with (e.g. UR `set_digital_out`).
#include <cstdint>

namespace seamtrack::hal {

enum class IoStatus : std::uint8_t {
  ok,         // sent (or queued for the backend's next cycle, which sends it within one cycle)
  no_such_io, // the index is outside what the controller offers
  link_down,  // not connected: nothing was sent
};
const char* to_string(IoStatus s);

/// Threads: the supervisor calls these (and the daemon's main loop may call
/// set_digital_out(.., false, ..) when the supervisor is stuck). Steady state: no allocation,
/// no exceptions, no blocking for longer than one controller cycle.
class DigitalIo {
 public:
  virtual ~DigitalIo() = default;
  /// Sets digital output `index`. Setting the same value again is harmless (idempotent).
  virtual IoStatus set_digital_out(int index, bool value, double t_s) noexcept = 0;
  /// Latest known value of digital input `index`; false if unknown (nothing read yet, link
  /// down, no such input).
  virtual bool digital_in(int index, bool& value) const noexcept = 0;
  /// Latest value of digital output `index` as the controller reports it back; false if
  /// unknown.
  virtual bool digital_out(int index, bool& value) const noexcept = 0;
};

}  // namespace seamtrack::hal
