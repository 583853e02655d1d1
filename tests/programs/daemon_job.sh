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
# The cell welds fillets; 20 mm/s so that the 500 mm weld takes some 27 s (40 mm/s passes
# too since the path builder drops seam points behind the path; before, it lost the seam).
sed -i -e '/^joint:/,/^[a-z]/ s/^  type: .*/  type: fillet/' -e 's/^  travel_speed_mm_s: .*/  travel_speed_mm_s: 20/' "$cell"
grep -q "^  type: fillet" "$cell" || fail "the cell copy does not weld fillets"
expect_exit 0 "write panel" "$bin/seamtrack" cloud --write-panel "$work/panel"
expect_exit 0 "cloud" "$bin/seamtrack" cloud --job "$work/panel/panel.yaml" --out "$work/scan.ply" \
  --placement 700,50,150,0,0,30 --vary stiffener_2=2,-1.5,0 --scenario-out "$work/truth.yaml" --json
cam=$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["camera_pose"])' "$out")
grep -q "^more_workpieces:" "$work/truth.yaml" || fail "the scenario has no more_workpieces"

# (a) The first weld of the job, to its end: localised, moved, tracked, finished; `ctl status`
# after it still says which weld it ended on. Then a second start, stopped by SIGTERM in its
# move or search: the arc off, exit 0. A localisation takes ~10 s single-threaded (up to ~30 s
# on a loaded machine).
spawn_limit_s=200
spawn "$work/job.log" --config "$cell" --scenario "$work/truth.yaml" --job "$work/panel/panel.yaml" \
  --cloud "$work/scan.ply" --camera-pose "$cam" --welds 1 --start --log-level info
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
if wait_status 'j["state"] == "FINISHED"' 90; then
  /usr/bin/python3 - "$status" <<'PY' || fail "ctl status after the job: $status"
import json, sys
j = json.loads(sys.argv[1])
job = j["job"]
assert j["job_running"] is False and j["arc"] == "off", j
assert job["weld"] == 1 and job["weld_name"] == "stiffener_1_a" and job["step"] == "track", job
assert job["welds_finished"] == 1, job
PY
else
  fail "the job did not finish within 90 s of TRACKING (last status: ${status:-none})"; show_log "$work/job.log"
fi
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
ctl start
[ "$rc" -eq 0 ] || fail "ctl start of the job again: exit $rc: $(cat "$out" "$err")"
if wait_status 'j["job_running"] and j["job"]["step"] in ("move", "search") and j["job"]["welds_finished"] == 0' 20; then
  term "SIGTERM in the job's second run" "$log"
  expect_line "$log" "stopped by SIGTERM in (MOVING|SEARCHING): arc off" "stopped by SIGTERM"
  expect_line "$log" "job 'panel' (MOVING|SEARCHING) after [0-9.]+ s: 0 of 1 welds finished" "the stopped job's summary"
else
  fail "the second run is not moving or searching within 20 s (last status: ${status:-none})"
fi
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
# A cloud without the workpiece in it (a bare floor): the localisation is refused, exit 1.
/usr/bin/python3 - "$work/floor.ply" <<'PY'
import sys
pts = [(500 + 4.0 * x, -200 + 4.0 * y, 0.1 * ((x * 7 + y * 13) % 5)) for x in range(100) for y in range(100)]
with open(sys.argv[1], "w") as f:
    f.write("ply\nformat ascii 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\nend_header\n" % len(pts))
    f.writelines("%.3f %.3f %.3f\n" % p for p in pts)
PY
expect_exit 1 "refused localisation" "$bin/seamtrackd" --config "$cell" --job "$work/panel/panel.yaml" \
  --cloud "$work/floor.ply" --camera-pose "$cam" --start --once
expect_line "$err" "poor match" "the refusal's reason"
expect_line "$err" "the localisation was refused: no job to run" "the refusal named"
finish
