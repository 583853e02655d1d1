#pragma once
// A fake robot controller for the tcp backend's tests: listens on 127.0.0.1 (ephemeral
// port), accepts one client at a time, streams states (ur: real-time messages; generic:
// P lines after the HELLO exchange) every period, and records every line it receives with
// its arrival time. Behaviour switches (stall, garbage, close, refuse) are atomics the
// test flips while it runs. Everything is bounded: poll timeouts of a few ms, and the
// destructor stops the thread.
#include "seamtrack/hal/tcp_protocol.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace seamtrack::test {

inline double steady_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// Polls `pred` every millisecond for at most `timeout_s`; true when it became true.
inline bool wait_for(const std::function<bool()>& pred, double timeout_s) {
  const double end = steady_s() + timeout_s;
  while (steady_s() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return pred();
}

class FakeController {
 public:
  enum class Dialect { ur, generic };
  struct Line {
    double t_s;
    std::string text;
  };

  explicit FakeController(Dialect d, bool stream_state = true, double period_s = 0.004)
      : dialect_(d), stream_(stream_state), period_s_(period_s) {
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const int one = 1;
    ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = 0;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    ::listen(listen_fd_, 4);
    socklen_t len = sizeof a;
    ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] { run(); });
  }
  ~FakeController() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
    if (listen_fd_ >= 0) ::close(listen_fd_);
  }
  FakeController(const FakeController&) = delete;
  FakeController& operator=(const FakeController&) = delete;

  int port() const { return port_; }

  // ---- behaviour ----
  std::atomic<bool> stall{false};         // stop sending states (connection stays open)
  std::atomic<int> garbage_burst{0};      // send this many invalid messages next, then resume
  std::atomic<bool> close_now{false};     // close the current client (then accept again)
  std::atomic<bool> refuse{false};        // accept and close at once
  std::atomic<bool> outside_workspace{false};  // states with x = 1e6 mm
  std::atomic<bool> nan_pose{false};
  std::atomic<bool> bad_frame{false};     // ur: one size field outside 1060 … 4096
  std::atomic<bool> halted{false};        // generic HALT / ur protective stop
  std::atomic<int> hello_version{hal::tcp::generic::kVersion};
  std::atomic<std::uint64_t> inputs{0};

  void set_pose_mm(const Vec3& p, const Vec3& rv) {
    std::lock_guard<std::mutex> l(mu_);
    pos_mm_ = p;
    rv_ = rv;
  }

  // ---- observations ----
  std::vector<Line> lines() const {
    std::lock_guard<std::mutex> l(mu_);
    return lines_;
  }
  void clear_lines() {
    std::lock_guard<std::mutex> l(mu_);
    lines_.clear();
  }
  int accepts() const { return accepts_.load(); }
  std::vector<double> accept_times() const {
    std::lock_guard<std::mutex> l(mu_);
    return accept_times_;
  }
  std::uint64_t outputs() const { return outputs_.load(); }
  bool connected() const { return client_up_.load(); }

 private:
  void run() {
    while (!stop_.load()) {
      pollfd p{listen_fd_, POLLIN, 0};
      if (::poll(&p, 1, 5) <= 0) continue;
      const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
      if (fd < 0) continue;
      accepts_.fetch_add(1);
      {
        std::lock_guard<std::mutex> l(mu_);
        accept_times_.push_back(steady_s());
      }
      if (refuse.load()) {
        ::close(fd);
        continue;
      }
      const int one = 1;
      ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      client_up_.store(true);
      serve(fd);
      client_up_.store(false);
      ::close(fd);
    }
  }

  bool send_bytes(int fd, const void* data, std::size_t n) {
    const char* c = static_cast<const char*>(data);
    while (n > 0) {
      const ssize_t w = ::send(fd, c, n, MSG_NOSIGNAL);
      if (w <= 0) return false;
      c += w;
      n -= static_cast<std::size_t>(w);
    }
    return true;
  }

  bool send_state(int fd) {
    Vec3 p, rv;
    {
      std::lock_guard<std::mutex> l(mu_);
      p = pos_mm_;
      rv = rv_;
    }
    if (outside_workspace.load()) p.x() = 1e6;
    if (nan_pose.load()) p.y() = std::nan("");
    if (dialect_ == Dialect::ur) {
      hal::tcp::ur::State s;
      s.controller_time_s = steady_s();
      s.pose.position_mm = p;
      s.pose.rotation_vector_rad = rv;
      s.digital_inputs = static_cast<std::uint32_t>(inputs.load());
      s.digital_outputs = static_cast<std::uint32_t>(outputs_.load());
      s.robot_mode = hal::tcp::ur::kRobotModeRunning;
      s.safety_mode = halted.load() ? 3 : hal::tcp::ur::kSafetyModeNormal;
      std::uint8_t buf[1116];
      const std::size_t n = hal::tcp::ur::encode_state(s, sizeof buf, buf);
      return send_bytes(fd, buf, n);
    }
    if (!hello_done_) return true;
    hal::tcp::generic::PoseReply r;
    r.sequence = last_seq_;
    r.pose.position_mm = p;
    r.pose.rotation_vector_rad = rv;
    r.digital_inputs = inputs.load();
    r.digital_outputs = outputs_.load();
    r.status = halted.load() ? hal::tcp::generic::ControllerStatus::halt : hal::tcp::generic::ControllerStatus::ready;
    char buf[512];
    std::size_t n = hal::tcp::generic::encode_pose_reply(r, buf);
    if (n == 0) {  // NaN: encode_pose_reply refuses non-finite values, so write it by hand
      n = static_cast<std::size_t>(std::snprintf(buf, sizeof buf, "P %u 1 nan 3 0 0 0 0 0 READY\n", last_seq_));
    }
    return send_bytes(fd, buf, n);
  }

  bool send_garbage(int fd) {
    if (dialect_ == Dialect::ur) {
      // A well-framed message whose pose is not finite (size field intact).
      hal::tcp::ur::State s;
      s.pose.position_mm = Vec3(1, 2, 3);
      s.robot_mode = hal::tcp::ur::kRobotModeRunning;
      s.safety_mode = 1;
      std::uint8_t buf[1116];
      const std::size_t n = hal::tcp::ur::encode_state(s, sizeof buf, buf);
      std::memset(buf + hal::tcp::ur::kOffsetToolVectorActual, 0xFF, 8);  // a NaN
      return send_bytes(fd, buf, n);
    }
    static const char* const kGarbage = "P 1 2 3\n";
    return send_bytes(fd, kGarbage, std::strlen(kGarbage));
  }

  void on_line(int fd, const std::string& text) {
    {
      std::lock_guard<std::mutex> l(mu_);
      lines_.push_back({steady_s(), text});
    }
    if (dialect_ == Dialect::ur) {
      const auto k = text.find("set_standard_digital_out(");
      if (k != std::string::npos) {
        const int idx = std::atoi(text.c_str() + k + 25);
        const bool v = text.find("True") != std::string::npos;
        const std::uint64_t bit = std::uint64_t{1} << idx;
        if (v)
          outputs_.fetch_or(bit);
        else
          outputs_.fetch_and(~bit);
      }
      return;
    }
    hal::tcp::generic::Command c;
    if (hal::tcp::generic::decode_command(std::span<const char>(text.data(), text.size()), c) !=
        hal::tcp::DecodeStatus::ok)
      return;
    if (c.kind == 'L') {
      char buf[64];
      const std::size_t n = hal::tcp::generic::encode_controller_hello(hello_version.load(), buf);
      send_bytes(fd, buf, n);
      hello_done_ = true;
    } else if (c.kind == 'V' || c.kind == 'S') {
      last_seq_ = c.sequence;
    } else if (c.kind == 'O') {
      const std::uint64_t bit = std::uint64_t{1} << c.index;
      if (c.value)
        outputs_.fetch_or(bit);
      else
        outputs_.fetch_and(~bit);
    }
  }

  void serve(int fd) {
    hello_done_ = false;
    last_seq_ = 0;
    std::string pending;
    double next = steady_s();
    while (!stop_.load()) {
      if (close_now.exchange(false)) return;
      const double now = steady_s();
      if (stream_ && now >= next) {
        next = now + period_s_;
        if (bad_frame.exchange(false)) {
          const std::uint8_t b[8] = {0, 0, 0, 8, 1, 2, 3, 4};
          if (!send_bytes(fd, b, sizeof b)) return;
        } else if (garbage_burst.load() > 0) {
          garbage_burst.fetch_sub(1);
          if (!send_garbage(fd)) return;
        } else if (!stall.load()) {
          if (!send_state(fd)) return;
        }
      }
      pollfd p{fd, POLLIN, 0};
      const int r = ::poll(&p, 1, 1);
      if (r <= 0) continue;
      char buf[4096];
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) return;
      pending.append(buf, static_cast<std::size_t>(n));
      for (std::size_t nl; (nl = pending.find('\n')) != std::string::npos;) {
        on_line(fd, pending.substr(0, nl));
        pending.erase(0, nl + 1);
      }
    }
  }

  const Dialect dialect_;
  const bool stream_;
  const double period_s_;
  int listen_fd_ = -1;
  int port_ = 0;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<int> accepts_{0};
  std::atomic<bool> client_up_{false};
  std::atomic<std::uint64_t> outputs_{0};
  mutable std::mutex mu_;
  std::vector<Line> lines_;
  std::vector<double> accept_times_;
  Vec3 pos_mm_ = Vec3(400, -100, 300);
  Vec3 rv_ = Vec3(0, 3.0, 0);
  // serve() thread only.
  bool hello_done_ = false;
  std::uint32_t last_seq_ = 0;
};

}  // namespace seamtrack::test
