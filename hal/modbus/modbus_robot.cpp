// The modbus robot: velocity setpoints and a heartbeat written to holding registers every
// cycle, the tool pose (and a fault register) read back, an enable coil of the cell PLC
// (docs/protocols.md and docs/hardware.md, section modbus).
//
// Threads: connect() starts one I/O thread that owns a libmodbus context and runs the
// cycle. send_twist() (motion thread) only publishes the command into a seqlock cell;
// latest_state() reads a seqlock slot; link() reads atomics and the clock. stop()
// (supervisor) marks the stop for the I/O thread and also writes zero setpoints itself on
// a second context (its own connection), so a stuck I/O thread cannot hold the stop back.
#include "modbus_codec.hpp"
#include "modbus_link.hpp"

#include "seamtrack/hal/backend_factories.hpp"
#include "seamtrack/runtime/latest_slot.hpp"
#include "seamtrack/runtime/seqlock.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <limits>
#include <thread>

namespace seamtrack::hal {
namespace {

using modbus::ErrorRing;
using modbus::LastError;

struct Command {
  double t_s = -1;
  double v[6] = {0, 0, 0, 0, 0, 0};
};

constexpr int kMaxRead = 125;  // registers per FC03 request (Modbus limit)

class ModbusRobot final : public Robot {
 public:
  ModbusRobot(const config::CellConfig& cell, Clock& clock)
      : cfg_(*cell.robot.modbus),
        clock_(clock),
        ws_min_(cell.robot.workspace_min_mm),
        ws_max_(cell.robot.workspace_max_mm),
        max_v_(cell.robot.max_linear_speed_mm_s),
        max_w_(cell.robot.max_angular_speed_rad_s) {
    enc_.type = cfg_.value_type;
    enc_.order = cfg_.word_order;
    enc_.byte_swap = cfg_.byte_swap;
    w_ = modbus::registers_per_value(cfg_.value_type);
    // One write when the heartbeat follows the setpoints, else two.
    hb_joined_ = cfg_.heartbeat_register == cfg_.command_register + 6 * w_;
    // One read when the fault register is close enough to the pose block.
    read_first_ = cfg_.pose_register;
    read_count_ = 6 * w_;
    if (cfg_.fault_register) {
      const int lo = std::min(cfg_.pose_register, *cfg_.fault_register);
      const int hi = std::max(cfg_.pose_register + 6 * w_, *cfg_.fault_register + 1);
      if (hi - lo <= kMaxRead) {
        fault_joined_ = true;
        read_first_ = lo;
        read_count_ = hi - lo;
      }
    }
    where_ = cfg_.host + ":" + std::to_string(cfg_.port);
    not_enabled_text_ = "robot.modbus: robot not enabled by the cell PLC (enable coil " +
                        std::to_string(cfg_.enable_coil.value_or(-1)) +
                        " off): zero setpoints written, motion commands rejected";
  }

  ~ModbusRobot() override {
    quit_.store(true, std::memory_order_release);
    if (io_.joinable()) io_.join();
    if (io_ctx_ != nullptr && socket_up_) {
      std::uint16_t regs[13] = {};  // zero setpoints on the way out (best effort)
      (void)modbus_write_registers(io_ctx_, cfg_.command_register, 6 * w_, regs);
    }
    modbus::free_context(io_ctx_);
    modbus::free_context(stop_ctx_);
  }

  StartupStatus connect() override {
    if (io_.joinable()) return StartupStatus::failure("robot.modbus: connect() called twice");
    const modbus::Endpoint ep{cfg_.host, cfg_.port, cfg_.unit_id, cfg_.response_timeout_s};
    if (const std::string err = modbus::open_pair(ep, "robot.modbus", "stop", "the controller", io_ctx_, stop_ctx_);
        !err.empty())
      return StartupStatus::failure(err);
    stop_up_ = true;
    socket_up_ = true;
    // One cycle here: every register block of the map must be accepted by the controller.
    const double now = clock_.now_s();
    last_answer_s_.store(now, std::memory_order_release);
    if (!cycle(now)) {
      const char* e = error_.get();
      return StartupStatus::failure(std::string("robot.modbus: first exchange failed: ") + e);
    }
    if (refused_.load(std::memory_order_acquire)) return StartupStatus::failure(error_.get());
    io_ = std::thread([this] { run(); });
    return StartupStatus::success();
  }

  bool latest_state(RobotState& out) const noexcept override {
    std::uint64_t gen = 0;
    if (!state_.read(out, gen)) return false;
    out.link = link();  // the link now, not when the pose arrived
    return true;
  }

  CommandStatus send_twist(const Twist& cmd, double t_s) noexcept override {
    if (!cmd.linear_mm_s.allFinite() || !cmd.angular_rad_s.allFinite()) {
      error_.set("robot.modbus: rejected a twist that is not finite (nothing sent)");
      return CommandStatus::rejected;
    }
    if (cmd.linear_mm_s.norm() > max_v_ * (1 + 1e-9) + 1e-9 ||
        cmd.angular_rad_s.norm() > max_w_ * (1 + 1e-9) + 1e-9) {
      error_.set("robot.modbus: rejected a twist beyond robot.max_linear_speed_mm_s / max_angular_speed_deg_s");
      return CommandStatus::rejected;
    }
    std::uint16_t regs[12];
    if (!modbus::encode_six(cmd.linear_mm_s, cmd.angular_rad_s, cfg_.linear_scale, cfg_.angular_scale, enc_, regs)) {
      error_.set("robot.modbus: rejected a twist that does not fit the registers (value_type / scale)");
      return CommandStatus::rejected;
    }
    const RobotLink l = link();
    if (l == RobotLink::disconnected) return CommandStatus::link_down;
    const bool zero = cmd.linear_mm_s.isZero(0) && cmd.angular_rad_s.isZero(0);
    if (!zero && !enabled_.load(std::memory_order_acquire)) {
      error_.set(not_enabled_text_.c_str());
      store_zero(t_s);
      return CommandStatus::rejected;
    }
    if (!zero && l == RobotLink::error) {
      store_zero(t_s);
      return CommandStatus::rejected;  // last_error() says why (fault code, invalid pose, refused request)
    }
    Command c;
    c.t_s = t_s;
    for (int i = 0; i < 3; ++i) {
      c.v[i] = cmd.linear_mm_s[i];
      c.v[3 + i] = cmd.angular_rad_s[i];
    }
    cmd_.store(c);
    return CommandStatus::ok;
  }

  CommandStatus stop(double t_s) noexcept override {
    // 1. The I/O thread writes zero setpoints from its next cycle on (commands stamped at or
    //    before t_s are void).
    double prev = stop_t_s_.load(std::memory_order_relaxed);
    while (t_s > prev && !stop_t_s_.compare_exchange_weak(prev, t_s, std::memory_order_acq_rel)) {
    }
    // 2. Zero setpoints now, on the stop path's own connection (skipped when another thread is
    //    already doing it).
    bool sent = false;
    if (!stop_busy_.test_and_set(std::memory_order_acquire)) {
      sent = stop_write_zero();
      stop_busy_.clear(std::memory_order_release);
    }
    if (sent) return CommandStatus::ok;
    return link() == RobotLink::disconnected ? CommandStatus::link_down : CommandStatus::ok;
  }

  RobotLink link() const noexcept override {
    const double now = clock_.now_s();
    if (peer_gone_.load(std::memory_order_acquire) ||
        !(now - last_answer_s_.load(std::memory_order_acquire) <= cfg_.link_timeout_s))
      return RobotLink::disconnected;
    if (fault_code_.load(std::memory_order_acquire) != 0 || pose_invalid_.load(std::memory_order_acquire) ||
        refused_.load(std::memory_order_acquire) ||
        !(now - last_good_s_.load(std::memory_order_acquire) <= cfg_.link_timeout_s))
      return RobotLink::error;
    return RobotLink::connected;
  }

  const char* last_error() const noexcept override { return error_.get(); }

 private:
  void store_zero(double t_s) noexcept {
    Command c;
    c.t_s = t_s;
    cmd_.store(c);
  }

  // ---- the stop path (its own context) ----
  bool stop_write_zero() noexcept {
    std::uint16_t regs[12] = {};
    (void)modbus::encode_six(Vec3::Zero(), Vec3::Zero(), 1, 1, enc_, regs);
    for (int attempt = 0; attempt < 2; ++attempt) {
      if (!stop_up_) {
        if (modbus_connect(stop_ctx_) != 0) {
          const int e = errno;
          error_.set(stop_ring_.format(error_.get(), "robot.modbus: stop: cannot reconnect to %s (%s)",
                                       where_.c_str(), modbus_strerror(e)));
          modbus_close(stop_ctx_);
          return false;
        }
        stop_up_ = true;
      }
      if (modbus_write_registers(stop_ctx_, cfg_.command_register, 6 * w_, regs) == 6 * w_) return true;
      const int e = errno;
      error_.set(stop_ring_.format(error_.get(), "robot.modbus: stop: writing zero setpoints failed (%s: %s)",
                                   modbus::error_class(e), modbus_strerror(e)));
      if (!modbus::is_transport_error(e)) return false;
      modbus_close(stop_ctx_);
      stop_up_ = false;  // an idle connection the server dropped: reconnect once and retry
    }
    return false;
  }

  // ---- the I/O thread ----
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
      if (!socket_up_) {
        if (now >= retry_at) {
          if (modbus_connect(io_ctx_) == 0) {
            socket_up_ = true;
            continue;  // the link is back once the server answers a whole cycle
          }
          const int e = errno;
          modbus_close(io_ctx_);
          was_good_ = false;
          error_.set(ring_.format(error_.get(), "robot.modbus: link lost; reconnecting to %s failed (%s); retrying",
                                  where_.c_str(), modbus_strerror(e)));
          failed(e);
        }
        sleep_a_cycle(next, std::min(next + cfg_.cycle_s, retry_at));
        continue;
      }
      if (cycle(now)) {
        peer_gone_.store(false, std::memory_order_release);
        failures = 0;
        backoff = cfg_.reconnect_min_s;
      } else {
        // Transport error: close; reconnect at once, then with back-off.
        modbus_close(io_ctx_);
        socket_up_ = false;
        failed(last_errno_);
      }
      sleep_a_cycle(next, next + cfg_.cycle_s);
    }
  }

  void sleep_a_cycle(double& next, double until) noexcept {
    const double now = clock_.now_s();
    next = until;
    if (next < now) next = now;  // overran: no burst of catch-up cycles
    clock_.sleep_until(next);
  }

  /// One exchange: setpoints + heartbeat out, pose (+ fault) and enable in. False on a
  /// transport error (the caller closes the connection).
  bool cycle(double now) noexcept {
    // The command to write.
    Command c;
    std::uint64_t seq = 0;
    const bool have = cmd_.try_load(c, seq, 64) && seq != 0;
    const bool stale = !have || !(now - c.t_s <= cfg_.link_timeout_s) ||
                       c.t_s <= stop_t_s_.load(std::memory_order_acquire);
    const bool hold = stale || !enabled_.load(std::memory_order_acquire) ||
                      fault_code_.load(std::memory_order_acquire) != 0;
    std::uint16_t out[13] = {};
    const Vec3 v = hold ? Vec3::Zero() : Vec3(c.v[0], c.v[1], c.v[2]);
    const Vec3 w = hold ? Vec3::Zero() : Vec3(c.v[3], c.v[4], c.v[5]);
    if (!modbus::encode_six(v, w, cfg_.linear_scale, cfg_.angular_scale, enc_, out))
      (void)modbus::encode_six(Vec3::Zero(), Vec3::Zero(), 1, 1, enc_, out);
    heartbeat_ = static_cast<std::uint16_t>(heartbeat_ + 1U);
    bool refused = false;
    if (hb_joined_) {
      out[6 * w_] = heartbeat_;
      if (!request(modbus_write_registers(io_ctx_, cfg_.command_register, 6 * w_ + 1, out) == 6 * w_ + 1,
                   "writing the setpoints and heartbeat", cfg_.command_register, 6 * w_ + 1, "FC16", refused))
        return false;
    } else {
      if (!request(modbus_write_registers(io_ctx_, cfg_.command_register, 6 * w_, out) == 6 * w_,
                   "writing the setpoints", cfg_.command_register, 6 * w_, "FC16", refused))
        return false;
      if (!request(modbus_write_register(io_ctx_, cfg_.heartbeat_register, heartbeat_) == 1, "writing the heartbeat",
                   cfg_.heartbeat_register, 1, "FC06", refused))
        return false;
    }
    // The pose (and the fault register).
    std::uint16_t in[kMaxRead] = {};
    const double t_req = clock_.now_s();
    if (!request(modbus_read_registers(io_ctx_, read_first_, read_count_, in) == read_count_, "reading the pose",
                 read_first_, read_count_, "FC03", refused))
      return false;
    const double t_rep = clock_.now_s();
    std::uint16_t fault = 0;
    bool have_fault = false;
    if (cfg_.fault_register) {
      if (fault_joined_) {
        fault = in[*cfg_.fault_register - read_first_];
        have_fault = true;
      } else {
        if (!request(modbus_read_registers(io_ctx_, *cfg_.fault_register, 1, &fault) == 1, "reading the fault register",
                     *cfg_.fault_register, 1, "FC03", refused))
          return false;
        have_fault = !refused;
      }
    }
    bool enabled = true;
    if (cfg_.enable_coil) {
      std::uint8_t bit = 0;
      if (!request(modbus_read_bits(io_ctx_, *cfg_.enable_coil, 1, &bit) == 1, "reading the enable coil",
                   *cfg_.enable_coil, 1, "FC01", refused))
        return false;
      enabled = !refused && bit != 0;
    }
    const double done = clock_.now_s();
    last_answer_s_.store(done, std::memory_order_release);
    refused_.store(refused, std::memory_order_release);
    if (refused) return true;  // the message names the refused request; link() says error

    if (enabled != enabled_.load(std::memory_order_relaxed)) {
      if (!enabled) error_.set(not_enabled_text_.c_str());  // the reason before the state
      enabled_.store(enabled, std::memory_order_release);
    }
    if (have_fault) {
      if (fault != 0 && fault != fault_code_.load(std::memory_order_relaxed))
        error_.set(ring_.format(error_.get(), "robot.modbus: robot fault, code %u (fault_register %d): zero setpoints",
                                static_cast<unsigned>(fault), *cfg_.fault_register));
      fault_code_.store(fault, std::memory_order_release);
    }
    // Validate the pose.
    Vec3 xyz, rot;
    const std::uint16_t* p = in + (cfg_.pose_register - read_first_);
    if (!modbus::decode_six(p, cfg_.linear_scale, cfg_.angular_scale, enc_, xyz, rot)) {
      pose_invalid_.store(true, std::memory_order_release);
      was_good_ = false;
      error_.set(ring_.format(error_.get(),
                              "robot.modbus: the pose read back (holding registers %d … %d) is not finite: rejected",
                              cfg_.pose_register, cfg_.pose_register + 6 * w_ - 1));
      return true;
    }
    if (!((xyz.array() >= ws_min_.array()).all() && (xyz.array() <= ws_max_.array()).all())) {
      pose_invalid_.store(true, std::memory_order_release);
      was_good_ = false;
      error_.set(ring_.format(error_.get(),
                              "robot.modbus: the pose read back [%.1f, %.1f, %.1f] mm is outside robot.workspace: "
                              "rejected (check the map, word_order and linear_scale)",
                              xyz.x(), xyz.y(), xyz.z()));
      return true;
    }
    pose_invalid_.store(false, std::memory_order_release);
    last_good_s_.store(done, std::memory_order_release);
    // Everything fine again after a problem: nothing is wrong any more.
    const bool good = enabled && fault_code_.load(std::memory_order_relaxed) == 0;
    if (good && !was_good_) error_.set("");
    was_good_ = good;
    RobotState s;
    s.sequence = ++sequence_;
    s.t_s = 0.5 * (t_req + t_rep);
    s.base_T_tool = modbus::pose_from_six(xyz, rot, cfg_.orientation);
    s.link = RobotLink::connected;
    state_.write(s);
    return true;
  }

  /// Checks one libmodbus call: true when it worked or the server refused it (an exception
  /// reply: `refused` set, the message names the request); false on a transport error.
  bool request(bool ok, const char* what, int first, int count, const char* fc, bool& refused) noexcept {
    if (ok) return true;
    was_good_ = false;
    const int e = errno;
    last_errno_ = e;
    const int last = first + count - 1;
    error_.set(ring_.format(error_.get(), "robot.modbus: %s (%s, address %d … %d) on %s failed: %s (%s)", what, fc, first,
                            last, where_.c_str(), modbus::error_class(e), modbus_strerror(e)));
    if (modbus::is_transport_error(e)) return false;
    refused = true;
    return true;
  }

  const config::ModbusRobotConfig cfg_;
  Clock& clock_;
  const Vec3 ws_min_, ws_max_;
  const double max_v_, max_w_;
  modbus::Encoding enc_;
  int w_ = 2;
  bool hb_joined_ = false, fault_joined_ = false;
  int read_first_ = 0, read_count_ = 0;
  std::string where_;
  std::string not_enabled_text_;

  modbus_t* io_ctx_ = nullptr;    // the I/O thread's (connect() uses it before the thread starts)
  modbus_t* stop_ctx_ = nullptr;  // the stop path's, behind stop_busy_
  bool stop_up_ = false;
  std::atomic_flag stop_busy_ = ATOMIC_FLAG_INIT;
  std::thread io_;
  std::atomic<bool> quit_{false};

  runtime::LatestSlot<RobotState> state_;  // writer: the I/O thread
  runtime::SeqlockCell<Command> cmd_;      // writer: send_twist (the motion thread)
  std::atomic<double> stop_t_s_{-std::numeric_limits<double>::infinity()};
  bool socket_up_ = false;                 // the I/O thread's connection is open (its own)
  int last_errno_ = 0;                     // of the I/O thread's last failed request
  std::atomic<bool> peer_gone_{false};     // the server closed or refused the connection
  std::atomic<double> last_answer_s_{-1e300};  // the server answered (anything)
  std::atomic<double> last_good_s_{-1e300};    // a valid pose arrived
  std::atomic<bool> refused_{false}, pose_invalid_{false}, enabled_{true};
  std::atomic<std::uint16_t> fault_code_{0};
  std::uint16_t heartbeat_ = 0;
  std::uint64_t sequence_ = 0;
  bool was_good_ = true;  // the I/O thread's last cycle had nothing to report
  ErrorRing ring_;       // the I/O thread's texts
  ErrorRing stop_ring_;  // the stop path's
  LastError error_;
};

}  // namespace

std::unique_ptr<Robot> make_modbus_robot(const config::CellConfig& cell, Clock& clock, std::string& error) {
  if (!cell.robot.modbus) {
    error = "robot.modbus: missing (robot.backend is modbus but the robot.modbus mapping was not loaded)";
    return nullptr;
  }
  if (cell.robot.modbus->host.empty()) {
    error = "robot.modbus: host is empty";
    return nullptr;
  }
  return std::make_unique<ModbusRobot>(cell, clock);
}

}  // namespace seamtrack::hal
