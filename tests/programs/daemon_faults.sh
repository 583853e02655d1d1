#!/usr/bin/env bash
# seamtrackd's faults and its control (docs/control.md) on the simulated cell: a stalled camera
# latches FAULT camera_timeout with the arc off and the daemon alive; the flight recorder is
# dumped to the log; `ctl start` is refused until `ctl reset`; reset twice is refused; a new
# start runs. With --once a welder fault while the arc burns exits 3. SIGHUP while IDLE
# re-reads the config, keeps the old one when the new one is broken, and waits for the end of
# a running job.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
. "$src/tests/programs/daemon_lib.bash"

# (a) The camera stalls for good at 4 s (the start's search, the arc not yet on): FAULT camera_timeout,
# latched; the daemon stays up and answers.
with_fault "{at_s: 4.0, type: camera_stall}" > "$work/stall.yaml"
log="$work/stall.log"
spawn "$log" --config "$cell" --scenario "$work/stall.yaml" --start --log-level info
if ! wait_status 'j["state"] == "FAULT"' 10; then
  fail "camera stall: no FAULT within 10 s (last status: ${status:-none})"; show_log "$log"
else
  /usr/bin/python3 - "$status" <<'PY' || { fail "camera stall: status in FAULT: $status"; show_log "$log"; }
import json, sys
j = json.loads(sys.argv[1])
assert j["ok"] is True and j["state"] == "FAULT", j
assert j["fault"] == "camera_timeout", j
assert "camera_timeout" in (j["fault_detail"] or ""), j
assert j["arc"] == "off" and j["job_running"] is False, j
assert 3.9 < j["job_time_s"] < 10, j
PY
  kill -0 "$pid" 2>/dev/null || fail "camera stall: the daemon exited in FAULT (it must stay up without --once)"
  wait_log "$log" "flight recorder: end" 10 || fail "camera stall: no 'flight recorder: end' within 10 s"
  expect_line "$log" "FAULT Flag_cam: camera_timeout at [0-9.]+ s: arc off [0-9.]+ ms after detection \(it was off\), robot stop sent .*latched until \`seamtrack ctl reset\`" "camera stall: FAULT line"
  expect_line "$log" "flight recorder: the last [0-9]+ supervisor cycles" "camera stall: flight recorder header"
  n=$(grep -Ec "\] flight [0-9]" "$log")
  [ "$n" -ge 100 ] || { fail "camera stall: $n flight recorder lines, expected at least 100"; show_log "$log"; }
  # Refused until reset.
  ctl start
  [ "$rc" -eq 1 ] || fail "start in FAULT: exit $rc, expected 1 ($(cat "$out"))"
  grep -q "reset" "$err" || fail "start in FAULT: the refusal does not say reset: $(cat "$err")"
  ctl reset
  if [ "$rc" -ne 0 ]; then
    fail "reset: exit $rc ($(cat "$out" "$err"))"
  else
    [ "$(jget state)" = '"IDLE"' ] || fail "reset: state $(jget state), expected IDLE: $(cat "$out")"
    [ "$(jget fault)" = 'null' ] || fail "reset: the fault is still there: $(cat "$out")"
  fi
  expect_line "$log" "control: reset of FAULT Flag_cam: camera_timeout" "reset logged"
  ctl reset
  [ "$rc" -eq 1 ] || fail "reset twice: exit $rc, expected 1 ($(cat "$out"))"
  grep -q "nothing to reset" "$err" || fail "reset twice: not 'nothing to reset': $(cat "$err")"
  ctl start
  if [ "$rc" -ne 0 ]; then
    fail "start after reset: exit $rc ($(cat "$out" "$err"))"; show_log "$log"
  else
    [ "$(jget state)" = '"MOVING"' ] || fail "start after reset: state $(jget state), expected MOVING (to the scan pose)"
    [ "$(jget job_running)" = 'true' ] || fail "start after reset: job_running is not true: $(cat "$out")"
  fi
  [ "$(grep -c "job 'stall' started: 1 welds" "$log")" -eq 2 ] || fail "start after reset: not two jobs started"
  term "camera stall" "$log"
  wait_log "$log" "seamtrackd exits \(clean\)" 1 || { fail "camera stall: no clean exit logged"; show_log "$log"; }
  [ -e "$sock" ] && fail "camera stall: the control socket $sock is left behind"
fi
stop_all

# (b) --once and a welder fault at 17 s, while the arc burns (on from ~13 s): exit 3, the arc was on.
with_fault "{at_s: 17.0, type: arc_fault}" > "$work/arc.yaml"
expect_exit 3 "arc fault --once" "$bin/seamtrackd" --config "$cell" --scenario "$work/arc.yaml" --start --once \
  --log-level info
expect_line "$err" "arc on \(the supervisor switched it on\)" "arc fault: the arc was switched on"
expect_line "$err" "FAULT other: welder_fault at [0-9.]+ s: arc off [0-9.]+ ms after detection \(it was on\)" "arc fault: FAULT line"
expect_line "$err" "flight recorder: end" "arc fault: flight recorder"
expect_line "$err" "seamtrackd exits \(fault\)" "arc fault: exit logged"

# (c) SIGHUP while IDLE: the config is re-read; a broken one is reported and the old one kept;
# while a job runs the re-read waits for its end.
log="$work/hup.log"
spawn "$log" --config "$cell" --scenario "$work/short.yaml" --log-level info
if ! wait_status 'j["state"] == "IDLE"' 10; then
  fail "SIGHUP: no IDLE status within 10 s (last: ${status:-none})"; show_log "$log"
else
  /usr/bin/python3 -c 'import json,sys; j=json.loads(sys.argv[1]); assert j["job_running"] is False and j["arc"] == "off" and j["fault"] is None, j' "$status" ||
    fail "SIGHUP: IDLE status: $status"
  expect_line "$log" "ready: IDLE, waiting for \`seamtrack ctl start\`" "IDLE: ready line"
  kill -HUP "$pid"
  wait_log "$log" "SIGHUP: $cell re-read" 5 || { fail "SIGHUP: no 're-read' line"; show_log "$log"; }
  cp "$cell" "$work/cell.good"
  sed -i 's/^\(\s*frame_rate_hz:\).*/\1 -5/' "$cell"
  kill -HUP "$pid"
  wait_log "$log" "SIGHUP: $cell is not valid; the config in use is kept:" 5 ||
    { fail "SIGHUP broken: not reported"; show_log "$log"; }
  expect_line "$log" "camera\.frame_rate_hz" "SIGHUP broken: the error named"
  via=(--socket "$sock")  # `ctl --config` refuses the broken config itself (exit 2)
  wait_status 'j["state"] == "IDLE"' 3 || fail "SIGHUP broken: the daemon does not answer IDLE (last: ${status:-none})"
  via=(--config "$cell")
  # While a job runs: deferred to its end.
  cp "$work/cell.good" "$cell"
  ctl start
  [ "$rc" -eq 0 ] || { fail "SIGHUP: start: exit $rc ($(cat "$out" "$err"))"; show_log "$log"; }
  kill -HUP "$pid"
  wait_log "$log" "SIGHUP: the config is re-read when the job has ended" 5 ||
    { fail "SIGHUP during a job: not deferred"; show_log "$log"; }
  [ "$(grep -c "SIGHUP: $cell re-read" "$log")" -eq 1 ] || fail "SIGHUP during a job: re-read at once"
  ctl stop
  [ "$rc" -eq 0 ] || fail "SIGHUP: stop: exit $rc ($(cat "$out" "$err"))"
  for _ in $(seq 100); do [ "$(grep -c "SIGHUP: $cell re-read" "$log")" -ge 2 ] && break; sleep 0.05; done
  [ "$(grep -c "SIGHUP: $cell re-read" "$log")" -eq 2 ] || { fail "SIGHUP during a job: not re-read after the stop"; show_log "$log"; }
  term "SIGHUP" "$log"
fi
stop_all
finish
