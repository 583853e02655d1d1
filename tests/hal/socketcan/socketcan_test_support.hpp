#pragma once
// Shared by the SocketCAN welder's tests: its config from a cell file, status frames, and a
// fake power source on the other end of a SOCK_SEQPACKET socketpair (this machine has no vcan
// module: the welder's code is the same, only the fd differs).
#include "seamtrack/hal/socketcan.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
#include <linux/can/error.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace seamtrack::test::socketcan {

namespace cfg = seamtrack::config;
using namespace std::chrono_literals;

inline cfg::LoadResult load_can(const std::string& socketcan_block) {
  return cfg::parse_cell_config(replaced(kMinimalCell, "welder:\n  backend: sim\n",
                                         "welder:\n  backend: socketcan\n  socketcan:\n" + socketcan_block),
                                "can.yaml");
}

inline cfg::SocketCanWelderConfig can_config(const std::string& extra = "") {
  const auto r = load_can("    interface: can0\n    node_id: 5\n    heartbeat_period_ms: 10\n    status_timeout_ms: 100\n" +
                          extra);
  EXPECT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors.front().to_string());
  return r.config ? *r.config->welder.socketcan : cfg::SocketCanWelderConfig{};
}

inline can_frame status_frame(canid_t id, std::uint8_t bits, std::uint8_t len = 2) {
  can_frame f{};
  f.can_id = id;
  f.len = len;
  f.data[0] = bits;
  return f;
}

// The other end of the bus: records what we send, answers with status frames every 5 ms
// whose arc bit follows the last arc command (unless told otherwise).
class FakePowerSource {
 public:
  /// status: whether it sends status frames from the start (set before its thread runs: a
  /// frame sent before the test could switch them off would make connect() succeed).
  FakePowerSource(const cfg::SocketCanWelderConfig& c, int fd, bool status = true) : c_(c), fd_(fd) {
    send_status = status;
    rx_.reserve(4096);  // no allocation while a no-allocation test counts every thread's
    thread_ = std::thread([this] { run(); });
  }
  ~FakePowerSource() {
    stop_ = true;
    thread_.join();
    if (fd_ >= 0) close(fd_);
  }
  std::vector<can_frame> received() {
    std::lock_guard lk(m_);
    return rx_;
  }
  std::atomic<bool> send_status{true}, fault{false}, inject_bus_error{false}, close_now{false};

 private:
  void run() {
    auto next = std::chrono::steady_clock::now();
    bool arc = false;
    while (!stop_) {
      if (close_now) {
        close(fd_);
        fd_ = -1;
        return;
      }
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 2) > 0) {
        can_frame f{};
        if (recv(fd_, &f, sizeof f, 0) == static_cast<ssize_t>(sizeof f)) {
          if (f.can_id == static_cast<canid_t>(c_.command_id)) arc = f.data[0] == c_.arc_on_data[0];
          std::lock_guard lk(m_);
          rx_.push_back(f);
        }
      }
      if (inject_bus_error.exchange(false)) {
        can_frame e{};
        e.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
        e.len = CAN_ERR_DLC;
        (void)send(fd_, &e, sizeof e, MSG_NOSIGNAL);
      }
      if (send_status && std::chrono::steady_clock::now() >= next) {
        next += 5ms;
        const can_frame s = status_frame(static_cast<canid_t>(c_.status_id), static_cast<std::uint8_t>((arc ? 1 : 0) | (fault ? 2 : 0)));
        (void)send(fd_, &s, sizeof s, MSG_NOSIGNAL);
      }
    }
  }
  cfg::SocketCanWelderConfig c_;
  int fd_;
  std::atomic<bool> stop_{false};
  std::mutex m_;
  std::vector<can_frame> rx_;
  std::thread thread_;
};

struct Bus {
  int ours = -1, theirs = -1;
  Bus() {
    int sv[2];
    EXPECT_EQ(socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, sv), 0);
    ours = sv[0];
    theirs = sv[1];
  }
};

template <class Pred>
inline bool wait_for(Pred p, std::chrono::milliseconds limit = 1000ms) {
  const auto until = std::chrono::steady_clock::now() + limit;
  while (!p()) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(1ms);
  }
  return true;
}

}  // namespace seamtrack::test::socketcan
