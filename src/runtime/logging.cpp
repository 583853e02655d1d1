#include "seamtrack/runtime/logging.hpp"

#include <spdlog/async.h>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#ifdef SEAMTRACK_HAVE_SYSTEMD
#include <spdlog/sinks/systemd_sink.h>
#endif

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace seamtrack::logging {

Target choose_target(const char* journal_stream, std::uint64_t dev, std::uint64_t ino) {
  if (journal_stream == nullptr || *journal_stream == '\0') return Target::stderr_sink;
  unsigned long long jdev = 0, jino = 0;
  if (std::sscanf(journal_stream, "%llu:%llu", &jdev, &jino) != 2) return Target::stderr_sink;
  return (jdev == dev && jino == ino) ? Target::journald : Target::stderr_sink;
}

Target detect_target() {
  struct stat st {};
  if (fstat(STDERR_FILENO, &st) != 0) return Target::stderr_sink;
  return choose_target(std::getenv("JOURNAL_STREAM"), static_cast<std::uint64_t>(st.st_dev),
                       static_cast<std::uint64_t>(st.st_ino));
}

Settings settings_from(const config::LoggingConfig& c) {
  Settings s;
  // config::to_string(LogLevel) spells spdlog's level names.
  s.level = parse_level(config::to_string(c.level)).value_or(spdlog::level::info);
  s.rate_limit_s = c.rate_limit_s;
  s.queue_size = static_cast<std::size_t>(c.queue_size);
  s.file = c.file.value_or("");
  return s;
}

std::optional<spdlog::level::level_enum> parse_level(std::string_view n) {
  if (n == "trace") return spdlog::level::trace;
  if (n == "debug") return spdlog::level::debug;
  if (n == "info") return spdlog::level::info;
  if (n == "warn") return spdlog::level::warn;
  if (n == "error") return spdlog::level::err;
  if (n == "critical") return spdlog::level::critical;
  if (n == "off") return spdlog::level::off;
  return std::nullopt;
}

void init(const std::string& program, const Settings& s) {
  std::vector<spdlog::sink_ptr> sinks;
  const Target target = detect_target();
#ifdef SEAMTRACK_HAVE_SYSTEMD
  if (target == Target::journald) {
    sinks.push_back(std::make_shared<spdlog::sinks::systemd_sink_mt>(program));
  }
#endif
  if (sinks.empty()) {
    auto err = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
    err->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ [%n] %v");
    sinks.push_back(err);
  }
  if (!s.file.empty()) {
    try {
      sinks.push_back(std::make_shared<spdlog::sinks::basic_file_sink_mt>(s.file));
    } catch (const spdlog::spdlog_ex& e) {
      throw std::runtime_error("logging.file: cannot open '" + s.file + "': " + e.what());
    }
  }
  spdlog::drop_all();
  spdlog::init_thread_pool(std::max<std::size_t>(s.queue_size, 16), 1);
  auto logger = std::make_shared<spdlog::async_logger>(program, sinks.begin(), sinks.end(),
                                                       spdlog::thread_pool(),
                                                       spdlog::async_overflow_policy::overrun_oldest);
  logger->set_level(s.level);
  logger->flush_on(spdlog::level::warn);
  spdlog::set_default_logger(logger);
}

void shutdown() {
  if (auto l = spdlog::default_logger()) l->flush();
  spdlog::shutdown();
}

bool RateLimiter::allow(double now, std::uint64_t& suppressed) {
  if (!any_ || now - last_s_ >= period_s_) {
    suppressed = held_;
    held_ = 0;
    last_s_ = now;
    any_ = true;
    return true;
  }
  ++held_;
  return false;
}

std::size_t RtLogChannel::drain(spdlog::logger& sink) {
  std::size_t n = 0;
  RtRecord r;
  while (q_.try_pop(r)) {
    sink.log(r.level, "[{}] t={:.6f} {}", name_, r.t_s, std::string_view(r.text, r.length));
    ++n;
  }
  const std::uint64_t d = dropped();
  if (d != reported_drops_) {
    sink.warn("[{}] {} real-time log records dropped (channel full)", name_, d - reported_drops_);
    reported_drops_ = d;
  }
  return n;
}

std::size_t LogPump::drain_all() {
  auto logger = spdlog::default_logger();
  std::size_t n = 0;
  if (!logger) return 0;
  for (RtLogChannel* c : channels_) n += c->drain(*logger);
  return n;
}

void LogPump::start() {
  if (run_.exchange(true)) return;
  th_ = std::thread([this] {
    while (run_.load(std::memory_order_acquire)) {
      drain_all();
      std::this_thread::sleep_for(period_);
    }
  });
}

void LogPump::stop() {
  if (!run_.exchange(false)) return;
  if (th_.joinable()) th_.join();
  drain_all();
}

}  // namespace seamtrack::logging
