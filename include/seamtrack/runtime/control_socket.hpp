#pragma once
// The daemon's control socket (docs/control.md): a local Unix stream socket, never a network
// listener. One request per connection: the client sends one line (a command word, at most
// 256 bytes, ending in '\n'), the server answers one line of JSON and closes.
//
//   runtime::ControlServer server(cfg.control.socket_path, [&](const std::string& cmd) {
//     return daemon.handle(cmd);  // e.g. {"ok":true,"state":"IDLE",...}
//   });
//
//   const runtime::ControlReply r = runtime::control_request(path, "status", 2.0);
//   if (!r.ok) std::cerr << r.error << '\n';   // no daemon reachable
//
// Neither side is real-time code: the server has its own ordinary (SCHED_OTHER) thread,
// which also runs the handler; both allocate.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <thread>

namespace seamtrack::runtime {

/// Longest request line the server accepts, without its '\n'.
inline constexpr std::size_t kControlMaxRequestBytes = 256;
/// How long the server waits for a connection's request line (and for its reply to drain).
inline constexpr double kControlRequestTimeoutS = 1.0;

/// The daemon's control socket: a local Unix stream socket (never a network listener).
/// One request per connection: the client sends one line (a command word, at most 256 bytes,
/// ending in '\n'), the server answers one line of JSON and closes. The handler runs on the
/// server's own thread (not a real-time thread); it must be thread-safe w.r.t. the daemon.
/// Connections are served one after the other; none can hold the server for longer than
/// kControlRequestTimeoutS plus the handler's own time.
class ControlServer {
 public:
  using Handler = std::function<std::string(const std::string& command)>;  // returns one JSON object, no newline

  /// Removes a stale socket file at `path` (only if it is a socket nobody listens on; refuses
  /// to delete anything else), binds, sets mode 0660 (chmod), listens, and starts the serving
  /// thread. Throws std::runtime_error naming the path and the errno text on failure (path
  /// too long for sun_path, directory missing, permission, a live daemon already listening
  /// there -> "another seamtrackd is listening on PATH").
  ControlServer(std::string path, Handler handler);
  /// Stops the thread (it polls with a 100 ms timeout, so it notices within that), closes
  /// the socket and unlinks the path (if it is still the socket this server bound).
  ~ControlServer();

  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  const std::string& path() const noexcept { return path_; }
  /// Connections answered so far (with the handler's reply or a protocol error).
  std::uint64_t requests() const noexcept { return requests_.load(std::memory_order_relaxed); }

 private:
  void serve();
  void serve_one(int fd);

  std::string path_;
  Handler handler_;
  int listen_fd_ = -1;
  std::uint64_t dev_ = 0, ino_ = 0;  // identity of the socket file we bound
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> requests_{0};
  std::thread thread_;
};

struct ControlReply {
  bool ok = false;    // a reply line arrived
  std::string json;   // the reply line (no newline)
  std::string error;  // when !ok: "cannot connect to PATH: No such file or directory (is seamtrackd running?)" etc.
};

/// Client: connect, send command + '\n', read one line, all within timeout_s in total.
/// Never throws for I/O problems; they come back in ControlReply::error.
ControlReply control_request(const std::string& socket_path, const std::string& command, double timeout_s);

/// `text` as a JSON string literal, quotes included (for replies built without a JSON library).
std::string json_quote(const std::string& text);

}  // namespace seamtrack::runtime
