#!/usr/bin/env bash
# seamtrackd runs a multi-weld job (issue 9) on the simulated cell in real time: the example
# panel scanned by `seamtrack cloud` (a stiffener tacked 2 mm off, the cell's scenario of the
# true seams written beside it), localised at start-up (--job --cloud --camera-pose), then
# its first weld (--welds 1) moved to, tracked with the arc on, and finished with the arc
# off; `ctl status` names the job, the weld and the step. Bad job arguments exit 1 with the
# reason.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
. "$src/tests/programs/daemon_lib.bash"
if "$bin/seamtrack" cloud --write-panel "$work/x" 2>&1 | grep -q "without Open3D"; then
  echo "skipped: built without Open3D"; exit 0
fi
# The cell welds fillets; 20 mm/s so that the 500 mm weld takes some 27 s (at 40 mm/s the
# simulated cell loses the seam: seam_lost).
sed -i -e '/^joint:/,/^[a-z]/ s/^  type: .*/  type: fillet/' -e 's/^  travel_speed_mm_s: .*/  travel_speed_mm_s: 20/' "$cell"
grep -q "^  type: fillet" "$cell" || fail "the cell copy does not weld fillets"
expect_exit 0 "write panel" "$bin/seamtrack" cloud --write-panel "$work/panel"
expect_exit 0 "cloud" "$bin/seamtrack" cloud --job "$work/panel/panel.yaml" --out "$work/scan.ply" \
  --placement 700,50,150,0,0,30 --vary stiffener_2=2,-1.5,0 --scenario-out "$work/truth.yaml" --json
cam=$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["camera_pose"])' "$out")
grep -q "^more_workpieces:" "$work/truth.yaml" || fail "the scenario has no more_workpieces"

# (a) The first weld of the job, to its end: localised, moved, tracked, finished; exit 0.
# A localisation takes ~10 s single-threaded (up to ~30 s on a loaded machine).
spawn_limit_s=150
spawn "$work/job.log" --config "$cell" --scenario "$work/truth.yaml" --job "$work/panel/panel.yaml" \
  --cloud "$work/scan.ply" --camera-pose "$cam" --welds 1 --start --once --log-level info
if wait_status 'j["job"] is not None and j["job"]["step"] == "track" and j["arc"] == "on"' 120; then
  /usr/bin/python3 - "$status" <<'PY' || fail "ctl status while welding: $status"
import json, sys
j = json.loads(sys.argv[1])
job = j["job"]
assert job["name"] == "panel" and job["welds"] == 1 and job["weld"] == 1, job
assert job["weld_name"] == "stiffener_1_a" and job["welds_finished"] == 0, job
assert j["state"] == "TRACKING" and j["job_running"] is True, j
PY
else
  fail "no TRACKING of the job's weld with the arc on within 120 s (last status: ${status:-none})"
fi
wait "$tpid"; rc=$?
[ "$rc" -eq 0 ] || { fail "job: exit $rc, expected 0"; show_log "$work/job.log"; }
log="$work/job.log"
expect_line "$log" "job 'panel' localised in [0-9.]+ s: ok; fitness" "localised"
expect_line "$log" "part stiffener_2: ok, shifted \[[12]\.[0-9]+, -1\.[0-9]+" "the tacked stiffener's shift"
expect_line "$log" "job 'panel' started: 1 welds" "started"
expect_line "$log" "job: weld 1/1 stiffener_1_a: move to the scan pose" "move begun"
expect_line "$log" "job: weld 1/1 stiffener_1_a: move FINISHED after" "move finished"
expect_line "$log" "job: weld 1/1 stiffener_1_a: search FINISHED after" "search finished"
expect_line "$log" "job: weld 1/1 stiffener_1_a: start found at \[[0-9., -]+\] mm, [0-9.]+ mm from the planned x0" "start found"
expect_line "$log" "state MOVING -> SEARCHING" "searching after the move"
expect_line "$log" "job: weld 1/1 stiffener_1_a: to_start FINISHED after" "back on the start"
expect_line "$log" "state MOVING -> APPROACH" "approach after the move to the start"
expect_line "$log" "state APPROACH -> TRACKING" "tracking"
expect_line "$log" "arc on \(the supervisor switched it on\)" "arc on"
expect_line "$log" "job: weld 1/1 stiffener_1_a: track FINISHED after" "weld finished"
expect_line "$log" "the job is finished: 1 welds, arc off" "job finished"
expect_line "$log" "job 'panel' FINISHED after [0-9.]+ s: 1 of 1 welds finished" "summary"
grep -Eq "FAULT|critical" "$log" && { fail "job: a fault or a critical line"; show_log "$log"; }
stop_all

# (b) Bad job arguments: exit 1, the reason named.
expect_exit 1 "job without cloud" "$bin/seamtrackd" --config "$cell" --job "$work/panel/panel.yaml" --start --once
expect_line "$err" "--job needs --cloud FILE" "missing cloud named"
expect_exit 1 "missing job" "$bin/seamtrackd" --config "$cell" --job /nonexistent.yaml --cloud "$work/scan.ply" --start --once
expect_line "$err" "--job /nonexistent.yaml: not a valid job" "missing job named"
expect_exit 1 "missing cloud file" "$bin/seamtrackd" --config "$cell" --job "$work/panel/panel.yaml" \
  --cloud /nonexistent.ply --start --once
expect_line "$err" "--cloud: " "missing cloud file named"
finish
