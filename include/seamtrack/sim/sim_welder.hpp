#pragma once
// The simulated welder: arc on/off with delays, a nominal current while burning, and the
// scripted arc_fault.
#include "seamtrack/hal/welder.hpp"
#include "seamtrack/sim/faults.hpp"

#include <atomic>
#include <mutex>

namespace seamtrack::sim {

struct SimWelderParams {
  double arc_on_delay_s = 0.05;
  double arc_off_delay_s = 0.005;
  double nominal_current_a = 160;
};

class SimWelder final : public hal::Welder {
 public:
  SimWelder(const SimWelderParams& p, const FaultSchedule& faults) : p_(p), faults_(faults) {}
  hal::StartupStatus connect() override { return hal::StartupStatus::success(); }
  hal::WelderCommandStatus arc_on(double t_s) noexcept override;
  hal::WelderCommandStatus arc_off(double t_s) noexcept override;
  hal::WelderState state(double t_s) const noexcept override;

  /// Time of the last arc-off command, or a negative number if none (for measuring reaction).
  double last_arc_off_command_s() const noexcept;

 private:
  SimWelderParams p_;
  const FaultSchedule& faults_;
  mutable std::mutex m_;
  bool requested_ = false;
  double changed_s_ = -1;  // when the request last changed
  double fault_cleared_s_ = -1;
  double last_off_s_ = -1;
};

}  // namespace seamtrack::sim
