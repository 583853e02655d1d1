#pragma once
// Logging: spdlog to journald under systemd (JOURNAL_STREAM names our stderr), else to
// stderr. Ordinary threads log through an asynchronous spdlog logger that never blocks
// (a full queue drops the oldest message). Real-time threads never call spdlog at all:
// each owns an RtLogChannel, a fixed-capacity lock-free SPSC ring of fixed-size records
// formatted without allocation; the LogPump thread drains the channels into spdlog.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/runtime/spsc_queue.hpp"

#include <spdlog/spdlog.h>

#include <fmt/format.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

namespace seamtrack::logging {

enum class Target { journald, stderr_sink };

struct Settings {
  spdlog::level::level_enum level = spdlog::level::info;
  double rate_limit_s = 1.0;        // repeated messages from one site: at most one per period
  std::size_t queue_size = 8192;    // async logger queue (messages)
  std::string file;                 // optional extra log file ("" = none)
};

/// The logging section of a cell config as logger settings.
Settings settings_from(const config::LoggingConfig& c);

/// journald when JOURNAL_STREAM is set and names the device:inode of our stderr (systemd's
/// documented test), else stderr. `journal_stream` and the stderr identity are parameters so
/// the decision is testable; detect_target() reads the real ones.
Target choose_target(const char* journal_stream, std::uint64_t stderr_dev, std::uint64_t stderr_ino);
Target detect_target();

/// "trace" | "debug" | "info" | "warn" | "error" | "critical" | "off".
std::optional<spdlog::level::level_enum> parse_level(std::string_view name);

/// Installs the default logger for this program. Call once, at start-up, before any thread
/// that logs is started. Throws std::runtime_error if a log file cannot be opened.
void init(const std::string& program, const Settings& settings);
/// Flushes and stops the async logger (call before exit).
void shutdown();

/// Lets one message through per period and counts the ones it held back. Time is passed
/// in (no clock inside), so it works with the lockstep clock too.
class RateLimiter {
 public:
  explicit RateLimiter(double period_s) : period_s_(period_s) {}
  /// True if a message may be emitted now; `suppressed` is then set to the number of
  /// messages held back since the last one that went through.
  bool allow(double now_s, std::uint64_t& suppressed);

 private:
  double period_s_;
  double last_s_ = 0;
  bool any_ = false;
  std::uint64_t held_ = 0;
};

/// One fixed-size log record from a real-time thread.
struct RtRecord {
  static constexpr std::size_t kTextSize = 160;
  spdlog::level::level_enum level = spdlog::level::info;
  double t_s = 0;             // the thread's clock (wall or lockstep)
  std::uint32_t length = 0;   // bytes used in text
  char text[kTextSize] = {};  // truncated if longer
};

/// Single-producer (the real-time thread), single-consumer (the LogPump) log channel.
/// Allocates its ring at construction; log() never allocates, locks or blocks.
class RtLogChannel {
 public:
  RtLogChannel(std::string name, std::size_t capacity) : name_(std::move(name)), q_(capacity) {}

  const std::string& name() const { return name_; }

  template <typename... Args>
  bool log(spdlog::level::level_enum level, double t_s, fmt::format_string<Args...> f, Args&&... args) {
    RtRecord r;
    r.level = level;
    r.t_s = t_s;
    const auto res = fmt::format_to_n(r.text, RtRecord::kTextSize, f, std::forward<Args>(args)...);
    r.length = static_cast<std::uint32_t>(std::min<std::size_t>(res.size, RtRecord::kTextSize));
    if (!q_.try_push(r)) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    return true;
  }

  /// Consumer side: moves every waiting record into `sink`. Returns how many.
  std::size_t drain(spdlog::logger& sink);
  std::uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  std::string name_;
  runtime::SpscQueue<RtRecord> q_;
  std::atomic<std::uint64_t> dropped_{0};
  std::uint64_t reported_drops_ = 0;  // consumer-only
};

/// Drains registered channels into the default logger every `period`. Register every
/// channel before start(); stop() drains once more and joins.
class LogPump {
 public:
  explicit LogPump(std::chrono::milliseconds period = std::chrono::milliseconds(10)) : period_(period) {}
  ~LogPump() { stop(); }
  LogPump(const LogPump&) = delete;
  LogPump& operator=(const LogPump&) = delete;

  void add(RtLogChannel& ch) { channels_.push_back(&ch); }
  void start();
  void stop();
  std::size_t drain_all();

 private:
  std::chrono::milliseconds period_;
  std::vector<RtLogChannel*> channels_;
  std::atomic<bool> run_{false};
  std::thread th_;
};

}  // namespace seamtrack::logging
