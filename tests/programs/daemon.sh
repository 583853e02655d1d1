#!/usr/bin/env bash
# seamtrackd runs the tracking pipeline on the simulated cell in real time (the wall clock):
# a short seam to its end with --start --once (exit 0, the arc switched on while tracking and
# off at the end), SIGTERM while welding (exit 0 within 3 s, arc off, the control socket
# removed), a scenario whose joint is not the cell's and a scenario that does not load (exit 1).
# Faults, ctl reset and SIGHUP: daemon_faults.sh; sd_notify and the watchdog: daemon_watchdog.sh.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
# Our own copy of the cell, its control socket in $work (the tests run in parallel).
cell="$work/cell.yaml"
sock="$work/ctl.sock"
# safety.camera_timeout_ms is raised from 100 to 500 ms in the copy: on a loaded machine
# (parallel tests, a sanitizer build, a compile next to them) the capture thread, which runs
# at normal priority here, was seen starved for over 100 ms, latching a camera_timeout that
# is not what these tests are about; a stalled camera is still caught (0.5 s after it stops).
sed -e "s|^  socket_path: .*|  socket_path: $sock|" -e "s|^  camera_timeout_ms: .*|  camera_timeout_ms: 500|" \
  "$src/config/sim-cell.yaml" > "$cell"
grep -q "^  camera_timeout_ms: 500\$" "$cell" || fail "the config copy has no safety.camera_timeout_ms 500"
grep -q "^  socket_path: $sock\$" "$cell" || fail "the config copy has no control.socket_path in \$work"

# spawn LOG ARGS...: seamtrackd ARGS in the background (bounded by timeout), stderr to LOG;
# $tpid is the timeout process (wait on it: the daemon's exit code), $pid the daemon itself
# (signal that one).
spawn() {
  local log=$1; shift
  timeout -k 5 60 "$bin/seamtrackd" "$@" >"$log.stdout" 2>"$log" &
  tpid=$! pid=
  for _ in $(seq 200); do
    pid=$(tr -d ' ' < "/proc/$tpid/task/$tpid/children" 2>/dev/null)
    [ -n "$pid" ] && break
    sleep 0.01
  done
  [ -n "$pid" ] || fail "spawn: no seamtrackd under timeout ($tpid)"
}
# stop_all: at the end (or on a failure), nothing is left running.
stop_all() {
  [ -n "${pid:-}" ] && kill -KILL "$pid" 2>/dev/null
  [ -n "${tpid:-}" ] && { kill -KILL "$tpid" 2>/dev/null; wait "$tpid" 2>/dev/null; }
  pid= tpid=
}
trap 'stop_all; rm -rf "$out" "$err" "$work"' EXIT
# wait_status PY_EXPR MAX_S: polls `ctl status` every 0.2 s until the Python expression on the
# reply j is true (0) or MAX_S pass or the daemon exits (1). The last reply is in $status.
wait_status() {
  local expr=$1 max_ms=$(( $2 * 1000 )) t0
  t0=$(date +%s%N)
  while :; do
    status=$(timeout 5 "$bin/seamtrack" ctl --config "$cell" --timeout-s 2 status 2>/dev/null)
    if [ -n "$status" ] && /usr/bin/python3 -c '
import json, sys
j = json.loads(sys.argv[1])
sys.exit(0 if eval(sys.argv[2]) else 1)' "$status" "$expr" 2>/dev/null; then
      return 0
    fi
    [ $(( ($(date +%s%N) - t0) / 1000000 )) -ge "$max_ms" ] && return 1
    kill -0 "$pid" 2>/dev/null || return 1
    sleep 0.2
  done
}
# show_log LOG: the daemon's log on stderr, the flight recorder's lines counted, not shown.
show_log() {
  grep -vE "\] flight [0-9]" "$1" | sed 's/^/  log: /' >&2
  grep -qE "\] flight [0-9]" "$1" && echo "  log: ... and $(grep -cE "\] flight [0-9]" "$1") flight recorder lines" >&2
  return 0
}

# 110 mm of straight V-groove on the cell's 10 mm plate: the torch starts 50 mm behind the
# first stripe it sees (APPROACH, some 6 s), then tracks the rest (TRACKING, FINISHED ~13 s).
cat > "$work/short.yaml" <<'YAML'
seed: 4
duration_s: 60
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 0.5
  thickness_mm: 10
  seam:
    points_mm: [[400, -120, 200], [400, -10, 200]]
imaging:
  spatter: 0.1
  arc_glare: 0.1
  pixel_noise: 2
robot:
  start_offset_mm: [0, 1, 0]
faults: []
YAML

# (a) The seam to its end: --start --once exits 0 when the job has finished.
expect_exit 0 "seam to its end" "$bin/seamtrackd" --config "$cell" --scenario "$work/short.yaml" --start --once \
  --log-level info
expect_line "$err" "job started: tracking a v_groove joint" "started"
expect_line "$err" "state IDLE -> APPROACH" "approach"
expect_line "$err" "state APPROACH -> TRACKING" "tracking"
expect_line "$err" "arc on \(the supervisor switched it on\)" "arc on while tracking"
expect_line "$err" "the seam is finished: arc off" "arc off at the end"
expect_line "$err" "FINISHED after [0-9.]+ s: [0-9]+ frames \([0-9]+ valid\)" "finished with counts"
expect_line "$err" "seamtrackd exits \(clean\)" "clean exit logged"
grep -Eq "FAULT|critical" "$err" && { fail "seam to its end: a fault or a critical line"; show_log "$err"; }
[ -e "$sock" ] && fail "seam to its end: the control socket $sock is left behind"

# (b) SIGTERM while welding: wait (ctl status) for TRACKING with the arc on, then SIGTERM:
# exit 0 within 3 s, the arc switched off by the stop, the socket removed.
spawn "$work/term.log" --config "$cell" --scenario "$work/short.yaml" --start --log-level info
if wait_status 'j["state"] == "TRACKING" and j["arc"] == "on" and j["job_running"] is True' 15; then
  t0=$(date +%s%N)
  kill -TERM "$pid"
  for _ in $(seq 60); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
  elapsed_ms=$(( ($(date +%s%N) - t0) / 1000000 ))
  if kill -0 "$pid" 2>/dev/null; then
    fail "SIGTERM: still running $elapsed_ms ms after it"; show_log "$work/term.log"
  else
    wait "$tpid"; rc=$?
    [ "$rc" -eq 0 ] || { fail "SIGTERM: exit $rc, expected 0"; show_log "$work/term.log"; }
    [ "$elapsed_ms" -le 3000 ] || fail "SIGTERM: exited after $elapsed_ms ms, expected within 3 s"
    echo "SIGTERM while tracking: exit $rc after $elapsed_ms ms"
    expect_line "$work/term.log" "stopped by SIGTERM in TRACKING: arc off [0-9.]+ ms and robot stop [0-9.]+ ms after the request" "stopped on SIGTERM"
    expect_line "$work/term.log" "seamtrackd exits \(clean\)" "SIGTERM: clean exit logged"
    grep -q "from the main thread: the supervisor did not answer" "$work/term.log" &&
      { fail "SIGTERM: the supervisor did not stop the arc"; show_log "$work/term.log"; }
    [ -e "$sock" ] && fail "SIGTERM: the control socket $sock is left behind"
  fi
else
  fail "SIGTERM: no TRACKING with the arc on within 15 s (last status: ${status:-none})"; show_log "$work/term.log"
fi
stop_all

# (c) The scenario's joint is not the cell's; a scenario that does not load.
sed 's/^  joint: v_groove/  joint: fillet/; /groove_angle_deg\|root_gap_mm\|thickness_mm/d' "$work/short.yaml" > "$work/fillet.yaml"
expect_exit 1 "joint mismatch" "$bin/seamtrackd" --config "$cell" --scenario "$work/fillet.yaml" --start --once
expect_line "$err" "joint.type is 'v_groove' but the scenario .* welds a 'fillet' joint" "mismatch named"
expect_exit 1 "missing scenario" "$bin/seamtrackd" --config "$cell" --scenario /nonexistent.yaml --start --once
expect_line "$err" "camera.sim.scenario: /nonexistent.yaml does not load" "missing scenario named"
finish
