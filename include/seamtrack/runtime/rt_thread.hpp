#pragma once
// Real-time set-up of the calling thread (real-time rule 4): name, SCHED_FIFO priority,
// CPU affinity and, once per process, mlockall. Each pipeline thread calls
// setup_current_thread() first thing, from its own `realtime.<stage>` config; nothing is
// set from outside the thread.
//
//   const auto r = runtime::setup_current_thread("st-motion", cfg.realtime.motion, cfg.realtime);
//   if (!r.ok()) {
//     if (r.fatal()) { spdlog::error("{}", r.message); return fail(); }   // policy: enforce
//     spdlog::warn("{}", r.message);                                     // policy: warn
//   }
//
// Start-up code: may allocate (the messages), never throws.
#include "seamtrack/config/cell_config.hpp"

#include <string>
#include <string_view>

namespace seamtrack::runtime {

struct RtSetupResult {
  enum class Outcome {
    ok,        // everything asked for was applied (or nothing was asked for)
    degraded,  // something was refused; policy warn: log `message` and go on
    failed,    // something was refused; policy enforce: log `message` and stop
  };
  Outcome outcome = Outcome::ok;
  /// Empty when ok; otherwise every refusal, "; "-separated, each naming the thread, what
  /// was asked, the system's answer and what to do, e.g.
  /// "thread st-motion: SCHED_FIFO priority 80 refused: Operation not permitted
  ///  (RLIMIT_RTPRIO is 0; run with CAP_SYS_NICE or LimitRTPRIO=80)".
  std::string message;

  bool ok() const { return outcome == Outcome::ok; }
  bool fatal() const { return outcome == Outcome::failed; }
};

/// Names the calling thread (pthread_setname_np; cut to 15 bytes), then applies the
/// priority (0 = leave SCHED_OTHER alone, 1..99 = SCHED_FIFO), the CPU (-1 = leave the
/// affinity alone) and, if `lock_memory`, mlockall(MCL_CURRENT | MCL_FUTURE) once per
/// process. Everything is attempted even after a refusal, so one call reports all problems.
RtSetupResult setup_current_thread(std::string_view name, const config::ThreadConfig& thread,
                                   config::RealtimePolicy policy, bool lock_memory);
/// Same, with policy and lock_memory from the realtime section.
RtSetupResult setup_current_thread(std::string_view name, const config::ThreadConfig& thread,
                                   const config::RealtimeConfig& realtime);

// The individual steps. Each returns "" on success, else a message without the thread name.

/// pthread_setname_np on the calling thread; names longer than 15 bytes are cut.
std::string set_current_thread_name(std::string_view name);
/// The calling thread's name ("" if unknown).
std::string current_thread_name();
/// 0: no-op. 1..99: SCHED_FIFO at that priority. Else: "priority N out of range 0..99".
std::string set_current_thread_priority(int priority);
/// -1: no-op. Else pins the calling thread to that one CPU, if it is online and allowed.
std::string set_current_thread_cpu(int cpu);
/// mlockall(MCL_CURRENT | MCL_FUTURE), attempted once per process; later calls return the
/// first call's result.
std::string lock_process_memory();

}  // namespace seamtrack::runtime
