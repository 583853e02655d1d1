// The modbus welder: the arc on a coil of the power source (or the cell PLC), an optional
// arc-fault discrete input, arc-established input, fault-code register and heartbeat
// register (docs/protocols.md and docs/hardware.md, section modbus).
//
// Threads: connect() starts one I/O thread (its own libmodbus context) that writes the arc
// coil and the heartbeat and reads the inputs every cycle. arc_off() never waits for that
// thread: it clears the request (so the I/O thread's next write is "off") and writes the
// coil off itself on a second context, behind a try-lock (a concurrent arc_off() that finds
// it busy returns at once: the other one is sending the same "off"). On a fault the backend
// switches the arc off itself first, before anything else is sent.
#include "modbus_link.hpp"

#include "seamtrack/hal/backend_factories.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdint>
#include <thread>

namespace seamtrack::hal {

namespace {

using modbus::ErrorRing;
using modbus::LastError;

class ModbusWelder final : public Welder {
 public:
  ModbusWelder(const config::ModbusWelderConfig& cfg, Clock& clock) : cfg_(cfg), clock_(clock) {
    where_ = cfg_.host + ":" + std::to_string(cfg_.port);
  }

  ~ModbusWelder() override {
    quit_.store(true, std::memory_order_release);
    if (io_.joinable()) io_.join();
    if (off_ctx_ != nullptr) (void)arc_off(clock_.now_s());  // never leave the arc on
    modbus::free_context(io_ctx_);
    modbus::free_context(off_ctx_);
  }

  StartupStatus connect() override {
    if (io_.joinable()) return StartupStatus::failure("welder.modbus: connect() called twice");
    const modbus::Endpoint ep{cfg_.host, cfg_.port, cfg_.unit_id, cfg_.response_timeout_s};
    if (const std::string err = modbus::open_pair(ep, "welder.modbus", "arc-off", "the power source", io_ctx_, off_ctx_);
        !err.empty())
      return StartupStatus::failure(err);
    off_up_ = true;
    socket_up_ = true;
    last_answer_s_.store(clock_.now_s(), std::memory_order_release);
    if (!cycle()) return StartupStatus::failure(std::string("welder.modbus: first exchange failed: ") + error_.get());
    if (refused_.load(std::memory_order_acquire)) return StartupStatus::failure(error_.get());
    io_ = std::thread([this] { run(); });
    return StartupStatus::success();
  }

  WelderCommandStatus arc_on(double) noexcept override {
    if (!link_up()) {
      error_.set("welder.modbus: arc on refused: the link to the power source is down");
      return WelderCommandStatus::link_down;
    }
    if (faulted()) {
      error_.set("welder.modbus: arc on refused: the power source reports a fault");
      return WelderCommandStatus::failed;
    }
    want_on_.store(true, std::memory_order_release);  // the I/O thread writes it within one cycle
    return WelderCommandStatus::ok;
  }

  WelderCommandStatus arc_off(double) noexcept override {
    want_on_.store(false, std::memory_order_release);  // whatever happens below: off from now on
    if (off_busy_.test_and_set(std::memory_order_acquire)) return WelderCommandStatus::ok;  // being sent
    const bool sent = write_off();
    off_busy_.clear(std::memory_order_release);
    return sent ? WelderCommandStatus::ok : WelderCommandStatus::link_down;
  }

  WelderState state(double t_s) const noexcept override {
    WelderState w;
    w.t_s = t_s;
    w.arc_requested = want_on_.load(std::memory_order_acquire);
    if (!link_up() || faulted()) {
      w.arc = ArcState::fault;  // a fault reported, or the arc is out of our control
      return w;
    }
    const bool on = cfg_.arc_established_input ? established_.load(std::memory_order_acquire)
                                               : coil_.load(std::memory_order_acquire);
    w.arc = on ? ArcState::on : ArcState::off;
    return w;
  }

  const char* last_error() const noexcept override { return error_.get(); }

 private:
  bool link_up() const noexcept {
    return !peer_gone_.load(std::memory_order_acquire) &&
           clock_.now_s() - last_answer_s_.load(std::memory_order_acquire) <= cfg_.link_timeout_s &&
           !refused_.load(std::memory_order_acquire);
  }
  bool faulted() const noexcept {
    return fault_input_.load(std::memory_order_acquire) || fault_code_.load(std::memory_order_acquire) != 0;
  }

  /// The arc-off path's own write (off_busy_ held).
  bool write_off() noexcept {
    for (int attempt = 0; attempt < 2; ++attempt) {
      if (!off_up_) {
        if (modbus_connect(off_ctx_) != 0) {
          const int e = errno;
          modbus_close(off_ctx_);
          error_.set(off_ring_.format(error_.get(), "welder.modbus: arc off: cannot reconnect to %s (%s)",
                                      where_.c_str(), modbus_strerror(e)));
          return false;
        }
        off_up_ = true;
      }
      if (modbus_write_bit(off_ctx_, cfg_.arc_on_coil, 0) == 1) return true;
      const int e = errno;
      error_.set(off_ring_.format(error_.get(), "welder.modbus: arc off: writing coil %d failed (%s: %s)",
                                  cfg_.arc_on_coil, modbus::error_class(e), modbus_strerror(e)));
      if (!modbus::is_transport_error(e)) return false;
      modbus_close(off_ctx_);
      off_up_ = false;
    }
    return false;
  }

  void run() noexcept {
    double next = clock_.now_s();
    double backoff = cfg_.reconnect_min_s;
    double retry_at = next;
    int failures = 0;  // in a row: the first retry is at once, then with back-off
    auto failed = [&](int err) {
      if (modbus::is_peer_gone(err)) peer_gone_.store(true, std::memory_order_release);
      retry_at = clock_.now_s() + (failures == 0 ? 0.0 : backoff);
      if (failures > 0) backoff = std::min(backoff * 2, cfg_.reconnect_max_s);
      ++failures;
    };
    while (!quit_.load(std::memory_order_acquire)) {
      const double now = clock_.now_s();
      // Link lost: the arc is out of our control; it must be asked for again once it is back.
      if (!link_up()) want_on_.store(false, std::memory_order_release);
      if (!socket_up_) {
        if (now >= retry_at) {
          if (modbus_connect(io_ctx_) == 0) {
            socket_up_ = true;
            continue;  // the link is back once the server answers a whole cycle
          }
          const int e = errno;
          modbus_close(io_ctx_);
          was_good_ = false;
          error_.set(ring_.format(error_.get(), "welder.modbus: link lost; reconnecting to %s failed (%s); retrying",
                                  where_.c_str(), modbus_strerror(e)));
          failed(e);
        }
        sleep(next, std::min(next + cfg_.cycle_s, retry_at));
        continue;
      }
      if (cycle()) {
        peer_gone_.store(false, std::memory_order_release);
        failures = 0;
        backoff = cfg_.reconnect_min_s;
      } else {
        // Transport error: close; reconnect at once, then with back-off.
        modbus_close(io_ctx_);
        socket_up_ = false;
        failed(last_errno_);
      }
      sleep(next, next + cfg_.cycle_s);
    }
  }

  void sleep(double& next, double until) noexcept {
    const double now = clock_.now_s();
    next = until < now ? now : until;
    clock_.sleep_until(next);
  }

  bool cycle() noexcept {
    bool refused = false;
    // 1. The arc coil, as requested.
    const bool on = want_on_.load(std::memory_order_acquire) && !faulted();
    if (!request(modbus_write_bit(io_ctx_, cfg_.arc_on_coil, on ? 1 : 0) == 1, "writing the arc coil", "FC05",
                 cfg_.arc_on_coil, refused))
      return false;
    if (cfg_.heartbeat_register) {
      heartbeat_ = static_cast<std::uint16_t>(heartbeat_ + 1U);
      if (!request(modbus_write_register(io_ctx_, *cfg_.heartbeat_register, heartbeat_) == 1,
                   "writing the heartbeat", "FC06", *cfg_.heartbeat_register, refused))
        return false;
    }
    // 2. Faults first: switch the arc off before anything else when one appears.
    bool fault_in = false;
    if (cfg_.arc_fault_input) {
      std::uint8_t b = 0;
      if (!request(modbus_read_input_bits(io_ctx_, *cfg_.arc_fault_input, 1, &b) == 1, "reading the arc fault input",
                   "FC02", *cfg_.arc_fault_input, refused))
        return false;
      fault_in = b != 0;
    }
    std::uint16_t code = 0;
    if (cfg_.fault_register) {
      if (!request(modbus_read_registers(io_ctx_, *cfg_.fault_register, 1, &code) == 1, "reading the fault register",
                   "FC03", *cfg_.fault_register, refused))
        return false;
    }
    if ((fault_in || code != 0) && !faulted()) {
      want_on_.store(false, std::memory_order_release);
      // The reason first, then the fault: whoever sees the fault finds its reason.
      if (fault_in)
        error_.set(ring_.format(error_.get(), "welder.modbus: arc fault input %d is on: arc switched off",
                                *cfg_.arc_fault_input));
      else
        error_.set(ring_.format(error_.get(), "welder.modbus: power source fault, code %u (fault_register %d): arc "
                                "switched off", static_cast<unsigned>(code), *cfg_.fault_register));
      fault_input_.store(fault_in, std::memory_order_release);
      fault_code_.store(code, std::memory_order_release);
      (void)modbus_write_bit(io_ctx_, cfg_.arc_on_coil, 0);  // the first thing sent on a fault
    }
    fault_input_.store(fault_in, std::memory_order_release);
    fault_code_.store(code, std::memory_order_release);
    // 3. The arc's state.
    if (cfg_.arc_established_input) {
      std::uint8_t b = 0;
      if (!request(modbus_read_input_bits(io_ctx_, *cfg_.arc_established_input, 1, &b) == 1,
                   "reading the arc-established input", "FC02", *cfg_.arc_established_input, refused))
        return false;
      established_.store(b != 0, std::memory_order_release);
    }
    std::uint8_t c = 0;
    if (!request(modbus_read_bits(io_ctx_, cfg_.arc_on_coil, 1, &c) == 1, "reading the arc coil back", "FC01",
                 cfg_.arc_on_coil, refused))
      return false;
    coil_.store(c != 0, std::memory_order_release);
    last_answer_s_.store(clock_.now_s(), std::memory_order_release);
    refused_.store(refused, std::memory_order_release);
    // Everything fine again after a problem: nothing is wrong any more.
    const bool good = !refused && !fault_in && code == 0;
    if (good && !was_good_) error_.set("");
    was_good_ = good;
    return true;
  }

  bool request(bool ok, const char* what, const char* fc, int address, bool& refused) noexcept {
    if (ok) return true;
    const int e = errno;
    last_errno_ = e;
    was_good_ = false;
    error_.set(ring_.format(error_.get(), "welder.modbus: %s (%s, address %d) on %s failed: %s (%s)", what, fc, address,
                            where_.c_str(), modbus::error_class(e), modbus_strerror(e)));
    if (modbus::is_transport_error(e)) return false;
    refused = true;
    return true;
  }

  const config::ModbusWelderConfig cfg_;
  Clock& clock_;
  std::string where_;
  modbus_t* io_ctx_ = nullptr;
  modbus_t* off_ctx_ = nullptr;
  bool off_up_ = false;
  std::atomic_flag off_busy_ = ATOMIC_FLAG_INIT;
  std::thread io_;
  std::atomic<bool> quit_{false};
  std::atomic<bool> want_on_{false};
  bool socket_up_ = false;                 // the I/O thread's connection is open (its own)
  int last_errno_ = 0;                     // of the I/O thread's last failed request
  std::atomic<bool> peer_gone_{false};     // the server closed or refused the connection
  std::atomic<double> last_answer_s_{-1e300};
  std::atomic<bool> refused_{false}, fault_input_{false}, established_{false}, coil_{false};
  std::atomic<std::uint16_t> fault_code_{0};
  std::uint16_t heartbeat_ = 0;
  bool was_good_ = true;  // the I/O thread's last cycle had nothing to report
  ErrorRing ring_, off_ring_;
  LastError error_;
};

}  // namespace

std::unique_ptr<Welder> make_modbus_welder(const config::CellConfig& cell, Clock& clock, std::string& error) {
  if (!cell.welder.modbus) {
    error = "welder.modbus: missing (welder.backend is modbus but the welder.modbus mapping was not loaded)";
    return nullptr;
  }
  if (cell.welder.modbus->host.empty()) {
    error = "welder.modbus: host is empty";
    return nullptr;
  }
  return std::make_unique<ModbusWelder>(*cell.welder.modbus, clock);
}

}  // namespace seamtrack::hal
