#include "seamtrack/runtime/rt_thread.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/sysinfo.h>
#include <unistd.h>

#include <fmt/format.h>

#include <mutex>
#include <system_error>

namespace seamtrack::runtime {
namespace {

std::string errno_text(int err) { return std::error_code(err, std::generic_category()).message(); }

std::string limit_text(int resource, bool bytes) {
  rlimit rl{};
  if (getrlimit(resource, &rl) != 0) return "unknown";
  if (rl.rlim_cur == RLIM_INFINITY) return "unlimited";
  if (bytes) return fmt::format("{} KiB", rl.rlim_cur / 1024);
  return fmt::format("{}", rl.rlim_cur);
}

// "0-3,6" for a CPU set.
std::string cpu_list(const cpu_set_t& set) {
  std::string out;
  int run_start = -1;
  for (int c = 0; c <= CPU_SETSIZE; ++c) {
    const bool in = c < CPU_SETSIZE && CPU_ISSET(static_cast<std::size_t>(c), &set);
    if (in && run_start < 0) run_start = c;
    if (!in && run_start >= 0) {
      if (!out.empty()) out += ',';
      out += run_start == c - 1 ? fmt::format("{}", run_start) : fmt::format("{}-{}", run_start, c - 1);
      run_start = -1;
    }
  }
  return out.empty() ? "none" : out;
}

// The CPUs the process may use (the main thread's mask: its tid is the pid).
std::string process_cpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(getpid(), sizeof set, &set) != 0) return "unknown";
  return cpu_list(set);
}

}  // namespace

std::string set_current_thread_name(std::string_view name) {
  char buf[16] = {};
  const std::size_t n = std::min<std::size_t>(name.size(), sizeof buf - 1);
  name.copy(buf, n);
  const int err = pthread_setname_np(pthread_self(), buf);
  if (err != 0) return fmt::format("thread name '{}' refused: {}", buf, errno_text(err));
  return {};
}

std::string current_thread_name() {
  char buf[16] = {};
  if (pthread_getname_np(pthread_self(), buf, sizeof buf) != 0) return {};
  return buf;
}

std::string set_current_thread_priority(int priority) {
  if (priority == 0) return {};
  const int lo = sched_get_priority_min(SCHED_FIFO);
  const int hi = sched_get_priority_max(SCHED_FIFO);
  if (priority < 0 || priority > 99 || priority < lo || priority > hi) {
    return fmt::format("priority {} out of range: 0 (SCHED_OTHER) or {}..{} (SCHED_FIFO)", priority, lo, hi);
  }
  sched_param sp{};
  sp.sched_priority = priority;
  const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  if (err == 0) return {};
  std::string hint;
  if (err == EPERM) {
    hint = fmt::format(" (run with CAP_SYS_NICE or LimitRTPRIO={}; RLIMIT_RTPRIO is {}", priority,
                       limit_text(RLIMIT_RTPRIO, false));
    if (geteuid() == 0) hint += "; as root this usually means the cgroup has no real-time budget (cpu.rt_runtime_us)";
    hint += ")";
  }
  return fmt::format("SCHED_FIFO priority {} refused: {}{}", priority, errno_text(err), hint);
}

std::string set_current_thread_cpu(int cpu) {
  if (cpu == -1) return {};
  const int configured = get_nprocs_conf();
  if (cpu < 0 || cpu >= CPU_SETSIZE || cpu >= configured) {
    return fmt::format("CPU {} does not exist (this machine has CPUs 0-{}; this process may use {})", cpu,
                       configured - 1, process_cpus());
  }
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(static_cast<std::size_t>(cpu), &set);
  const int err = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
  if (err == 0) return {};
  return fmt::format("CPU affinity to CPU {} refused: {} (this process may use CPUs {}; check the cpuset or "
                     "systemd's CPUAffinity=)",
                     cpu, errno_text(err), process_cpus());
}

std::string lock_process_memory() {
  static std::once_flag once;
  static std::string result;
  std::call_once(once, [] {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) return;
    const int err = errno;
    result = fmt::format(
        "mlockall(MCL_CURRENT|MCL_FUTURE) refused: {} (run with CAP_IPC_LOCK or LimitMEMLOCK=infinity; "
        "RLIMIT_MEMLOCK is {})",
        errno_text(err), limit_text(RLIMIT_MEMLOCK, true));
  });
  return result;
}

RtSetupResult setup_current_thread(std::string_view name, const config::ThreadConfig& thread,
                                   config::RealtimePolicy policy, bool lock_memory) {
  RtSetupResult r;
  auto add = [&](std::string problem) {
    if (problem.empty()) return;
    if (!r.message.empty()) r.message += "; ";
    r.message += fmt::format("thread {}: {}", name, problem);
    r.outcome = policy == config::RealtimePolicy::enforce ? RtSetupResult::Outcome::failed
                                                          : RtSetupResult::Outcome::degraded;
  };
  add(set_current_thread_name(name));
  if (lock_memory) add(lock_process_memory());
  add(set_current_thread_cpu(thread.cpu));
  add(set_current_thread_priority(thread.priority));
  if (!r.ok()) {
    r.message += policy == config::RealtimePolicy::enforce ? " (realtime.policy is enforce: stopping)"
                                                           : " (realtime.policy is warn: going on without it)";
  }
  return r;
}

RtSetupResult setup_current_thread(std::string_view name, const config::ThreadConfig& thread,
                                   const config::RealtimeConfig& realtime) {
  return setup_current_thread(name, thread, realtime.policy, realtime.lock_memory);
}

}  // namespace seamtrack::runtime
