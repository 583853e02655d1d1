#!/usr/bin/env bash
# seamtrackd runs the tracking pipeline on the simulated cell in real time (the wall clock):
# a short seam to its end with --start --once as a job of one weld (exit 0, the start
# searched, the arc switched on while tracking and off at the end), SIGTERM while welding (exit 0 within 3 s, arc off, the control socket
# removed), a scenario whose joint is not the cell's and a scenario that does not load (exit 1).
# Faults, ctl reset and SIGHUP: daemon_faults.sh; sd_notify and the watchdog: daemon_watchdog.sh.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
. "$src/tests/programs/daemon_lib.bash"

# (a) The seam to its end: --start --once exits 0 when the job has finished. The simulated
# cell's seam runs as a job of one weld named after the scenario (issue 21): moved to its
# scan pose, its start searched, back onto it, tracked with the arc on to the plates' end.
expect_exit 0 "seam to its end" "$bin/seamtrackd" --config "$cell" --scenario "$work/short.yaml" --start --once \
  --log-level info
expect_line "$err" "job 'short' started: 1 welds \(camera sim, robot sim, welder sim\)" "started"
expect_line "$err" "state IDLE -> MOVING" "moving first"
expect_line "$err" "job: weld 1/1 short: move to the scan pose \(laser on x0 \[400.0, -119.0, 200.0\] mm\), arc off" "moved to the scan pose of the seam's start"
expect_line "$err" "job: weld 1/1 short: search the start along the scan direction, arc off" "searched"
expect_line "$err" "job: weld 1/1 short: start found at \[400.[0-9]+, -1(19|20).[0-9]+, (199|200).[0-9]+\] mm" "the start found where it is"
expect_line "$err" "job: weld 1/1 short: track, arc on once on the seam" "tracked"
expect_line "$err" "state APPROACH -> TRACKING" "tracking"
expect_line "$err" "arc on \(the supervisor switched it on\)" "arc on while tracking"
expect_line "$err" "job: weld 1/1 short: track FINISHED after [0-9.]+ s \([0-9]+ frames, [0-9]+ valid\)" "finished with counts"
expect_line "$err" "the job is finished: 1 welds, arc off" "arc off at the end"
expect_line "$err" "job 'short' FINISHED after [0-9.]+ s: 1 of 1 welds finished" "the job finished"
expect_line "$err" "job: weld 1/1 short: weld: [0-9.]+ mm welded; the arc went on -?[0-9.]+ mm from the measured path's start and off [0-9.]+ mm before its measured end" "the weld's extent logged"
expect_line "$err" "frame -> command: p50 [0-9.]+ ms, p99 [0-9.]+ ms, max [0-9.]+ ms over [0-9]+ frames" "the frame -> command processing time logged"
expect_line "$err" "CPU per frame: capture [0-9.]+ us, extraction [0-9.]+ us, planner [0-9.]+ us, motion [0-9.]+ us, supervisor [0-9.]+ us; [0-9]+ frames dropped" "the CPU per frame logged"
expect_line "$err" "seamtrackd exits \(clean\)" "clean exit logged"
grep -Eq "FAULT|critical" "$err" && { fail "seam to its end: a fault or a critical line"; show_log "$err"; }
[ -e "$sock" ] && fail "seam to its end: the control socket $sock is left behind"

# (b) SIGTERM while welding: wait (ctl status) for TRACKING with the arc on, then SIGTERM:
# exit 0 within 3 s, the arc switched off by the stop, the socket removed.
spawn "$work/term.log" --config "$cell" --scenario "$work/short.yaml" --start --log-level info
if wait_status 'j["state"] == "TRACKING" and j["arc"] == "on" and j["job_running"] is True and j["weld"] is not None and j["weld"]["arc_off"] is False' 15; then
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
