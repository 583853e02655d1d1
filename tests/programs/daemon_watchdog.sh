#!/usr/bin/env bash
# seamtrackd under a stand-in for systemd (notify_listener.py on NOTIFY_SOCKET, WatchdogSec
# 0.2 s): READY=1 after start-up, STATUS= lines, WATCHDOG=1 every 0.1 s while the supervisor
# beats; when the supervisor thread wedges (a scripted thread_stall at 17 s) the main thread
# stops the arc and the robot itself (a critical log line) and stops feeding the watchdog
# within the heartbeat timeout (0.5 s); SIGTERM still ends it within 3 s, with STOPPING=1.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
if ! ldd "$bin/seamtrackd" 2>/dev/null | grep -q libsystemd; then
  echo "seamtrackd is built without libsystemd (no sd_notify): nothing to check"
  echo "ok"
  exit 0
fi
. "$src/tests/programs/daemon_lib.bash"
log="$work/daemon.log"
notes="$work/notify.txt"
# show: what the listener got (STATUS lines counted, not shown) and the log (flight lines counted).
show() {
  grep -v " STATUS=" "$notes" | sed 's/^/  notify: /' >&2
  echo "  notify: ... and $(grep -c " STATUS=" "$notes") STATUS= lines, the last: $(grep " STATUS=" "$notes" | tail -1)" >&2
  grep -vE "\] flight [0-9]" "$log" | sed 's/^/  log: /' >&2
  echo "  log: ... and $(grep -cE "\] flight [0-9]" "$log") flight recorder lines" >&2
}

# The short straight V-groove of daemon.sh, a job of one weld (moved, searched, TRACKING with
# the arc on from ~13 s); the supervisor thread stops for good at 17 s.
with_fault "{at_s: 17, type: thread_stall, thread: supervisor}" > "$work/wedge.yaml"

nsock="$work/notify.sock"
timeout 50 /usr/bin/python3 "$src/tests/programs/notify_listener.py" "$nsock" "$notes" 40 & lpid=$!
for _ in $(seq 200); do [ -e "$nsock.ready" ] && break; sleep 0.025; done
[ -e "$nsock.ready" ] || { fail "the notify listener did not start"; finish; }

env -u WATCHDOG_PID NOTIFY_SOCKET="$nsock" WATCHDOG_USEC=200000 \
  timeout -k 5 50 "$bin/seamtrackd" --config "$cell" --scenario "$work/wedge.yaml" --start --log-level info \
  >"$work/daemon.stdout" 2>"$log" &
tpid=$!
for _ in $(seq 200); do
  pid=$(tr -d ' ' < "/proc/$tpid/task/$tpid/children" 2>/dev/null)
  [ -n "$pid" ] && break
  sleep 0.01
done
[ -n "$pid" ] || { fail "no seamtrackd under timeout"; finish; }

# The supervisor wedges at 17 s of the job; the main thread notices after 0.5 s.
wedged="the supervisor has not run for over 500 ms: arc off and robot stopped from the main thread"
for _ in $(seq 440); do  # at most 22 s
  grep -qF "$wedged" "$log" && break
  kill -0 "$pid" 2>/dev/null || break
  sleep 0.05
done
sleep 0.2  # the rest of the report (the logger is asynchronous)
if ! grep -qF "$wedged" "$log"; then
  fail "no line about the wedged supervisor within 22 s"; show
else
  # The first fault must be the wedged supervisor (not, say, a camera timeout before 17 s).
  first=$(grep -m1 -E "\] FAULT " "$log")
  case "$first" in
    *"FAULT other: heartbeat_missed (the supervisor thread) [stopped from outside the supervisor] at "*) ;;
    *) fail "the first fault is not the wedged supervisor's heartbeat: ${first:-no FAULT line}"
       grep -vE "\] flight [0-9]" "$log" | sed 's/^/  log: /' >&2 ;;
  esac
  expect_line "$log" "critical \[seamtrackd\] $wedged; the systemd watchdog is no longer fed" "the wedged supervisor, at level critical"
  expect_line "$log" "FAULT other: heartbeat_missed .* at 17\.[0-9]+ s: arc off [0-9.]+ ms after detection \(it was on\)" "the arc was on when the supervisor wedged"
fi
expect_line "$log" "systemd watchdog every 0\.200 s" "watchdog interval logged"
# Let the (absent) pings show for a while, then SIGTERM: bounded even with the supervisor wedged.
sleep 0.6
if kill -0 "$pid" 2>/dev/null; then
  t0=$(date +%s%N)
  kill -TERM "$pid"
  for _ in $(seq 60); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
  elapsed_ms=$(( ($(date +%s%N) - t0) / 1000000 ))
  if kill -0 "$pid" 2>/dev/null; then
    fail "SIGTERM with the supervisor wedged: still running after $elapsed_ms ms"; show
  else
    wait "$tpid"; rc=$?; tpid=
    [ "$rc" -eq 0 ] || { fail "SIGTERM with the supervisor wedged: exit $rc, expected 0"; show; }
    [ "$elapsed_ms" -le 3000 ] || fail "SIGTERM with the supervisor wedged: $elapsed_ms ms, expected within 3 s"
    echo "SIGTERM with the supervisor wedged: exit $rc after $elapsed_ms ms"
  fi
else
  wait "$tpid"; rc=$?; tpid=
  fail "the daemon ended by itself (exit $rc) before SIGTERM"; show
fi
pid=
# The listener ends 0.3 s after STOPPING=1 (or at its own limit).
for _ in $(seq 60); do kill -0 "$lpid" 2>/dev/null || break; sleep 0.05; done
kill "$lpid" 2>/dev/null; wait "$lpid" 2>/dev/null; lpid=

/usr/bin/python3 - "$notes" <<'PY' || { fail "sd_notify messages"; show; }
# Times are measured on the job's clock (the scenario's at_s), found from the STATUS lines,
# which carry the job time ("STATUS=SEARCHING (weld 1/1 wedge: search): 3.2 s, ..."): READY=1 comes some 0.15 s after
# the job's clock started, more on a loaded machine.
import re, statistics, sys
msgs = []
for line in open(sys.argv[1]):
    t, _, m = line.rstrip("\n").partition(" ")
    msgs.append((float(t), m))
problems = []
ready = [t for t, m in msgs if m == "READY=1"]
assert ready, "no READY=1"
r = ready[0]
status = [(t, m) for t, m in msgs if m.startswith("STATUS=")]
stamped = [(t, float(x.group(1))) for t, m in status
           if (x := re.match(r"STATUS=[A-Z_]+(?: \([^)]*\))?: ([0-9.]+) s,", m))]
early = [t - jt for t, jt in stamped if jt < 16.5]
assert len(early) >= 4, f"only {len(early)} STATUS lines with a job time before 16.5 s"
zero = statistics.median(early)  # the job's clock 0 on the listener's clock, within 0.05 s
job = lambda t: t - zero
pings = [job(t) for t, m in msgs if m == "WATCHDOG=1"]
if not any(m.startswith("STATUS=TRACKING") for t, m in status):
    problems.append("no STATUS=TRACKING line")
stopping = [t for t, m in msgs if m == "STOPPING=1"]
if not stopping:
    problems.append("no STOPPING=1")
elif stopping[0] < r:
    problems.append("STOPPING=1 before READY=1")
before = [job(r)] + [p for p in pings if job(r) <= p <= 16.9]
if len(before) < 61:
    problems.append(f"{len(before) - 1} WATCHDOG=1 between READY=1 and 16.9 s (expected at least 60)")
gaps = [b - a for a, b in zip(before, before[1:])]
if gaps and max(gaps) > 0.3:
    i = gaps.index(max(gaps))
    problems.append(f"a gap of {max(gaps):.3f} s between WATCHDOG=1 at {before[i]:.3f} and {before[i + 1]:.3f} s")
if not [p for p in pings if p > 16.7]:
    problems.append("the pings stopped before the supervisor wedged at 17 s (none after 16.7 s)")
late = [p for p in pings if p > 18.0]
if late:
    problems.append(f"{len(late)} WATCHDOG=1 after 18.0 s (the supervisor wedged at 17 s, heartbeat timeout 0.5 s): "
                    f"first at {late[0]:.3f} s, last at {late[-1]:.3f} s")
last = max([p for p in pings if p <= 18.0], default=float("nan"))
print(f"job clock: READY=1 at {job(r):.3f} s; {len(pings)} WATCHDOG=1, max gap {max(gaps) if gaps else float('nan'):.3f} s "
      f"up to 16.9 s, the last at {last:.3f} s ({last - job(r):.3f} s after READY=1); {len(status)} STATUS lines; "
      f"STOPPING=1 at {job(stopping[0]) if stopping else float('nan'):.3f} s")
for p in problems:
    print("  " + p, file=sys.stderr)
sys.exit(1 if problems else 0)
PY
finish
