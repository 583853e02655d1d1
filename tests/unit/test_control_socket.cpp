// The control socket (docs/control.md): the server's protocol, its handling of stale, live and
// foreign files at the path, and its robustness against bad clients; the client's errors.
// Every socket lives in a fresh directory under /tmp; every test is bounded by a few seconds.
#include "seamtrack/runtime/control_socket.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <poll.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <thread>

using namespace seamtrack::runtime;
using ::testing::HasSubstr;

namespace {

using Clock = std::chrono::steady_clock;

/// {"ok":true,"command":"<cmd>"}
std::string echo(const std::string& command) { return R"({"ok":true,"command":)" + json_quote(command) + "}"; }

/// The message of the std::runtime_error that f throws ("" and a test failure if it throws none).
template <typename F>
std::string thrown(F&& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no std::runtime_error thrown";
  return "";
}

sockaddr_un address(const std::string& path) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  path.copy(a.sun_path, sizeof(a.sun_path) - 1);
  return a;
}

/// A connected client socket (blocking), or -1.
int connect_raw(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  const sockaddr_un a = address(path);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

/// Everything the server sends on fd until it closes, waiting at most timeout_s.
std::string read_all(int fd, double timeout_s) {
  std::string data;
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout_s));
  char buf[1024];
  while (Clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 50) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof(buf), 0);
    if (n <= 0) break;
    data.append(buf, static_cast<std::size_t>(n));
  }
  return data;
}

/// Sends `bytes` as they are on a fresh connection and returns the whole answer.
std::string raw_exchange(const std::string& path, const std::string& bytes) {
  const int fd = connect_raw(path);
  EXPECT_GE(fd, 0) << "cannot connect to " << path;
  if (fd < 0) return "";
  EXPECT_EQ(::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL), static_cast<ssize_t>(bytes.size()));
  std::string reply = read_all(fd, 3.0);
  ::close(fd);
  return reply;
}

class ControlSocket : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/seamtrack-ctl-test-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr) << "mkdtemp: " << std::strerror(errno);
    dir_ = tmpl;
    path_ = dir_ + "/seamtrackd.sock";
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  std::string dir_, path_;
};

}  // namespace

TEST_F(ControlSocket, ClientGetsTheHandlersReply) {
  ControlServer server(path_, echo);
  EXPECT_EQ(server.path(), path_);
  const ControlReply r = control_request(path_, "status", 2.0);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.json, R"({"ok":true,"command":"status"})");
  EXPECT_EQ(r.error, "");
  EXPECT_EQ(server.requests(), 1u);
  // '\r' and surrounding spaces are not part of the command; one line out, then the server closes.
  EXPECT_EQ(raw_exchange(path_, "  start \r\n"), "{\"ok\":true,\"command\":\"start\"}\n");
  EXPECT_EQ(server.requests(), 2u);
}

TEST_F(ControlSocket, SocketFileIsMode0660) {
  ControlServer server(path_, echo);
  struct stat st {};
  ASSERT_EQ(::lstat(path_.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 07777, 0660u);
}

TEST_F(ControlSocket, SecondServerOnALivePathThrowsAndTheFirstKeepsServing) {
  ControlServer first(path_, echo);
  const std::string msg = thrown([&] { ControlServer second(path_, echo); });
  EXPECT_THAT(msg, HasSubstr("another seamtrackd is listening on " + path_));
  const ControlReply r = control_request(path_, "status", 2.0);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.json, R"({"ok":true,"command":"status"})");
}

TEST_F(ControlSocket, StaleSocketFileIsReplaced) {
  // A daemon that died: bound, never unlinked, nobody listening.
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  const sockaddr_un a = address(path_);
  ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)), 0) << std::strerror(errno);
  ::close(fd);
  struct stat st {};
  ASSERT_EQ(::lstat(path_.c_str(), &st), 0);
  ASSERT_TRUE(S_ISSOCK(st.st_mode));

  ControlServer server(path_, echo);
  const ControlReply r = control_request(path_, "reset", 2.0);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.json, R"({"ok":true,"command":"reset"})");
}

TEST_F(ControlSocket, RegularFileAtThePathIsNotDeleted) {
  std::ofstream(path_) << "precious\n";
  const std::string msg = thrown([&] { ControlServer server(path_, echo); });
  EXPECT_THAT(msg, HasSubstr(path_));
  EXPECT_THAT(msg, HasSubstr("not a socket"));
  std::ifstream in(path_);
  std::string content;
  std::getline(in, content);
  EXPECT_EQ(content, "precious");
}

TEST_F(ControlSocket, MissingDirectoryThrowsNamingThePathAndTheReason) {
  const std::string path = dir_ + "/no-such-dir/seamtrackd.sock";
  const std::string msg = thrown([&] { ControlServer server(path, echo); });
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("No such file or directory"));
}

TEST_F(ControlSocket, OverlongRequestGetsAnErrorReply) {
  ControlServer server(path_, echo);
  // At most 256 bytes before the newline: the limit itself is fine.
  const std::string longest(kControlMaxRequestBytes, 'a');
  EXPECT_EQ(raw_exchange(path_, longest + "\n"), echo(longest) + "\n");
  // One more, with or without a newline: refused at once.
  const std::string too_long(kControlMaxRequestBytes + 1, 'a');
  for (const std::string& req : {too_long + "\n", too_long + too_long}) {
    const std::string reply = raw_exchange(path_, req);
    EXPECT_THAT(reply, HasSubstr(R"({"ok":false,"error":")"));
    EXPECT_THAT(reply, HasSubstr("longer than 256 bytes"));
    EXPECT_EQ(reply.back(), '\n');
  }
  // An empty line is refused too (the handler never sees it).
  EXPECT_THAT(raw_exchange(path_, " \r\n"), HasSubstr(R"({"ok":false,"error":"empty request)"));
  EXPECT_EQ(server.requests(), 4u);
}

TEST_F(ControlSocket, SilentClientDoesNotBlockTheNextOneForLong) {
  ControlServer server(path_, echo);
  const int silent = connect_raw(path_);
  ASSERT_GE(silent, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // the server is now waiting on it
  const auto t0 = Clock::now();
  const ControlReply r = control_request(path_, "status", 4.0);
  const double waited = std::chrono::duration<double>(Clock::now() - t0).count();
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.json, R"({"ok":true,"command":"status"})");
  EXPECT_LT(waited, 1.5);
  // The silent one was told why it was dropped.
  const std::string told = read_all(silent, 1.0);
  ::close(silent);
  EXPECT_THAT(told, HasSubstr(R"({"ok":false,"error":"no request within 1 s)"));
}

TEST_F(ControlSocket, ThrowingHandlerIsAnInternalErrorAndTheServerGoesOn) {
  ControlServer server(path_, [](const std::string& c) -> std::string {
    if (c == "start") throw std::runtime_error("boom \"quoted\"");
    return echo(c);
  });
  const ControlReply bad = control_request(path_, "start", 2.0);
  ASSERT_TRUE(bad.ok) << bad.error;
  EXPECT_EQ(bad.json, R"({"ok":false,"error":"internal error: boom \"quoted\""})");
  const ControlReply good = control_request(path_, "status", 2.0);
  ASSERT_TRUE(good.ok) << good.error;
  EXPECT_EQ(good.json, R"({"ok":true,"command":"status"})");
}

TEST_F(ControlSocket, ClientAgainstAMissingPathSaysItCannotConnect) {
  const std::string path = dir_ + "/nobody.sock";
  const auto t0 = Clock::now();
  const ControlReply r = control_request(path, "status", 2.0);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 1.0);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.json, "");
  EXPECT_EQ(r.error, "cannot connect to " + path + ": No such file or directory (is seamtrackd running?)");
}

TEST_F(ControlSocket, ClientTimesOutOnAServerThatNeverAnswers) {
  // Listening, never accepting: the connection is queued and no reply comes.
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  const sockaddr_un a = address(path_);
  ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)), 0);
  ASSERT_EQ(::listen(fd, 4), 0);
  const auto t0 = Clock::now();
  const ControlReply r = control_request(path_, "status", 0.3);
  const double waited = std::chrono::duration<double>(Clock::now() - t0).count();
  ::close(fd);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.error, "no reply from " + path_ + " within 0.3 s");
  EXPECT_GE(waited, 0.25);
  EXPECT_LT(waited, 1.5);
}

TEST_F(ControlSocket, DestructorUnlinksTheSocketFile) {
  {
    ControlServer server(path_, echo);
    struct stat st {};
    ASSERT_EQ(::lstat(path_.c_str(), &st), 0);
  }
  struct stat st {};
  const int rc = ::lstat(path_.c_str(), &st);
  const int err = errno;
  EXPECT_NE(rc, 0);
  EXPECT_EQ(err, ENOENT);
  // And the path is free for the next daemon.
  ControlServer again(path_, echo);
  EXPECT_TRUE(control_request(path_, "status", 2.0).ok);
}

TEST_F(ControlSocket, PathTooLongThrowsNamingTheLimit) {
  const std::string path = dir_ + "/" + std::string(120, 'x') + ".sock";
  const std::string msg = thrown([&] { ControlServer server(path, echo); });
  EXPECT_THAT(msg, HasSubstr(path));
  EXPECT_THAT(msg, HasSubstr("at most 107"));
  // The client says the same rather than connecting somewhere else.
  const ControlReply r = control_request(path, "status", 1.0);
  EXPECT_FALSE(r.ok);
  EXPECT_THAT(r.error, HasSubstr("at most 107"));
}

TEST_F(ControlSocket, JsonQuoteEscapesSpecialCharacters) {
  EXPECT_EQ(json_quote("a\"b\\c\nd\te\x01"), R"("a\"b\\c\nd\te\u0001")");
  EXPECT_EQ(json_quote(""), R"("")");
}
