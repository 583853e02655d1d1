# Shared by the seamtrackd program tests (sourced after lib.bash): our own copy of the
# cell with its control socket in $work (the tests run in parallel), the daemon in the
# background, its control, and the short scenario.
cell="$work/cell.yaml"
sock="$work/ctl.sock"
# safety.camera_timeout_ms is raised from 250 to 500 ms in the copy: on a loaded machine
# (parallel tests, a sanitizer build, a compile next to them) the capture thread, which runs
# at normal priority here, was seen starved for over 100 ms, latching a camera_timeout that
# is not what these tests are about; a stalled camera is still caught (0.5 s after it stops).
sed -e "s|^  socket_path: .*|  socket_path: $sock|" -e "s|^  camera_timeout_ms: .*|  camera_timeout_ms: 500|" \
  "$src/config/sim-cell.yaml" > "$cell"
grep -q "^  camera_timeout_ms: 500\$" "$cell" || fail "the config copy has no safety.camera_timeout_ms 500"
grep -q "^  socket_path: $sock\$" "$cell" || fail "the config copy has no control.socket_path in \$work"

# spawn LOG ARGS...: seamtrackd ARGS in the background (bounded by timeout: $spawn_limit_s,
# 60 s unless the test sets it), stderr to LOG;
# $tpid is the timeout process (wait on it: the daemon's exit code), $pid the daemon.
spawn() {
  local log=$1; shift
  timeout -k 5 "${spawn_limit_s:-60}" "$bin/seamtrackd" "$@" >"$log.stdout" 2>"$log" &
  tpid=$! pid=
  for _ in $(seq 200); do
    pid=$(tr -d ' ' < "/proc/$tpid/task/$tpid/children" 2>/dev/null)
    [ -n "$pid" ] && break
    sleep 0.01
  done
  [ -n "$pid" ] || fail "spawn: no seamtrackd under timeout ($tpid)"
}
# stop_all: at the end (or on a failure), nothing is left running (the daemon, its timeout,
# a notify listener $lpid).
pid= tpid= lpid=
stop_all() {
  [ -n "${pid:-}" ] && kill -KILL "$pid" 2>/dev/null
  [ -n "${tpid:-}" ] && { kill -KILL "$tpid" 2>/dev/null; wait "$tpid" 2>/dev/null; }
  [ -n "${lpid:-}" ] && { kill "$lpid" 2>/dev/null; wait "$lpid" 2>/dev/null; }
  pid= tpid= lpid=
}
trap 'stop_all; rm -rf "$out" "$err" "$work"' EXIT
# show_log LOG: the daemon's log on stderr, the flight recorder's lines counted, not shown.
show_log() {
  grep -vE "\] flight [0-9]" "$1" | sed 's/^/  log: /' >&2
  grep -qE "\] flight [0-9]" "$1" && echo "  log: ... and $(grep -cE "\] flight [0-9]" "$1") flight recorder lines" >&2
  return 0
}
# ctl CMD: `seamtrack ctl CMD` on our cell; reply in $out, stderr in $err, exit code in $rc.
ctl() { timeout 15 "$bin/seamtrack" ctl --config "$cell" --timeout-s 12 "$1" >"$out" 2>"$err"; rc=$?; }
# jget KEY: a field of the JSON reply in $out (printed as JSON).
jget() { /usr/bin/python3 -c 'import json,sys; print(json.dumps(json.loads(open(sys.argv[1]).read())[sys.argv[2]]))' "$out" "$1" 2>/dev/null; }
# wait_status PY_EXPR MAX_S: polls `ctl status` every 0.2 s until the Python expression on the
# reply j is true (0), or MAX_S pass or the daemon exits (1); the last reply is in $status.
# It reaches the daemon through the config ($via), or through the socket while the config is broken.
via=(--config "$cell")
wait_status() {
  local expr=$1 max_ms=$(( $2 * 1000 )) t0
  t0=$(date +%s%N)
  while :; do
    status=$(timeout 5 "$bin/seamtrack" ctl "${via[@]}" --timeout-s 2 status 2>/dev/null)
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
# wait_log FILE REGEX MAX_S: the (asynchronous) log gets a line matching REGEX within MAX_S.
wait_log() {
  local i
  for i in $(seq $(( $3 * 20 ))); do grep -Eq -- "$2" "$1" && return 0; sleep 0.05; done
  return 1
}
# term NAME LOG: SIGTERM; the daemon exits 0 within 3 s.
term() {
  local i
  kill -TERM "$pid"
  for i in $(seq 60); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
  if kill -0 "$pid" 2>/dev/null; then
    fail "$1: still running 3 s after SIGTERM"; show_log "$2"
  else
    wait "$tpid"; local got=$?
    [ "$got" -eq 0 ] || { fail "$1: exit $got after SIGTERM, expected 0"; show_log "$2"; }
  fi
  stop_all
}

# The short straight V-groove of daemon.sh: APPROACH until ~6 s, TRACKING (arc on) to ~13 s.
# The short straight V-groove: 110 mm on the cell's 10 mm plate; the torch starts 50 mm
# behind the first stripe it sees (APPROACH, some 6 s), then tracks the rest (TRACKING with
# the arc on, FINISHED at ~13 s). robot.start_s_mm: 0 puts the torch on the seam's start (by
# default it starts before the seam and the arc goes on at the start, some 4 s later: sim.sh
# checks that in lockstep); the real-time runs stay short.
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
  start_s_mm: 0
faults: []
YAML
# with_fault FAULT: the short scenario with one scripted fault (a YAML flow mapping) on stdout.
with_fault() { sed "s/^faults: \[\]/faults:\n  - $1/" "$work/short.yaml"; }
