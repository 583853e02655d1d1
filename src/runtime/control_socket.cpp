#include "seamtrack/runtime/control_socket.hpp"

#include "seamtrack/runtime/rt_thread.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <system_error>
#include <utility>

namespace seamtrack::runtime {
namespace {

using Clock = std::chrono::steady_clock;

constexpr int kPollSliceMs = 100;                 // how often the server thread looks at stop_
constexpr std::size_t kMaxReplyBytes = 1 << 20;   // the client gives up on longer replies
constexpr std::size_t kMaxDrainBytes = 64 * 1024; // unread request bytes discarded before close

std::string errno_text(int err) { return std::error_code(err, std::generic_category()).message(); }

/// Closes the descriptor on scope exit.
struct Fd {
  int fd = -1;
  explicit Fd(int f) : fd(f) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
  int release() { return std::exchange(fd, -1); }
};

/// Milliseconds left until `deadline`, rounded up (0 when it has passed).
int remaining_ms(Clock::time_point deadline) {
  const auto left = deadline - Clock::now();
  if (left <= Clock::duration::zero()) return 0;
  return static_cast<int>(std::chrono::ceil<std::chrono::milliseconds>(left).count());
}

/// Fills `addr` for `path`; false with `error` set when it does not fit sun_path.
bool make_address(const std::string& path, sockaddr_un& addr, std::string& error) {
  addr = sockaddr_un{};
  addr.sun_family = AF_UNIX;
  constexpr std::size_t limit = sizeof(addr.sun_path) - 1;  // room for the terminating NUL
  if (path.empty()) {
    error = "empty control socket path";
    return false;
  }
  if (path.find('\0') != std::string::npos) {
    error = fmt::format("control socket path {} contains a NUL byte", path);
    return false;
  }
  if (path.size() > limit) {
    error = fmt::format("control socket path {} is too long ({} bytes; a Unix socket path has at most {})", path,
                        path.size(), limit);
    return false;
  }
  path.copy(addr.sun_path, path.size());
  return true;
}

int connect_to(int fd, const sockaddr_un& addr) {
  return ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr));
}

/// One JSON error reply, {"ok":false,"error":"..."}.
std::string error_reply(const std::string& message) { return R"({"ok":false,"error":)" + json_quote(message) + "}"; }

/// " \t\r" trimmed from both ends.
std::string trim(const std::string& s) {
  const char* ws = " \t\r";
  const std::size_t b = s.find_first_not_of(ws);
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(ws) - b + 1);
}

/// Sends all of `data` before `deadline` (MSG_NOSIGNAL: a vanished peer is an error, not SIGPIPE).
/// Returns "" or what went wrong.
std::string send_all(int fd, const std::string& data, Clock::time_point deadline) {
  std::size_t off = 0;
  while (off < data.size()) {
    const ssize_t n = ::send(fd, data.data() + off, data.size() - off, MSG_NOSIGNAL);
    if (n >= 0) {
      off += static_cast<std::size_t>(n);
      continue;
    }
    if (errno == EINTR) continue;
    if (errno != EAGAIN && errno != EWOULDBLOCK) return errno_text(errno);
    const int ms = remaining_ms(deadline);
    if (ms == 0) return "timed out";
    pollfd p{fd, POLLOUT, 0};
    if (::poll(&p, 1, ms) < 0 && errno != EINTR) return errno_text(errno);
  }
  return "";
}

}  // namespace

std::string json_quote(const std::string& text) {
  std::string out = "\"";
  for (const char c : text) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          out += fmt::format("\\u{:04x}", static_cast<unsigned>(static_cast<unsigned char>(c)));
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

// ---------------------------------------------------------------------------------------
// Server.

ControlServer::ControlServer(std::string path, Handler handler) : path_(std::move(path)), handler_(std::move(handler)) {
  sockaddr_un addr{};
  std::string error;
  if (!make_address(path_, addr, error)) throw std::runtime_error(error);

  // Something already at the path: a socket nobody listens on is a stale one (a daemon that
  // died without cleaning up) and goes; a live one, or anything that is not a socket, stays.
  struct stat st {};
  if (::lstat(path_.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) {
      throw std::runtime_error(fmt::format("control socket path {} exists and is not a socket; not removing it "
                                           "(move it away or set another control.socket_path)",
                                           path_));
    }
    Fd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
    if (probe.fd < 0) throw std::runtime_error(fmt::format("control socket {}: socket: {}", path_, errno_text(errno)));
    if (connect_to(probe.fd, addr) == 0 || errno == EAGAIN || errno == EINPROGRESS) {
      // Accepted, or queued on a full backlog: somebody is listening.
      throw std::runtime_error(fmt::format("another seamtrackd is listening on {}", path_));
    }
    const int e = errno;
    if (e != ECONNREFUSED) {
      throw std::runtime_error(fmt::format("cannot check the existing control socket {}: {}", path_, errno_text(e)));
    }
    if (::unlink(path_.c_str()) != 0 && errno != ENOENT) {
      throw std::runtime_error(fmt::format("cannot remove the stale control socket {}: {}", path_, errno_text(errno)));
    }
    spdlog::info("control socket {}: removed a stale socket file", path_);
  }

  Fd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (fd.fd < 0) throw std::runtime_error(fmt::format("control socket {}: socket: {}", path_, errno_text(errno)));
  if (::bind(fd.fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    const int e = errno;
    throw std::runtime_error(fmt::format("cannot bind the control socket {}: {}{}", path_, errno_text(e),
                                         e == ENOENT ? " (does the directory exist?)" : ""));
  }
  // From here on the file is ours: remove it again if anything below fails.
  auto fail = [&](const std::string& what, int e) {
    ::unlink(path_.c_str());
    return std::runtime_error(fmt::format("control socket {}: {}: {}", path_, what, errno_text(e)));
  };
  if (::stat(path_.c_str(), &st) != 0) throw fail("stat", errno);
  dev_ = static_cast<std::uint64_t>(st.st_dev);
  ino_ = static_cast<std::uint64_t>(st.st_ino);
  if (::chmod(path_.c_str(), 0660) != 0) throw fail("chmod 0660", errno);
  if (::listen(fd.fd, 16) != 0) throw fail("listen", errno);
  spdlog::info("control socket listening on {} (mode 0660)", path_);
  listen_fd_ = fd.release();
  try {
    thread_ = std::thread([this] { serve(); });
  } catch (const std::system_error& e) {
    ::close(listen_fd_);
    throw fail("cannot start the serving thread", e.code().value());
  }
}

ControlServer::~ControlServer() {
  stop_.store(true, std::memory_order_relaxed);
  if (thread_.joinable()) thread_.join();
  if (listen_fd_ >= 0) ::close(listen_fd_);
  // Unlink only our own socket file: not one a later daemon has bound at the same path.
  struct stat st {};
  if (::lstat(path_.c_str(), &st) == 0 && static_cast<std::uint64_t>(st.st_dev) == dev_ &&
      static_cast<std::uint64_t>(st.st_ino) == ino_) {
    ::unlink(path_.c_str());
  }
}

void ControlServer::serve() {
  set_current_thread_name("st-control");
  while (!stop_.load(std::memory_order_relaxed)) {
    pollfd p{listen_fd_, POLLIN, 0};
    const int n = ::poll(&p, 1, kPollSliceMs);
    if (n <= 0) {
      if (n < 0 && errno != EINTR) {
        spdlog::error("control socket {}: poll: {}", path_, errno_text(errno));
        std::this_thread::sleep_for(std::chrono::milliseconds(kPollSliceMs));
      }
      continue;
    }
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (fd < 0) {
      const int e = errno;
      if (e == EAGAIN || e == EWOULDBLOCK || e == EINTR || e == ECONNABORTED) continue;
      spdlog::warn("control socket {}: accept: {}", path_, errno_text(e));
      // Out of descriptors or memory: the listener stays readable, so do not spin on it.
      std::this_thread::sleep_for(std::chrono::milliseconds(kPollSliceMs));
      continue;
    }
    const Fd client(fd);
    serve_one(client.fd);
  }
}

void ControlServer::serve_one(int fd) {
  const auto timeout = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(kControlRequestTimeoutS));
  const Clock::time_point deadline = Clock::now() + timeout;

  // Read up to the first '\n', at most kControlMaxRequestBytes before it, within the timeout.
  std::string line;
  enum class Got { a_line, too_long, no_line, eof } got = Got::no_line;
  char buf[512];
  while (true) {
    if (stop_.load(std::memory_order_relaxed)) return;
    const int ms = remaining_ms(deadline);
    if (ms == 0) break;
    pollfd p{fd, POLLIN, 0};
    const int n = ::poll(&p, 1, std::min(ms, kPollSliceMs));
    if (n < 0 && errno != EINTR) return;
    if (n <= 0) continue;
    const ssize_t r = ::recv(fd, buf, sizeof(buf), 0);
    if (r < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) continue;
      return;  // the connection broke: nobody to answer
    }
    if (r == 0) {
      got = Got::eof;
      break;
    }
    line.append(buf, static_cast<std::size_t>(r));
    const std::size_t nl = line.find('\n');
    if (nl != std::string::npos) {
      line.resize(nl);
      got = line.size() > kControlMaxRequestBytes ? Got::too_long : Got::a_line;
      break;
    }
    if (line.size() > kControlMaxRequestBytes) {
      got = Got::too_long;
      break;
    }
  }

  std::string reply;
  switch (got) {
    case Got::a_line: {
      const std::string command = trim(line);
      if (command.empty()) {
        reply = error_reply("empty request (expected one command word and a newline)");
        break;
      }
      try {
        reply = handler_(command);
        if (reply.empty()) reply = error_reply("internal error: empty reply to '" + command + "'");
      } catch (const std::exception& e) {
        spdlog::error("control socket {}: command '{}': {}", path_, command, e.what());
        reply = error_reply(std::string("internal error: ") + e.what());
      } catch (...) {
        spdlog::error("control socket {}: command '{}': unknown exception", path_, command);
        reply = error_reply("internal error: unknown exception");
      }
      break;
    }
    case Got::too_long:
      reply = error_reply(fmt::format("request longer than {} bytes (expected one command word and a newline)",
                                      kControlMaxRequestBytes));
      break;
    case Got::no_line:
      reply = error_reply(fmt::format("{} within {:g} s (expected one command word and a newline)",
                                      line.empty() ? "no request" : "no complete request line", kControlRequestTimeoutS));
      break;
    case Got::eof:
      if (line.empty()) return;  // connected and left (e.g. another daemon probing the path)
      reply = error_reply("incomplete request (the connection was closed before the newline)");
      break;
  }
  if (got != Got::a_line) spdlog::debug("control socket {}: bad request: {}", path_, reply);

  // One line: a well-formed JSON object has newlines only between tokens, where a space does
  // as well.
  for (char& c : reply) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  reply += '\n';
  requests_.fetch_add(1, std::memory_order_relaxed);
  const std::string err = send_all(fd, reply, Clock::now() + timeout);
  if (!err.empty()) {
    spdlog::debug("control socket {}: reply not sent: {}", path_, err);
    return;
  }
  // Discard what the client sent beyond its line (so closing with unread data does not reset
  // the connection under the reply), without waiting for more.
  ::shutdown(fd, SHUT_WR);
  std::size_t drained = 0;
  while (drained < kMaxDrainBytes) {
    const ssize_t r = ::recv(fd, buf, sizeof(buf), 0);
    if (r <= 0) break;
    drained += static_cast<std::size_t>(r);
  }
}

// ---------------------------------------------------------------------------------------
// Client.

ControlReply control_request(const std::string& socket_path, const std::string& command, double timeout_s) {
  ControlReply reply;
  if (!std::isfinite(timeout_s) || timeout_s <= 0) {
    reply.error = fmt::format("timeout {} s: expected a positive number of seconds", timeout_s);
    return reply;
  }
  if (command.find_first_of("\r\n") != std::string::npos) {
    reply.error = "the command must be a single line";
    return reply;
  }
  sockaddr_un addr{};
  if (!make_address(socket_path, addr, reply.error)) return reply;
  const Clock::time_point deadline =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout_s));
  const std::string within = fmt::format("within {:g} s", timeout_s);

  const Fd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (fd.fd < 0) {
    reply.error = fmt::format("cannot connect to {}: socket: {}", socket_path, errno_text(errno));
    return reply;
  }
  // Connect. A Unix socket connects at once or fails, except on a full backlog (EAGAIN),
  // where retrying until the deadline is the only way to wait.
  while (connect_to(fd.fd, addr) != 0) {
    const int e = errno;
    if (e == EINTR) continue;
    if (e == EAGAIN || e == EINPROGRESS) {
      if (remaining_ms(deadline) == 0) {
        reply.error = fmt::format("cannot connect to {}: the daemon did not accept the connection {}", socket_path, within);
        return reply;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      continue;
    }
    if (e == EISCONN) break;
    const char* hint = "";
    if (e == ENOENT || e == ECONNREFUSED) hint = " (is seamtrackd running?)";
    if (e == EACCES || e == EPERM) hint = " (the socket is mode 0660: run as its owner or a member of its group)";
    reply.error = fmt::format("cannot connect to {}: {}{}", socket_path, errno_text(e), hint);
    return reply;
  }

  const std::string sent = send_all(fd.fd, command + '\n', deadline);
  if (!sent.empty()) {
    reply.error = sent == "timed out" ? fmt::format("{} did not take the request {}", socket_path, within)
                                      : fmt::format("cannot send to {}: {}", socket_path, sent);
    return reply;
  }

  // Read one line; a last line without its newline counts when the server closes after it.
  std::string data;
  char buf[4096];
  while (true) {
    const std::size_t nl = data.find('\n');
    if (nl != std::string::npos) {
      data.resize(nl);
      break;
    }
    if (data.size() > kMaxReplyBytes) {
      reply.error = fmt::format("the reply from {} is longer than {} bytes", socket_path, kMaxReplyBytes);
      return reply;
    }
    const ssize_t r = ::recv(fd.fd, buf, sizeof(buf), 0);
    if (r > 0) {
      data.append(buf, static_cast<std::size_t>(r));
      continue;
    }
    if (r == 0) {
      if (data.empty()) {
        reply.error = fmt::format("{} closed the connection without a reply", socket_path);
        return reply;
      }
      break;
    }
    const int e = errno;
    if (e == EINTR) continue;
    if (e != EAGAIN && e != EWOULDBLOCK) {
      reply.error = fmt::format("cannot read the reply from {}: {}", socket_path, errno_text(e));
      return reply;
    }
    const int ms = remaining_ms(deadline);
    if (ms == 0) {
      reply.error = fmt::format("no reply from {} {}", socket_path, within);
      return reply;
    }
    pollfd p{fd.fd, POLLIN, 0};
    if (::poll(&p, 1, ms) < 0 && errno != EINTR) {
      reply.error = fmt::format("cannot read the reply from {}: poll: {}", socket_path, errno_text(errno));
      return reply;
    }
  }
  if (!data.empty() && data.back() == '\r') data.pop_back();
  reply.ok = true;
  reply.json = std::move(data);
  return reply;
}

}  // namespace seamtrack::runtime
