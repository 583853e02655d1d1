#pragma once
// Test support of the modbus backend: the pymodbus server (fake_plc.py) as a child process
// that is always killed (RAII), a libmodbus client for the test's own look at the tables,
// and a cell config pointing at the server.
#include "seamtrack/config/cell_config.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
// libmodbus as a client of the test itself (the backend links it; /usr/include/modbus).
#include <modbus/modbus.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

namespace seamtrack::test {

inline double mono_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// /usr/bin/python3 tests/hal/modbus/fake_plc.py ARGS on 127.0.0.1, a free port of its own
/// choosing (or --port given in args). Killed (SIGKILL) and reaped when destroyed.
class FakePlc {
 public:
  explicit FakePlc(const std::vector<std::string>& args) {
    int out[2], in[2];
    if (pipe2(out, O_CLOEXEC) != 0 || pipe2(in, O_CLOEXEC) != 0) return;
    std::vector<std::string> argv_s = {"/usr/bin/python3", std::string(SEAMTRACK_SOURCE_DIR) + "/tests/hal/modbus/fake_plc.py"};
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_ = fork();
    if (pid_ == 0) {
      dup2(in[0], 0);
      dup2(out[1], 1);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(in[0]);
    close(out[1]);
    stdin_ = in[1];  // the child exits when this closes
    out_ = out[0];
    // Wait (at most 15 s) for "PORT <n>".
    std::string line;
    const double deadline = mono_s() + 15;
    while (mono_s() < deadline && line.find('\n') == std::string::npos) {
      pollfd p{out_, POLLIN, 0};
      if (poll(&p, 1, 100) <= 0) continue;
      char buf[128];
      const ssize_t n = read(out_, buf, sizeof buf);
      if (n <= 0) break;
      line.append(buf, static_cast<std::size_t>(n));
    }
    if (std::sscanf(line.c_str(), "PORT %d", &port_) != 1) port_ = 0;
  }
  ~FakePlc() {
    kill_now();
    if (stdin_ >= 0) close(stdin_);
    if (out_ >= 0) close(out_);
  }
  FakePlc(const FakePlc&) = delete;
  FakePlc& operator=(const FakePlc&) = delete;

  bool ok() const { return port_ > 0; }
  int port() const { return port_; }
  void kill_now() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    int st = 0;
    waitpid(pid_, &st, 0);
    pid_ = -1;
  }
  void pause() { if (pid_ > 0) ::kill(pid_, SIGSTOP); }
  void resume() { if (pid_ > 0) ::kill(pid_, SIGCONT); }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  int stdin_ = -1, out_ = -1;
};

/// The test's own Modbus client (1 s timeouts).
class Client {
 public:
  explicit Client(int port) {
    ctx_ = modbus_new_tcp("127.0.0.1", port);
    if (ctx_ == nullptr) return;
    modbus_set_response_timeout(ctx_, 1, 0);
    if (modbus_connect(ctx_) != 0) {
      modbus_free(ctx_);
      ctx_ = nullptr;
    }
  }
  ~Client() {
    if (ctx_ != nullptr) {
      modbus_close(ctx_);
      modbus_free(ctx_);
    }
  }
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;
  bool ok() const { return ctx_ != nullptr; }
  std::vector<std::uint16_t> regs(int addr, int n) {
    std::vector<std::uint16_t> v(static_cast<std::size_t>(n));
    if (modbus_read_registers(ctx_, addr, n, v.data()) != n) v.clear();
    return v;
  }
  bool write_reg(int addr, std::uint16_t v) { return modbus_write_register(ctx_, addr, v) == 1; }
  bool write_regs(int addr, const std::uint16_t* v, int n) { return modbus_write_registers(ctx_, addr, n, v) == n; }
  bool write_coil(int addr, bool v) { return modbus_write_bit(ctx_, addr, v ? 1 : 0) == 1; }
  int coil(int addr) {
    std::uint8_t b = 0;
    return modbus_read_bits(ctx_, addr, 1, &b) == 1 ? b : -1;
  }

 private:
  modbus_t* ctx_ = nullptr;
};

/// A cell (the minimal one) whose robot and welder are the modbus backends on `port`, with
/// `robot_extra` / `welder_extra` YAML lines (4-space indented keys) added to their maps.
inline config::CellConfig modbus_cell(int port, const std::string& robot_extra = "", const std::string& welder_extra = "") {
  std::string text = replaced(kMinimalCell, "robot:\n  backend: sim\n",
                              "robot:\n  backend: modbus\n  modbus:\n    host: 127.0.0.1\n    port: " +
                                  std::to_string(port) + "\n" + robot_extra);
  text = replaced(text, "welder:\n  backend: sim\n",
                  "welder:\n  backend: modbus\n  modbus:\n    host: 127.0.0.1\n    port: " + std::to_string(port) +
                      "\n    arc_on_coil: 20\n" + welder_extra);
  const auto r = config::parse_cell_config(text, "modbus-test.yaml");
  std::string errs;
  for (const auto& e : r.errors) errs += e.to_string() + "\n";
  EXPECT_TRUE(r.ok()) << errs << text;
  return r.config.value_or(config::CellConfig{});
}

/// Polls `pred` every millisecond for at most `timeout_s`; the time it took, or -1.
template <class P>
double wait_for(P&& pred, double timeout_s) {
  const double t0 = mono_s();
  while (mono_s() - t0 < timeout_s) {
    if (pred()) return mono_s() - t0;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return pred() ? mono_s() - t0 : -1;
}

}  // namespace seamtrack::test
