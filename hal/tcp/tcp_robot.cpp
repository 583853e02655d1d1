// The tcp robot backend: see include/seamtrack/hal/tcp_robot.hpp and docs/hardware.md.
#include "seamtrack/hal/tcp_robot.hpp"

#include "seamtrack/hal/backend_factories.hpp"
#include "seamtrack/hal/error_text.hpp"
#include "seamtrack/runtime/latest_slot.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <thread>

namespace seamtrack::hal {

namespace {

std::int64_t mono_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}
std::int64_t to_ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

// What send_twist hands to the I/O thread (through a seqlock: one writer, the motion thread).
struct CommandSlot {
  double v[6] = {0, 0, 0, 0, 0, 0};  // mm/s, rad/s
  double t_s = 0;
};

}  // namespace

struct TcpRobot::Impl {
  Impl(TcpRobotSettings s, Clock& c) : cfg(std::move(s)), clock(c) {}
  ~Impl() { stop_thread(); }

  const TcpRobotSettings cfg;
  Clock& clock;
  bool ur() const { return cfg.dialect == config::TcpDialect::ur; }
  bool two_sockets() const { return ur() && cfg.state_port != cfg.port; }

  // Resolved at connect().
  sockaddr_storage addr_cmd{}, addr_state{};
  socklen_t addr_len = 0;

  std::thread io;
  std::atomic<bool> run{false};
  int wake_fd = -1;

  // Shared with the callers.
  runtime::LatestSlot<RobotState> state;
  runtime::LatestSlot<CommandSlot> command;
  std::atomic<std::int64_t> last_state_ns{0};
  std::atomic<std::uint8_t> link_raw{static_cast<std::uint8_t>(RobotLink::disconnected)};
  std::atomic<bool> session_up{false};
  std::atomic<std::uint32_t> stop_requests{0};
  std::atomic<std::uint64_t> out_value{0}, out_pending{0};
  std::atomic<std::uint64_t> in_bits{0}, out_bits{0};
  std::atomic<bool> io_known{false};
  std::atomic<std::uint64_t> n_states{0}, n_garbage{0}, n_commands{0}, n_sessions{0}, n_connect_failures{0};

  // last_error(): static strings from any thread, formatted ones from the I/O thread (a ring
  // of preallocated buffers, so a reader's pointer stays valid for the next few errors).
  LastError error;
  ErrorRing error_ring;  // the I/O thread's

  // I/O thread only.
  int fd_cmd = -1, fd_state = -1;  // fd_state == fd_cmd when one connection carries both
  std::array<std::uint8_t, 2 * tcp::ur::kMaxMessageBytes> ur_rx{};
  std::size_t ur_rx_len = 0;
  tcp::LineSplitter lines;
  std::array<char, 1024> tx{};
  std::uint32_t seq = 0;
  int bad_in_row = 0;
  bool hello_seen = false;
  std::uint64_t published = 0;
  std::uint64_t last_cmd_gen = 0;
  std::uint32_t stops_handled = 0;
  std::int64_t last_sent_ns = 0;
  std::int64_t session_start_ns = 0;
  bool got_state_this_session = false;

  void set_link(RobotLink l) { link_raw.store(static_cast<std::uint8_t>(l), std::memory_order_release); }
  RobotLink raw_link() const { return static_cast<RobotLink>(link_raw.load(std::memory_order_acquire)); }

  void fail(const char* fmt, ...) __attribute__((format(printf, 2, 3))) {
    va_list ap;
    va_start(ap, fmt);
    error.set(error_ring.vformat(error.get(), fmt, ap));
    va_end(ap);
  }

  void wake() const noexcept {
    if (wake_fd < 0) return;
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(wake_fd, &one, sizeof one);
  }

  void stop_thread() {
    run.store(false, std::memory_order_release);
    wake();
    if (io.joinable()) io.join();
    close_session();
    if (wake_fd >= 0) ::close(wake_fd);
    wake_fd = -1;
  }

  // ---- I/O thread ----

  void close_session() {
    session_up.store(false, std::memory_order_release);
    io_known.store(false, std::memory_order_release);
    if (fd_state >= 0 && fd_state != fd_cmd) ::close(fd_state);
    if (fd_cmd >= 0) ::close(fd_cmd);
    fd_cmd = fd_state = -1;
  }

  void drain_wake() {
    std::uint64_t v = 0;
    [[maybe_unused]] const ssize_t n = ::read(wake_fd, &v, sizeof v);
  }

  // Waits until `deadline_ns`, or until woken; false if the thread is to end.
  bool wait_until(std::int64_t deadline_ns) {
    for (;;) {
      if (!run.load(std::memory_order_acquire)) return false;
      const std::int64_t now = mono_ns();
      if (now >= deadline_ns) return true;
      pollfd p{wake_fd, POLLIN, 0};
      const auto ms = static_cast<int>(std::min<std::int64_t>((deadline_ns - now) / 1'000'000 + 1, 100));
      if (::poll(&p, 1, ms) > 0) drain_wake();
    }
  }

  // One non-blocking connect, bounded by connect_timeout. -1 on failure (error set).
  int open_socket(const sockaddr_storage& a, int port) {
    const int fd = ::socket(a.ss_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) {
      fail("robot.tcp: socket() failed: %s", std::strerror(errno));
      return -1;
    }
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    if (::connect(fd, reinterpret_cast<const sockaddr*>(&a), addr_len) < 0 && errno != EINPROGRESS) {
      fail("robot.tcp: connect to %s:%d failed: %s", cfg.host.c_str(), port, std::strerror(errno));
      ::close(fd);
      return -1;
    }
    const std::int64_t deadline = mono_ns() + to_ns(cfg.connect_timeout_s);
    for (;;) {
      if (!run.load(std::memory_order_acquire)) {
        ::close(fd);
        return -1;
      }
      const std::int64_t now = mono_ns();
      if (now >= deadline) {
        fail("robot.tcp: connect to %s:%d timed out after %.0f ms (robot.tcp.connect_timeout_ms)",
             cfg.host.c_str(), port, cfg.connect_timeout_s * 1e3);
        ::close(fd);
        return -1;
      }
      pollfd p{fd, POLLOUT, 0};
      const int r = ::poll(&p, 1, static_cast<int>(std::min<std::int64_t>((deadline - now) / 1'000'000 + 1, 50)));
      if (r > 0) break;
    }
    int err = 0;
    socklen_t len = sizeof err;
    ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
    if (err != 0) {
      fail("robot.tcp: connect to %s:%d failed: %s", cfg.host.c_str(), port, std::strerror(err));
      ::close(fd);
      return -1;
    }
    return fd;
  }

  // Sends all of tx[0, n) within send_timeout. False (error set, link error) on failure.
  bool send_all(std::size_t n) {
    if (n == 0 || fd_cmd < 0) return false;
    const std::int64_t deadline = mono_ns() + to_ns(cfg.send_timeout_s);
    std::size_t off = 0;
    while (off < n) {
      const ssize_t w = ::send(fd_cmd, tx.data() + off, n - off, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (w > 0) {
        off += static_cast<std::size_t>(w);
        continue;
      }
      if (w < 0 && errno == EINTR) continue;
      if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        const std::int64_t now = mono_ns();
        if (now >= deadline) {
          fail("robot.tcp: send to %s:%d timed out after %.0f ms (robot.tcp.send_timeout_ms): the controller "
               "does not read",
               cfg.host.c_str(), cfg.port, cfg.send_timeout_s * 1e3);
          set_link(RobotLink::error);
          return false;
        }
        pollfd p{fd_cmd, POLLOUT, 0};
        ::poll(&p, 1, static_cast<int>((deadline - now) / 1'000'000 + 1));
        continue;
      }
      fail("robot.tcp: send to %s:%d failed: %s", cfg.host.c_str(), cfg.port, std::strerror(errno));
      set_link(RobotLink::disconnected);
      return false;
    }
    last_sent_ns = mono_ns();
    return true;
  }

  bool send_twist_now(const double v[6]) {
    Twist t;
    t.linear_mm_s = Vec3(v[0], v[1], v[2]);
    t.angular_rad_s = Vec3(v[3], v[4], v[5]);
    std::size_t n = 0;
    if (ur())
      n = tcp::ur::encode_speedl(t, cfg.max_linear_accel_mm_s2, cfg.watchdog_s, tx);
    else
      n = tcp::generic::encode_velocity(++seq, t, tx);
    if (!send_all(n)) return false;
    n_commands.fetch_add(1, std::memory_order_relaxed);
    return true;
  }

  bool send_stop_now() {
    const double zero[6] = {0, 0, 0, 0, 0, 0};
    if (!send_twist_now(zero)) return false;
    const std::size_t n = ur() ? tcp::ur::encode_stopl(cfg.max_linear_accel_mm_s2, tx)
                               : tcp::generic::encode_stop(++seq, tx);
    return send_all(n);
  }

  bool send_outputs() {
    std::uint64_t pending = out_pending.exchange(0, std::memory_order_acq_rel);
    const std::uint64_t value = out_value.load(std::memory_order_acquire);
    for (int i = 0; pending != 0 && i < 64; ++i) {
      const std::uint64_t bit = std::uint64_t{1} << i;
      if ((pending & bit) == 0) continue;
      pending &= ~bit;
      const bool v = (value & bit) != 0;
      const std::size_t n = ur() ? tcp::ur::encode_set_digital_out(i, v, tx) : tcp::generic::encode_set_output(i, v, tx);
      if (!send_all(n)) {
        out_pending.fetch_or(pending | bit, std::memory_order_acq_rel);  // retried next session
        return false;
      }
    }
    return true;
  }

  // A message failed validation: counted, dropped; the link is an error after max_bad in a row.
  bool garbage(const char* what) {
    n_garbage.fetch_add(1, std::memory_order_relaxed);
    ++bad_in_row;
    fail("robot.tcp: invalid %s from %s:%d dropped (%s; %d in a row)", ur() ? "state message" : "line",
         cfg.host.c_str(), cfg.state_port, what, bad_in_row);
    if (bad_in_row >= cfg.max_bad_messages) {
      fail("robot.tcp: %d invalid messages in a row from %s:%d (last: %s; robot.tcp.max_bad_messages): "
           "dropping the connection",
           bad_in_row, cfg.host.c_str(), cfg.state_port, what);
      set_link(RobotLink::error);
      return false;
    }
    return true;
  }

  void publish(const tcp::PoseReading& pose, std::uint64_t di, std::uint64_t dout, bool ready, const char* not_ready) {
    bad_in_row = 0;
    RobotState s;
    s.sequence = ++published;
    s.t_s = clock.now_s();
    s.base_T_tool = pose.base_T_tool();
    in_bits.store(di, std::memory_order_release);
    out_bits.store(dout, std::memory_order_release);
    io_known.store(true, std::memory_order_release);
    const RobotLink before = raw_link();
    const RobotLink l = ready ? RobotLink::connected : RobotLink::error;
    s.link = l;
    state.write(s);
    last_state_ns.store(mono_ns(), std::memory_order_release);
    n_states.fetch_add(1, std::memory_order_relaxed);
    got_state_this_session = true;
    if (!ready && before != RobotLink::error) fail("%s", not_ready);
    if (ready && before != RobotLink::connected) error.set("");
    set_link(l);
  }

  // Reads what is there on the state connection; false when the session must end.
  bool receive_state() {
    char buf[4096];
    for (;;) {
      const ssize_t r = ::recv(fd_state, buf, sizeof buf, MSG_DONTWAIT);
      if (r == 0) {
        fail("robot.tcp: %s:%d closed the connection", cfg.host.c_str(), cfg.state_port);
        set_link(RobotLink::disconnected);
        return false;
      }
      if (r < 0) {
        if (errno == EINTR) continue;
        if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
        fail("robot.tcp: receive from %s:%d failed: %s", cfg.host.c_str(), cfg.state_port, std::strerror(errno));
        set_link(RobotLink::disconnected);
        return false;
      }
      const auto n = static_cast<std::size_t>(r);
      if (ur() ? !feed_ur(buf, n) : !feed_generic(buf, n)) return false;
    }
  }

  bool feed_ur(const char* data, std::size_t n) {
    std::size_t off = 0;
    while (off < n) {
      const std::size_t take = std::min(n - off, ur_rx.size() - ur_rx_len);
      std::memcpy(ur_rx.data() + ur_rx_len, data + off, take);
      ur_rx_len += take;
      off += take;
      std::size_t pos = 0;
      for (;;) {
        const std::span<const std::uint8_t> rest(ur_rx.data() + pos, ur_rx_len - pos);
        const long size = tcp::ur::message_size(rest);
        if (size == 0) break;
        if (size < 0) {  // the framing is lost: the stream cannot be resynchronised
          n_garbage.fetch_add(1, std::memory_order_relaxed);
          fail("robot.tcp: state stream from %s:%d out of step (message size outside %zu … %zu bytes): "
               "dropping the connection",
               cfg.host.c_str(), cfg.state_port, tcp::ur::kMinMessageBytes, tcp::ur::kMaxMessageBytes);
          set_link(RobotLink::error);
          return false;
        }
        const auto sz = static_cast<std::size_t>(size);
        if (rest.size() < sz) break;
        tcp::ur::State st;
        const tcp::DecodeStatus d = tcp::ur::decode_state(rest.first(sz), cfg.workspace, st);
        pos += sz;
        if (d != tcp::DecodeStatus::ok) {
          if (!garbage(tcp::to_string(d))) return false;
          continue;
        }
        publish(st.pose, st.digital_inputs, st.digital_outputs, st.ready(),
                "robot.tcp: the UR controller is not ready to move (robot mode not RUNNING or safety mode not "
                "NORMAL/REDUCED: protective stop, emergency stop, ...)");
      }
      if (pos > 0) {
        std::memmove(ur_rx.data(), ur_rx.data() + pos, ur_rx_len - pos);
        ur_rx_len -= pos;
      }
    }
    return true;
  }

  bool feed_generic(const char* data, std::size_t n) {
    std::size_t off = 0;
    while (off < n) {
      off += lines.feed(data + off, n - off);
      std::span<const char> line;
      for (;;) {
        const auto k = lines.next(line);
        if (k == tcp::LineSplitter::Next::none) break;
        if (k == tcp::LineSplitter::Next::overlong) {
          if (!garbage("line longer than 256 bytes")) return false;
          continue;
        }
        tcp::generic::Reply rep;
        const tcp::DecodeStatus d = tcp::generic::decode_line(line, cfg.workspace, rep);
        if (d != tcp::DecodeStatus::ok) {
          if (!garbage(tcp::to_string(d))) return false;
          continue;
        }
        if (rep.kind == tcp::generic::LineKind::hello) {
          if (rep.hello.version != tcp::generic::kVersion) {
            fail("robot.tcp: the controller at %s:%d speaks generic protocol version %d, seamtrack speaks %d",
                 cfg.host.c_str(), cfg.port, rep.hello.version, tcp::generic::kVersion);
            set_link(RobotLink::error);
            return false;
          }
          hello_seen = true;
          continue;
        }
        if (!hello_seen) {
          if (!garbage("pose before HELLO")) return false;
          continue;
        }
        publish(rep.pose.pose, rep.pose.digital_inputs, rep.pose.digital_outputs,
                rep.pose.status == tcp::generic::ControllerStatus::ready,
                "robot.tcp: the controller reports HALT (not accepting motion)");
      }
    }
    return true;
  }

  // Discards what a separate command connection receives (UR ports stream state to every
  // client); false when it closed.
  bool drain_cmd() {
    char buf[4096];
    for (;;) {
      const ssize_t r = ::recv(fd_cmd, buf, sizeof buf, MSG_DONTWAIT);
      if (r > 0) continue;
      if (r < 0 && errno == EINTR) continue;
      if (r < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return true;
      fail("robot.tcp: %s:%d (commands) closed the connection", cfg.host.c_str(), cfg.port);
      set_link(RobotLink::disconnected);
      return false;
    }
  }

  bool open_session() {
    fd_cmd = open_socket(addr_cmd, cfg.port);
    if (fd_cmd < 0) return false;
    if (two_sockets()) {
      fd_state = open_socket(addr_state, cfg.state_port);
      if (fd_state < 0) {
        close_session();
        return false;
      }
    } else {
      fd_state = fd_cmd;
    }
    ur_rx_len = 0;
    lines.clear();
    seq = 0;
    bad_in_row = 0;
    hello_seen = false;
    got_state_this_session = false;
    last_cmd_gen = command.generation();  // an old command is not replayed
    stops_handled = stop_requests.load(std::memory_order_acquire);
    session_start_ns = mono_ns();
    n_sessions.fetch_add(1, std::memory_order_relaxed);
    if (!ur() && !send_all(tcp::generic::encode_hello(tx))) {
      close_session();
      return false;
    }
    session_up.store(true, std::memory_order_release);
    return true;
  }

  // Runs one connection until it fails or the thread is to end.
  void session() {
    const std::int64_t cycle = std::max<std::int64_t>(to_ns(cfg.cycle_s), 100'000);
    const std::int64_t heartbeat = std::max(cycle, to_ns(cfg.watchdog_s) / 4);
    const std::int64_t stale = to_ns(cfg.state_timeout_s);
    const std::int64_t dead = std::max(stale, to_ns(cfg.connect_timeout_s));
    std::int64_t next_tick = mono_ns() + cycle;
    while (run.load(std::memory_order_acquire)) {
      // Commands first: outputs (a robot_io welder's arc off goes before the robot's stop,
      // docs/safety.md), the stop, then the newest twist at the tick.
      if (out_pending.load(std::memory_order_acquire) != 0 && !send_outputs()) return;
      const std::uint32_t stops = stop_requests.load(std::memory_order_acquire);
      if (stops != stops_handled) {
        stops_handled = stops;
        last_cmd_gen = command.generation();  // a twist queued before the stop is dropped
        if (!send_stop_now()) return;
      }
      std::int64_t now = mono_ns();
      if (now >= next_tick) {
        next_tick += cycle;
        if (next_tick <= now) next_tick = now + cycle;
        CommandSlot c;
        std::uint64_t gen = 0;
        if (command.read(c, gen) && gen != last_cmd_gen) {
          last_cmd_gen = gen;
          if (!send_twist_now(c.v)) return;
        } else if (!ur() && now - last_sent_ns >= heartbeat) {
          if (!send_all(tcp::generic::encode_heartbeat(++seq, tx))) return;
        }
      }
      // State freshness.
      now = mono_ns();
      const std::int64_t since = now - (got_state_this_session ? last_state_ns.load(std::memory_order_acquire)
                                                              : session_start_ns);
      if (since > stale && raw_link() != RobotLink::error) {
        fail("robot.tcp: no valid state from %s:%d for %.0f ms (robot.state_timeout_ms %.0f)", cfg.host.c_str(),
             cfg.state_port, static_cast<double>(since) * 1e-6, cfg.state_timeout_s * 1e3);
        set_link(RobotLink::error);
      }
      if (since > dead) {
        fail("robot.tcp: no valid state from %s:%d for %.0f ms: dropping the connection", cfg.host.c_str(),
             cfg.state_port, static_cast<double>(since) * 1e-6);
        set_link(RobotLink::error);
        return;
      }
      // Wait for data, a wake-up or the next tick.
      pollfd p[3] = {{wake_fd, POLLIN, 0}, {fd_state, POLLIN, 0}, {fd_cmd, POLLIN, 0}};
      const nfds_t np = two_sockets() ? 3 : 2;
      const std::int64_t until = std::min(next_tick, now + std::max<std::int64_t>(stale / 2, 1'000'000));
      const int ms = static_cast<int>(std::clamp<std::int64_t>((until - now + 999'999) / 1'000'000, 0, 100));
      const int r = ::poll(p, np, ms);
      if (r <= 0) continue;
      if (p[0].revents & POLLIN) drain_wake();
      if ((p[1].revents & (POLLIN | POLLHUP | POLLERR)) && !receive_state()) return;
      if (np == 3 && (p[2].revents & (POLLIN | POLLHUP | POLLERR)) && !drain_cmd()) return;
    }
  }

  void loop() {
    const std::int64_t min_wait = to_ns(cfg.reconnect_min_s);
    const std::int64_t max_wait = std::max(min_wait, to_ns(cfg.reconnect_max_s));
    std::int64_t wait = min_wait;
    while (run.load(std::memory_order_acquire)) {
      if (open_session()) {
        session();
        close_session();
        if (got_state_this_session) wait = min_wait;  // a session that worked resets the back-off
        if (raw_link() == RobotLink::connected) set_link(RobotLink::disconnected);
      } else {
        n_connect_failures.fetch_add(1, std::memory_order_relaxed);
        set_link(RobotLink::disconnected);  // no connection (an earlier error is in last_error())
      }
      if (!wait_until(mono_ns() + wait)) break;
      wait = std::min(wait * 2, max_wait);
    }
  }
};

// ---------------------------------------------------------------------------------------

bool tcp_settings_from(const config::CellConfig& cell, TcpRobotSettings& s, std::string& error) {
  if (!cell.robot.tcp) {
    error = "robot.tcp: missing (the robot controller's host and port)";
    return false;
  }
  const config::TcpRobotConfig& t = *cell.robot.tcp;
  s.dialect = t.dialect;
  s.host = t.host;
  s.port = t.port;
  s.state_port = t.state_port.value_or(t.port);
  s.cycle_s = t.cycle_s;
  s.state_timeout_s = cell.robot.state_timeout_s;
  s.connect_timeout_s = t.connect_timeout_s;
  s.reconnect_min_s = t.reconnect_min_s;
  s.reconnect_max_s = std::max(t.reconnect_min_s, t.reconnect_max_s);
  s.send_timeout_s = t.send_timeout_s;
  s.watchdog_s = t.watchdog_s;
  s.max_bad_messages = t.max_bad_messages;
  s.workspace.min_mm = cell.robot.workspace_min_mm;
  s.workspace.max_mm = cell.robot.workspace_max_mm;
  s.max_linear_speed_mm_s = cell.robot.max_linear_speed_mm_s;
  s.max_angular_speed_rad_s = cell.robot.max_angular_speed_rad_s;
  s.max_linear_accel_mm_s2 = cell.robot.max_linear_accel_mm_s2;
  if (s.host.empty()) {
    error = "robot.tcp.host: empty (expected the controller's host name or IP address)";
    return false;
  }
  if (s.port < 1 || s.port > 65535 || s.state_port < 1 || s.state_port > 65535) {
    error = "robot.tcp.port / state_port: outside 1 … 65535";
    return false;
  }
  if (!(s.cycle_s > 0) || !(s.connect_timeout_s > 0) || !(s.send_timeout_s > 0) || !(s.watchdog_s > 0) ||
      !(s.state_timeout_s > 0) || s.max_bad_messages < 1) {
    error = "robot.tcp: cycle, timeouts and max_bad_messages must be positive";
    return false;
  }
  if (s.dialect == config::TcpDialect::generic && s.state_port != s.port) {
    error = "robot.tcp.state_port: only the ur dialect has a separate state port (generic uses robot.tcp.port)";
    return false;
  }
  return true;
}

TcpRobot::TcpRobot(TcpRobotSettings settings, Clock& clock)
    : impl_(std::make_unique<Impl>(std::move(settings), clock)) {}

TcpRobot::~TcpRobot() = default;

const TcpRobotSettings& TcpRobot::settings() const noexcept { return impl_->cfg; }

namespace {
bool resolve(const std::string& host, int port, sockaddr_storage& out, socklen_t& len, std::string& error) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_NUMERICSERV;
  addrinfo* res = nullptr;
  const std::string p = std::to_string(port);
  const int rc = ::getaddrinfo(host.c_str(), p.c_str(), &hints, &res);
  if (rc != 0 || !res) {
    error = "robot.tcp.host: cannot resolve '" + host + "': " + ::gai_strerror(rc);
    return false;
  }
  std::memcpy(&out, res->ai_addr, res->ai_addrlen);
  len = res->ai_addrlen;
  ::freeaddrinfo(res);
  return true;
}
}  // namespace

StartupStatus TcpRobot::connect() {
  Impl& m = *impl_;
  if (m.io.joinable()) {
    return m.raw_link() == RobotLink::connected ? StartupStatus::success()
                                                : StartupStatus::failure(std::string(last_error()));
  }
  std::string err;
  if (!resolve(m.cfg.host, m.cfg.port, m.addr_cmd, m.addr_len, err)) return StartupStatus::failure(err);
  if (m.two_sockets()) {
    socklen_t l2 = 0;
    if (!resolve(m.cfg.host, m.cfg.state_port, m.addr_state, l2, err)) return StartupStatus::failure(err);
  }
  m.wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (m.wake_fd < 0) return StartupStatus::failure(std::string("robot.tcp: eventfd failed: ") + std::strerror(errno));
  m.run.store(true, std::memory_order_release);
  m.io = std::thread([&m] { m.loop(); });
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::nanoseconds(to_ns(m.cfg.connect_timeout_s));
  while (std::chrono::steady_clock::now() < deadline) {
    if (m.raw_link() == RobotLink::connected) return StartupStatus::success();
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::string last = last_error();
  m.stop_thread();
  char what[160];
  std::snprintf(what, sizeof what, "robot.tcp: no valid state from %s:%d (dialect %s) within %.0f ms", m.cfg.host.c_str(),
                m.cfg.state_port, config::to_string(m.cfg.dialect), m.cfg.connect_timeout_s * 1e3);
  return StartupStatus::failure(std::string(what) + (last.empty() ? "" : " (" + last + ")"));
}

bool TcpRobot::latest_state(RobotState& out) const noexcept {
  RobotState s;
  std::uint64_t gen = 0;
  if (!impl_->state.read(s, gen)) return false;
  s.link = link();
  out = s;
  return true;
}

RobotLink TcpRobot::link() const noexcept {
  const Impl& m = *impl_;
  const RobotLink l = m.raw_link();
  if (l != RobotLink::connected) return l;
  if (mono_ns() - m.last_state_ns.load(std::memory_order_acquire) > to_ns(m.cfg.state_timeout_s))
    return RobotLink::error;  // the I/O thread is late to notice (or stuck): the state is stale
  return l;
}

// One writer: the motion thread (the seqlock of `command` has a single writer).
CommandStatus TcpRobot::send_twist(const Twist& cmd, double t_s) noexcept {
  Impl& m = *impl_;
  if (!cmd.linear_mm_s.allFinite() || !cmd.angular_rad_s.allFinite() || !std::isfinite(t_s) ||
      cmd.linear_mm_s.norm() > m.cfg.max_linear_speed_mm_s * (1 + 1e-9) ||
      cmd.angular_rad_s.norm() > m.cfg.max_angular_speed_rad_s * (1 + 1e-9)) {
    m.error.set("robot.tcp: twist rejected (not finite, or beyond robot.max_linear_speed_mm_s / "
                "max_angular_speed_deg_s): nothing sent");
    return CommandStatus::rejected;
  }
  if (!m.session_up.load(std::memory_order_acquire)) return CommandStatus::link_down;
  CommandSlot c;
  for (Eigen::Index i = 0; i < 3; ++i) {
    c.v[i] = cmd.linear_mm_s[i];
    c.v[3 + i] = cmd.angular_rad_s[i];
  }
  c.t_s = t_s;
  m.command.write(c);
  return CommandStatus::ok;
}

CommandStatus TcpRobot::stop(double) noexcept {
  Impl& m = *impl_;
  m.stop_requests.fetch_add(1, std::memory_order_acq_rel);
  m.wake();
  return m.session_up.load(std::memory_order_acquire) ? CommandStatus::ok : CommandStatus::link_down;
}

const char* TcpRobot::last_error() const noexcept { return impl_->error.get(); }

IoStatus TcpRobot::set_digital_out(int index, bool value, double) noexcept {
  Impl& m = *impl_;
  const int n = m.ur() ? tcp::ur::kStandardOutputs : tcp::generic::kIoBits;
  if (index < 0 || index >= n) return IoStatus::no_such_io;
  if (!m.session_up.load(std::memory_order_acquire)) return IoStatus::link_down;
  const std::uint64_t bit = std::uint64_t{1} << index;
  if (value)
    m.out_value.fetch_or(bit, std::memory_order_acq_rel);
  else
    m.out_value.fetch_and(~bit, std::memory_order_acq_rel);
  m.out_pending.fetch_or(bit, std::memory_order_acq_rel);
  m.wake();
  return IoStatus::ok;
}

bool TcpRobot::digital_in(int index, bool& value) const noexcept {
  const Impl& m = *impl_;
  const int n = m.ur() ? tcp::ur::kIoBits : tcp::generic::kIoBits;
  if (index < 0 || index >= n || !m.io_known.load(std::memory_order_acquire)) return false;
  value = ((m.in_bits.load(std::memory_order_acquire) >> index) & 1U) != 0;
  return true;
}

bool TcpRobot::digital_out(int index, bool& value) const noexcept {
  const Impl& m = *impl_;
  const int n = m.ur() ? tcp::ur::kIoBits : tcp::generic::kIoBits;
  if (index < 0 || index >= n || !m.io_known.load(std::memory_order_acquire)) return false;
  value = ((m.out_bits.load(std::memory_order_acquire) >> index) & 1U) != 0;
  return true;
}

TcpRobotStats TcpRobot::stats() const noexcept {
  const Impl& m = *impl_;
  TcpRobotStats s;
  s.states = m.n_states.load(std::memory_order_relaxed);
  s.garbage = m.n_garbage.load(std::memory_order_relaxed);
  s.commands_sent = m.n_commands.load(std::memory_order_relaxed);
  s.sessions = m.n_sessions.load(std::memory_order_relaxed);
  s.connect_failures = m.n_connect_failures.load(std::memory_order_relaxed);
  return s;
}

std::unique_ptr<Robot> make_tcp_robot(const config::CellConfig& cell, Clock& clock, std::string& error) {
  TcpRobotSettings s;
  if (!tcp_settings_from(cell, s, error)) return nullptr;
  return std::make_unique<TcpRobot>(std::move(s), clock);
}

}  // namespace seamtrack::hal
