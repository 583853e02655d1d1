#include "seamtrack/sim/sim_welder.hpp"

namespace seamtrack::sim {

hal::WelderCommandStatus SimWelder::arc_on(double t_s) noexcept {
  std::lock_guard lk(m_);
  if (!requested_) {
    requested_ = true;
    changed_s_ = t_s;
  }
  return hal::WelderCommandStatus::ok;
}

hal::WelderCommandStatus SimWelder::arc_off(double t_s) noexcept {
  std::lock_guard lk(m_);
  last_off_s_ = t_s;
  if (requested_) {
    requested_ = false;
    changed_s_ = t_s;
  }
  // Switching the arc off acknowledges a welder fault that is active now.
  if (faults_.active(FaultType::arc_fault, t_s)) fault_cleared_s_ = t_s;
  return hal::WelderCommandStatus::ok;
}

hal::WelderState SimWelder::state(double t_s) const noexcept {
  std::lock_guard lk(m_);
  hal::WelderState s;
  s.t_s = t_s;
  s.arc_requested = requested_;
  const Fault* f = faults_.active(FaultType::arc_fault, t_s);
  if (f && !(fault_cleared_s_ >= f->at_s && fault_cleared_s_ <= t_s)) {
    s.arc = hal::ArcState::fault;
    return s;
  }
  if (requested_) {
    s.arc = (t_s - changed_s_ >= p_.arc_on_delay_s) ? hal::ArcState::on : hal::ArcState::off;
  } else {
    s.arc = (changed_s_ >= 0 && t_s - changed_s_ < p_.arc_off_delay_s) ? hal::ArcState::on : hal::ArcState::off;
  }
  if (s.arc == hal::ArcState::on) {
    s.has_current = true;
    s.current_a = p_.nominal_current_a;
  }
  return s;
}

double SimWelder::last_arc_off_command_s() const noexcept {
  std::lock_guard lk(m_);
  return last_off_s_;
}

}  // namespace seamtrack::sim
