#include "seamtrack/hal/socketcan.hpp"

#include "seamtrack/hal/backend_factories.hpp"

#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>

namespace seamtrack::hal::can {

namespace {
can_frame frame_of(int id, const std::uint8_t* data, std::size_t n) noexcept {
  can_frame f{};
  f.can_id = static_cast<canid_t>(id) & CAN_SFF_MASK;
  n = std::min<std::size_t>(n, CAN_MAX_DLEN);
  f.len = static_cast<std::uint8_t>(n);
  std::memcpy(f.data, data, n);
  return f;
}

const char* bus_error_text(canid_t id) noexcept {
  if (id & CAN_ERR_BUSOFF) return "CAN bus error frame: bus off";
  if (id & CAN_ERR_ACK) return "CAN bus error frame: no ACK (nobody else on the bus?)";
  if (id & CAN_ERR_TX_TIMEOUT) return "CAN bus error frame: transmit timeout";
  if (id & CAN_ERR_CRTL) return "CAN bus error frame: controller problem (error passive or overflow)";
  if (id & CAN_ERR_PROT) return "CAN bus error frame: protocol violation";
  if (id & CAN_ERR_TRX) return "CAN bus error frame: transceiver status";
  if (id & CAN_ERR_BUSERROR) return "CAN bus error frame: bus error";
  if (id & CAN_ERR_LOSTARB) return "CAN bus error frame: lost arbitration";
  if (id & CAN_ERR_RESTARTED) return "CAN bus error frame: controller restarted";
  return "CAN bus error frame";
}
}  // namespace

can_frame encode_arc_command(const config::SocketCanWelderConfig& c, bool on) noexcept {
  const auto& d = on ? c.arc_on_data : c.arc_off_data;
  return frame_of(c.command_id, d.data(), d.size());
}

can_frame encode_heartbeat(const config::SocketCanWelderConfig& c, std::uint8_t counter) noexcept {
  return frame_of(c.heartbeat_id, &counter, 1);
}

Decoded decode_frame(const config::SocketCanWelderConfig& c, const can_frame& f) noexcept {
  Decoded d;
  if (f.can_id & CAN_ERR_FLAG) {
    d.kind = FrameKind::bus_error;
    d.what = bus_error_text(f.can_id & CAN_ERR_MASK);
    return d;
  }
  const bool extended = (f.can_id & CAN_EFF_FLAG) != 0;
  const bool remote = (f.can_id & CAN_RTR_FLAG) != 0;
  if (extended || remote || (f.can_id & CAN_SFF_MASK) != static_cast<canid_t>(c.status_id)) {
    d.kind = FrameKind::other;
    return d;
  }
  if (f.len > CAN_MAX_DLEN || static_cast<int>(f.len) <= c.status_byte) {
    d.kind = FrameKind::malformed;
    d.what = "status frame shorter than welder.socketcan.status_byte + 1 bytes";
    return d;
  }
  const std::uint8_t b = f.data[c.status_byte];
  d.kind = FrameKind::status;
  d.arc_on = ((b >> c.status_arc_bit) & 1u) != 0;
  d.fault = ((b >> c.status_fault_bit) & 1u) != 0;
  return d;
}

int open_can_raw(const std::string& interface, int status_id, std::string& error) {
  const unsigned index = if_nametoindex(interface.c_str());
  if (index == 0) {
    error = "welder.socketcan: no CAN interface '" + interface + "' (" + std::strerror(errno) +
            "; `ip link show` lists the interfaces, `ip link set " + interface + " up type can bitrate 500000` "
            "brings one up)";
    return -1;
  }
  const int fd = socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    error = std::string("welder.socketcan: cannot create a CAN_RAW socket (") + std::strerror(errno) +
            "): is the can_raw kernel module loaded?";
    return -1;
  }
  can_filter filter{};
  filter.can_id = static_cast<canid_t>(status_id);
  filter.can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
  const can_err_mask_t err_mask = CAN_ERR_MASK;
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, &filter, sizeof filter) != 0 ||
      setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) != 0 ||
      bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    error = "welder.socketcan: cannot bind a CAN_RAW socket to '" + interface + "' (" + std::strerror(errno) + ")";
    close(fd);
    return -1;
  }
  return fd;
}

SocketCanWelder::SocketCanWelder(const config::SocketCanWelderConfig& c, Clock& clock, int fd)
    : c_(c), clock_(clock), fd_(fd) {}

SocketCanWelder::~SocketCanWelder() {
  running_.store(false, std::memory_order_release);
  if (io_.joinable()) io_.join();
  if (fd_ >= 0) close(fd_);
}

bool SocketCanWelder::send(const can_frame& f) noexcept {
  const ssize_t n = ::send(fd_, &f, sizeof f, MSG_DONTWAIT | MSG_NOSIGNAL);
  if (n == static_cast<ssize_t>(sizeof f)) {
    counters_.sent.fetch_add(1, std::memory_order_relaxed);
    return true;
  }
  counters_.send_failed.fetch_add(1, std::memory_order_relaxed);
  error_.store(errno == EAGAIN || errno == ENOBUFS ? "CAN send queue full: the frame was not sent"
                                                    : "CAN socket send failed",
               std::memory_order_release);
  return false;
}

StartupStatus SocketCanWelder::connect() {
  if (fd_ < 0) return StartupStatus::failure("welder.socketcan: no socket");
  if (!send(encode_arc_command(c_, false)))
    return StartupStatus::failure(std::string("welder.socketcan: cannot send the arc-off frame (") +
                                  std::strerror(errno) + ")");
  running_.store(true, std::memory_order_release);
  io_ = std::thread([this] { io_main(); });
  const auto until = std::chrono::steady_clock::now() +
                     std::chrono::duration<double>(c_.status_timeout_s);
  while (last_status_s_.load(std::memory_order_acquire) < 0 && std::chrono::steady_clock::now() < until &&
         !socket_failed_.load(std::memory_order_acquire))
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (last_status_s_.load(std::memory_order_acquire) < 0)
    return StartupStatus::failure("welder.socketcan: no status frame (id " + std::to_string(c_.status_id) +
                                  ") from the power source within " +
                                  std::to_string(static_cast<int>(std::lround(c_.status_timeout_s * 1000))) + " ms");
  return StartupStatus::success();
}

void SocketCanWelder::io_main() noexcept {
  std::uint8_t counter = 0;
  double next_hb = clock_.now_s();
  while (running_.load(std::memory_order_acquire)) {
    const double now = clock_.now_s();
    if (now >= next_hb) {
      (void)send(encode_heartbeat(c_, counter++));
      next_hb += c_.heartbeat_period_s;
      if (next_hb < now) next_hb = now + c_.heartbeat_period_s;  // fell behind: do not burst
    }
    const int wait_ms = std::clamp(static_cast<int>(std::ceil((next_hb - clock_.now_s()) * 1000)), 0, 100);
    pollfd p{fd_, POLLIN, 0};
    const int r = poll(&p, 1, wait_ms);
    if (r < 0) {
      if (errno == EINTR) continue;
      socket_failed_.store(true, std::memory_order_release);
      error_.store("CAN socket poll failed", std::memory_order_release);
      return;
    }
    if (r == 0) continue;
    if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) {
      socket_failed_.store(true, std::memory_order_release);
      error_.store("CAN socket closed or failed (interface down?)", std::memory_order_release);
      return;
    }
    can_frame f{};
    const ssize_t n = recv(fd_, &f, sizeof f, MSG_DONTWAIT);
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
    if (n <= 0) {
      socket_failed_.store(true, std::memory_order_release);
      error_.store(n == 0 ? "CAN socket closed" : "CAN socket receive failed", std::memory_order_release);
      return;
    }
    if (n != static_cast<ssize_t>(sizeof f)) {
      counters_.malformed.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    const Decoded d = decode_frame(c_, f);
    switch (d.kind) {
      case FrameKind::status:
        status_arc_.store(d.arc_on, std::memory_order_relaxed);
        status_fault_.store(d.fault, std::memory_order_relaxed);
        last_status_s_.store(clock_.now_s(), std::memory_order_release);
        counters_.status.fetch_add(1, std::memory_order_relaxed);
        if (d.fault) error_.store("the power source reports a fault (status frame fault bit)", std::memory_order_release);
        break;
      case FrameKind::bus_error:
        bus_error_.store(true, std::memory_order_release);
        error_.store(d.what, std::memory_order_release);
        counters_.bus_errors.fetch_add(1, std::memory_order_relaxed);
        break;
      case FrameKind::malformed:
        counters_.malformed.fetch_add(1, std::memory_order_relaxed);
        error_.store(d.what, std::memory_order_release);
        break;
      case FrameKind::other:
        counters_.other.fetch_add(1, std::memory_order_relaxed);
        break;
    }
  }
}

WelderCommandStatus SocketCanWelder::arc_on(double) noexcept {
  if (socket_failed_.load(std::memory_order_acquire)) return WelderCommandStatus::link_down;
  if (!send(encode_arc_command(c_, true))) return WelderCommandStatus::failed;
  requested_.store(true, std::memory_order_release);
  return WelderCommandStatus::ok;
}

WelderCommandStatus SocketCanWelder::arc_off(double) noexcept {
  requested_.store(false, std::memory_order_release);
  const bool sent = send(encode_arc_command(c_, false));
  bus_error_.store(false, std::memory_order_release);  // switching off acknowledges a bus error
  if (socket_failed_.load(std::memory_order_acquire)) return WelderCommandStatus::link_down;
  return sent ? WelderCommandStatus::ok : WelderCommandStatus::failed;
}

WelderState SocketCanWelder::state(double t_s) const noexcept {
  WelderState w;
  w.t_s = t_s;
  w.arc_requested = requested_.load(std::memory_order_acquire);
  const double last = last_status_s_.load(std::memory_order_acquire);
  const bool stale = last < 0 || clock_.now_s() - last > c_.status_timeout_s;
  if (socket_failed_.load(std::memory_order_acquire) || bus_error_.load(std::memory_order_acquire) ||
      status_fault_.load(std::memory_order_acquire) || stale) {
    w.arc = ArcState::fault;
    if (stale && last >= 0) error_.store("no status frame from the power source within welder.socketcan.status_timeout_ms",
                                         std::memory_order_release);
    return w;
  }
  w.arc = status_arc_.load(std::memory_order_acquire) ? ArcState::on : ArcState::off;
  return w;
}

}  // namespace seamtrack::hal::can

namespace seamtrack::hal {

std::unique_ptr<Welder> make_socketcan_welder(const config::CellConfig& cell, Clock& clock, std::string& error) {
  if (!cell.welder.socketcan) {
    error = "welder.socketcan: missing";
    return nullptr;
  }
  const auto& c = *cell.welder.socketcan;
  const int fd = can::open_can_raw(c.interface, c.status_id, error);
  if (fd < 0) return nullptr;
  return std::make_unique<can::SocketCanWelder>(c, clock, fd);
}

}  // namespace seamtrack::hal
