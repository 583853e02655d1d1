#!/usr/bin/env bash
# seamtrack sim: the JSON contract of issues 5 and 6 (last stdout line), the exit codes (0
# completed, 3 fault, 2 bad input), --trace and --plot.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
cfg="$src/config/sim-cell.yaml"
# A short straight V-groove (110 mm) keeps the runs quick.
cat > "$work/short.yaml" <<'YAML'
seed: 3
duration_s: 30
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 0.5
  thickness_mm: 5
  seam:
    points_mm: [[400, -120, 200], [400, -10, 200]]
imaging:
  spatter: 0.2
  arc_glare: 0.2
  pixel_noise: 3
robot:
  start_offset_mm: [0, 1, 0.5]
faults: []
YAML
check_json() {  # check_json FILE NAME COMPLETED STATE FAULTS_JSON
  /usr/bin/python3 - "$@" <<'PY' || fail "$2: JSON contract"
import json, sys
path, name, completed, state, faults = sys.argv[1:6]
lines = [l for l in open(path).read().splitlines() if l.strip()]
assert lines, "no output"
j = json.loads(lines[-1])
keys = ["completed", "state", "sim_time_s", "frames", "frames_valid", "outliers_rejected", "queue_drops",
        "tracking_error_mm", "orientation_error_deg", "seam_length_mm", "tracked_length_mm", "latency_ms", "faults",
        "arc", "robot_stopped_after_ms", "weld"]
assert list(j.keys()) == keys, list(j.keys())
# Where the arc burned along the true seam: the gaps and the welded length add up to the seam.
if j["arc"]["on_s"] is None:
    assert j["weld"] is None, j
else:
    w = j["weld"]
    assert list(w.keys()) == ["start_gap_mm", "end_gap_mm", "welded_mm"], w
    assert w["welded_mm"] > 0, w
    assert abs(w["start_gap_mm"] + w["welded_mm"] + w["end_gap_mm"] - j["seam_length_mm"]) < 0.01, (w, j)
assert list(j["arc"].keys()) == ["on_s", "burn_s", "on_at_end"], j["arc"]
assert j["arc"]["on_at_end"] is False, j["arc"]
# The robot comes to a stop after the end (FINISHED or FAULT), within 1 s.
assert isinstance(j["robot_stopped_after_ms"], (int, float)) and 0 <= j["robot_stopped_after_ms"] < 1000, j
assert j["completed"] is (completed == "true"), j
assert j["state"] == state, j
assert [f["type"] for f in j["faults"]] == json.loads(faults), j
for f in j["faults"]:
    assert list(f.keys()) == ["type", "at_s", "detected_after_ms", "arc_off_after_ms", "cause", "detected_s",
                              "arc_was_on"], f
    # The scripted stall at 4 s (the onset is at_s), latched by the supervisor within
    # safety.camera_timeout_ms (250) + one control period; the arc-off command within 1 ms of
    # the detection (the torch was still approaching: the arc was not on).
    assert f["cause"] == "camera_stall" and f["at_s"] == 4.0, f
    assert abs(f["detected_s"] - j["sim_time_s"]) < 1e-6, f
    assert isinstance(f["detected_after_ms"], (int, float)) and 0 < f["detected_after_ms"] <= 254, f
    assert isinstance(f["arc_off_after_ms"], (int, float)) and 0 <= f["arc_off_after_ms"] < 1, f
    assert f["arc_was_on"] is False, f
for k in ["frames", "frames_valid", "outliers_rejected", "queue_drops"]:
    assert isinstance(j[k], int) and j[k] >= 0, (k, j[k])
assert j["frames"] > 0 and j["frames_valid"] <= j["frames"], j
assert sorted(j["tracking_error_mm"].keys()) == ["max", "mean", "rmse"], j
assert sorted(j["orientation_error_deg"].keys()) == ["max", "mean"], j
assert sorted(j["latency_ms"].keys()) == ["frame_to_command_p50", "frame_to_command_p99"], j
for v in list(j["tracking_error_mm"].values()) + list(j["orientation_error_deg"].values()) + \
         list(j["latency_ms"].values()) + [j["sim_time_s"], j["seam_length_mm"], j["tracked_length_mm"]]:
    assert isinstance(v, (int, float)) and v >= 0, j
assert abs(j["seam_length_mm"] - 110) < 0.01, j
assert j["latency_ms"]["frame_to_command_p50"] <= j["latency_ms"]["frame_to_command_p99"], j
if completed == "true":
    assert j["tracking_error_mm"]["max"] <= 0.3 and j["tracking_error_mm"]["mean"] <= 0.1, j
    assert j["tracked_length_mm"] > 110 - 70, j
    # The torch starts before the seam: the arc goes on within 1 mm of the seam's start, and
    # off within 1 mm of its end (issue 21; docs/pipeline.md "Known limits").
    assert 0 <= j["weld"]["start_gap_mm"] <= 1.0, j["weld"]
    assert abs(j["weld"]["end_gap_mm"]) <= 1.0, j["weld"]
PY
}

expect_exit 0 "sim --json" "$bin/seamtrack" sim --config "$cfg" --scenario "$work/short.yaml" --json \
  --trace "$work/trace.csv" --plot "$work/plot.svg"
check_json "$out" "sim --json" true FINISHED '[]'
head -1 "$work/trace.csv" | grep -q '^t_s,state,status,tracking,s_mm,error_mm,orientation_deg,' || fail "trace header"
[ "$(wc -l < "$work/trace.csv")" -gt 1000 ] || fail "trace: fewer than 1000 cycles"
grep -q ',TRACKING,' "$work/trace.csv" || fail "trace: no TRACKING rows"
head -c 200 "$work/plot.svg" | grep -q '<svg ' || fail "plot: not an SVG"
grep -q '</svg>' "$work/plot.svg" || fail "plot: truncated"

# The same run gives the same result (lockstep), the latency aside (CPU time).
cp "$out" "$work/first.json"
expect_exit 0 "sim --json again" "$bin/seamtrack" sim --config "$cfg" --scenario "$work/short.yaml" --json
/usr/bin/python3 - "$work/first.json" "$out" <<'PY' || fail "repeatable"
import json, sys
a, b = (json.loads(open(p).read().splitlines()[-1]) for p in sys.argv[1:3])
a.pop("latency_ms"); b.pop("latency_ms")
assert a == b, (a, b)
PY

# Without --json: a human summary.
expect_exit 0 "sim (text)" "$bin/seamtrack" sim --config "$cfg" --scenario "$work/short.yaml"
expect_line "$out" "^FINISHED after [0-9.]+ s simulated" "text summary"

# A camera that stalls for good: the supervisor stops the torch (Flag_cam), exit 3, the fault
# is named.
sed 's/^faults: \[\]/faults:\n  - {at_s: 4.0, type: camera_stall}/' "$work/short.yaml" > "$work/stall.yaml"
expect_exit 3 "sim camera stall" "$bin/seamtrack" sim --config "$cfg" --scenario "$work/stall.yaml" --json
check_json "$out" "sim camera stall" false FAULT '["camera_timeout"]'

# Bad input: exit 2 with file:line: key: message.
printf 'seed: 1\nworkpiece:\n  joint: zigzag\n  seam:\n    points_mm: [[0, 0, 0]]\n' > "$work/bad.yaml"
expect_exit 2 "bad scenario" "$bin/seamtrack" sim --config "$cfg" --scenario "$work/bad.yaml" --json
expect_line "$err" "^$work/bad.yaml:3: workpiece\.joint: " "bad joint reported with its line"
sed 's/^  frame_rate_hz: 30/  frame_rate_hz: fast/' "$cfg" > "$work/bad-cell.yaml"
expect_exit 2 "bad config" "$bin/seamtrack" sim --config "$work/bad-cell.yaml" --scenario "$work/short.yaml"
expect_line "$err" "^$work/bad-cell.yaml:[0-9]+: camera\.frame_rate_hz: " "bad config key reported with its line"
expect_exit 2 "missing scenario" "$bin/seamtrack" sim --config "$cfg" --scenario /nonexistent.yaml
expect_exit 2 "missing --scenario" "$bin/seamtrack" sim --config "$cfg"
finish
