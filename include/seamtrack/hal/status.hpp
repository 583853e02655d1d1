#pragma once
#include <string>

namespace seamtrack::hal {

/// Result of a start-up call (open, connect, start): allocation is allowed there, so it
/// carries a full message naming what failed.
struct StartupStatus {
  bool ok = true;
  std::string message;
  static StartupStatus success() { return {}; }
  static StartupStatus failure(std::string m) { return {false, std::move(m)}; }
  explicit operator bool() const { return ok; }
};

}  // namespace seamtrack::hal
