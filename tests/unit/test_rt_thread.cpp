#include "seamtrack/runtime/rt_thread.hpp"

#include <gtest/gtest.h>

#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <thread>

using namespace seamtrack::runtime;
using seamtrack::config::RealtimePolicy;
using seamtrack::config::ThreadConfig;

namespace {

// Runs f on a fresh thread (so the test runner's own thread keeps its scheduling).
template <typename F>
void on_thread(F&& f) {
  std::thread t(std::forward<F>(f));
  t.join();
}

}  // namespace

TEST(RtThread, PriorityZeroAndAnyCpuAreANoOpSuccess) {
  on_thread([] {
    int policy_before = -1;
    sched_param sp{};
    pthread_getschedparam(pthread_self(), &policy_before, &sp);
    const auto r = setup_current_thread("st-test", ThreadConfig{0, -1}, RealtimePolicy::enforce, false);
    EXPECT_TRUE(r.ok()) << r.message;
    EXPECT_FALSE(r.fatal());
    EXPECT_EQ(r.message, "");
    int policy_after = -1;
    pthread_getschedparam(pthread_self(), &policy_after, &sp);
    EXPECT_EQ(policy_after, policy_before);
    EXPECT_EQ(current_thread_name(), "st-test");
  });
}

TEST(RtThread, ThreadNamesAreCutTo15Bytes) {
  on_thread([] {
    EXPECT_EQ(set_current_thread_name("seamtrack-extraction-0"), "");
    EXPECT_EQ(current_thread_name(), "seamtrack-extra");
  });
}

TEST(RtThread, ImpossibleCpuGivesAClearError) {
  on_thread([] {
    const auto r = setup_current_thread("st-cap", ThreadConfig{0, 4095}, RealtimePolicy::warn, false);
    EXPECT_FALSE(r.ok());
    EXPECT_FALSE(r.fatal());
    EXPECT_EQ(r.outcome, RtSetupResult::Outcome::degraded);
    EXPECT_NE(r.message.find("thread st-cap: CPU 4095 does not exist (this machine has CPUs 0-"), std::string::npos)
        << r.message;
    EXPECT_NE(r.message.find("realtime.policy is warn"), std::string::npos) << r.message;
    const auto e = setup_current_thread("st-cap", ThreadConfig{0, -7}, RealtimePolicy::enforce, false);
    EXPECT_TRUE(e.fatal());
    EXPECT_NE(e.message.find("CPU -7 does not exist"), std::string::npos) << e.message;
    EXPECT_NE(e.message.find("realtime.policy is enforce: stopping"), std::string::npos) << e.message;
  });
}

TEST(RtThread, PinsToAnAllowedCpu) {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  ASSERT_EQ(sched_getaffinity(0, sizeof allowed, &allowed), 0);
  int cpu = -1;
  for (int c = CPU_SETSIZE - 1; c >= 0; --c) {
    if (CPU_ISSET(static_cast<std::size_t>(c), &allowed)) cpu = c;
  }
  ASSERT_GE(cpu, 0);
  on_thread([cpu] {
    EXPECT_EQ(set_current_thread_cpu(cpu), "");
    cpu_set_t now;
    CPU_ZERO(&now);
    ASSERT_EQ(pthread_getaffinity_np(pthread_self(), sizeof now, &now), 0);
    EXPECT_EQ(CPU_COUNT(&now), 1);
    EXPECT_TRUE(CPU_ISSET(static_cast<std::size_t>(cpu), &now));
    EXPECT_EQ(sched_getcpu(), cpu);
  });
}

TEST(RtThread, OutOfRangePriorityIsRefusedBeforeAskingTheSystem) {
  on_thread([] {
    const std::string m = set_current_thread_priority(120);
    EXPECT_EQ(m.rfind("priority 120 out of range: 0 (SCHED_OTHER) or 1..99 (SCHED_FIFO)", 0), 0u) << m;
    EXPECT_NE(set_current_thread_priority(-3), "");
  });
}

// Root in a sandbox may or may not get SCHED_FIFO (a cgroup without a real-time budget
// refuses even root). Either it is applied, or the message has the documented shape.
TEST(RtThread, SchedFifoIsAppliedOrRefusedWithAClearMessage) {
  on_thread([] {
    const auto r = setup_current_thread("st-motion", ThreadConfig{80, -1}, RealtimePolicy::warn, false);
    int policy = -1;
    sched_param sp{};
    ASSERT_EQ(pthread_getschedparam(pthread_self(), &policy, &sp), 0);
    if (r.ok()) {
      EXPECT_EQ(policy, SCHED_FIFO);
      EXPECT_EQ(sp.sched_priority, 80);
      RecordProperty("sched_fifo", "applied");
    } else {
      EXPECT_EQ(r.outcome, RtSetupResult::Outcome::degraded);
      EXPECT_EQ(r.message.rfind("thread st-motion: SCHED_FIFO priority 80 refused: ", 0), 0u) << r.message;
      if (r.message.find("Operation not permitted") != std::string::npos) {
        EXPECT_NE(r.message.find("(run with CAP_SYS_NICE or LimitRTPRIO=80; RLIMIT_RTPRIO is "), std::string::npos)
            << r.message;
      }
      EXPECT_NE(policy, SCHED_FIFO);
      RecordProperty("sched_fifo", r.message);
    }
  });
}

namespace {

// Runs f() in a forked child and returns the string it produced.
template <typename F>
std::string in_child(F&& f) {
  int fds[2];
  if (pipe(fds) != 0) return "pipe failed";
  const pid_t pid = fork();
  if (pid < 0) return "fork failed";
  if (pid == 0) {
    close(fds[0]);
    const std::string out = f();
    const ssize_t w = write(fds[1], out.data(), out.size());
    _exit(w == static_cast<ssize_t>(out.size()) ? 0 : 1);
  }
  close(fds[1]);
  std::string got;
  char buf[512];
  ssize_t n = 0;
  while ((n = read(fds[0], buf, sizeof buf)) > 0) got.append(buf, static_cast<std::size_t>(n));
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return "child failed: " + got;
  return got;
}

}  // namespace

// The refusal path for real: a child without CAP_SYS_NICE (root drops to nobody) and with
// RLIMIT_RTPRIO 0 must be refused, with the documented message.
TEST(RtThread, SchedFifoRefusalMessageWithoutPrivileges) {
#if defined(__SANITIZE_THREAD__) || defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "fork under a sanitizer";
#else
  const std::string msg = in_child([] {
    rlimit rl{0, 0};
    setrlimit(RLIMIT_RTPRIO, &rl);
    if (geteuid() == 0) {
      if (setgid(65534) != 0 || setuid(65534) != 0) return std::string("could not drop root");
    }
    return set_current_thread_priority(80);
  });
  if (msg == "could not drop root") GTEST_SKIP() << msg;
  EXPECT_EQ(msg,
            "SCHED_FIFO priority 80 refused: Operation not permitted (run with CAP_SYS_NICE or LimitRTPRIO=80; "
            "RLIMIT_RTPRIO is 0)");
#endif
}

// mlockall changes the whole process, so it runs in a child. Under ThreadSanitizer (whose
// shadow memory makes MCL_FUTURE pointless) the test is skipped.
TEST(RtThread, LockMemoryOncePerProcessInAChild) {
#if defined(__SANITIZE_THREAD__) || defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "mlockall under a sanitizer";
#else
  const std::string got = in_child([] {
    const std::string first = lock_process_memory();
    const std::string second = lock_process_memory();
    return (first == second ? "same|" : "different|") + first;
  });
  ASSERT_EQ(got.rfind("same|", 0), 0u) << got;
  const std::string msg = got.substr(5);
  if (!msg.empty()) {
    EXPECT_EQ(msg.rfind("mlockall(MCL_CURRENT|MCL_FUTURE) refused: ", 0), 0u) << msg;
    EXPECT_NE(msg.find("CAP_IPC_LOCK or LimitMEMLOCK=infinity"), std::string::npos) << msg;
  }
  RecordProperty("mlockall", msg.empty() ? "applied" : msg);
#endif
}

TEST(RtThread, LockMemoryRefusalMessageWithoutPrivileges) {
#if defined(__SANITIZE_THREAD__) || defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "fork under a sanitizer";
#else
  const std::string msg = in_child([] {
    rlimit rl{4096, 4096};
    setrlimit(RLIMIT_MEMLOCK, &rl);
    if (geteuid() == 0) {
      if (setgid(65534) != 0 || setuid(65534) != 0) return std::string("could not drop root");
    }
    return lock_process_memory();
  });
  if (msg == "could not drop root") GTEST_SKIP() << msg;
  EXPECT_EQ(msg,
            "mlockall(MCL_CURRENT|MCL_FUTURE) refused: Cannot allocate memory (run with CAP_IPC_LOCK or "
            "LimitMEMLOCK=infinity; RLIMIT_MEMLOCK is 4 KiB)");
#endif
}
