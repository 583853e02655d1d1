#pragma once
// Arc/welder HAL.
#include "seamtrack/hal/status.hpp"

#include <cstdint>

namespace seamtrack::hal {

enum class ArcState : std::uint8_t { off, on, fault };
const char* to_string(ArcState s);

struct WelderState {
  ArcState arc = ArcState::off;
  bool arc_requested = false;  // what we last asked for (on/off delays make these differ)
  bool has_current = false;
  double current_a = 0;        // valid when has_current
  double t_s = 0;
};

enum class WelderCommandStatus : std::uint8_t { ok, failed, link_down };

/// Threads: only the supervisor thread switches the arc and reads its state (the daemon's main
/// loop may call arc_off() too, when the supervisor itself is stuck). arc_off() is idempotent
/// and is the first thing sent on any fault (docs/safety.md).
class Welder {
 public:
  virtual ~Welder() = default;
  virtual StartupStatus connect() = 0;
  // Steady state: no allocation, no exceptions.
  virtual WelderCommandStatus arc_on(double t_s) noexcept = 0;
  virtual WelderCommandStatus arc_off(double t_s) noexcept = 0;
  virtual WelderState state(double t_s) const noexcept = 0;
  /// What went wrong last (a static or preallocated string, valid until the next call);
  /// empty when nothing went wrong.
  virtual const char* last_error() const noexcept { return ""; }
};

}  // namespace seamtrack::hal
