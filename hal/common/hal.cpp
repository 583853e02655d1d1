#include "seamtrack/hal/camera.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/robot.hpp"
#include "seamtrack/hal/welder.hpp"

#include <cerrno>
#include <cmath>
#include <ctime>

namespace seamtrack::hal {

const char* to_string(CameraStatus s) {
  switch (s) {
    case CameraStatus::ok: return "ok";
    case CameraStatus::timeout: return "timeout";
    case CameraStatus::error: return "error";
    case CameraStatus::disconnected: return "disconnected";
    case CameraStatus::not_streaming: return "not streaming";
  }
  return "unknown";
}

const char* to_string(RobotLink s) {
  switch (s) {
    case RobotLink::connected: return "connected";
    case RobotLink::disconnected: return "disconnected";
    case RobotLink::error: return "error";
  }
  return "unknown";
}

const char* to_string(CommandStatus s) {
  switch (s) {
    case CommandStatus::ok: return "ok";
    case CommandStatus::rejected: return "rejected";
    case CommandStatus::link_down: return "link down";
  }
  return "unknown";
}

const char* to_string(ArcState s) {
  switch (s) {
    case ArcState::off: return "off";
    case ArcState::on: return "on";
    case ArcState::fault: return "fault";
  }
  return "unknown";
}

double WallClock::now_s() const noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

void WallClock::sleep_until(double t_s) noexcept {
  if (!std::isfinite(t_s) || t_s <= 0) return;
  timespec ts{};
  double whole = 0;
  const double frac = std::modf(t_s, &whole);
  ts.tv_sec = static_cast<time_t>(whole);
  ts.tv_nsec = static_cast<long>(frac * 1e9);
  if (ts.tv_nsec >= 1000000000L) {
    ts.tv_sec += 1;
    ts.tv_nsec -= 1000000000L;
  }
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace seamtrack::hal
