#!/usr/bin/env bash
# seamtrackd runs the tracking pipeline on the simulated cell in real time (the wall clock):
# a short seam to its end (exit 0), SIGTERM (exit 0, the torch stopped), a stalled camera
# (exit 3, the fault named), a scenario whose joint is not the cell's (exit 1).
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
cfg="$src/config/sim-cell.yaml"
# 110 mm of straight V-groove on the cell's 10 mm plate: the torch starts 50 mm behind the
# first stripe it sees and tracks about 50 mm (some 10 s at 8 mm/s).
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
expect_exit 0 "seam to its end" "$bin/seamtrackd" --config "$cfg" --scenario "$work/short.yaml" --log-level info
expect_line "$err" "tracking a v_groove joint" "started"
expect_line "$err" "state APPROACH -> TRACKING" "tracking"
expect_line "$err" "FINISHED after [0-9.]+ s: [0-9]+ frames \([0-9]+ valid\)" "finished with counts"

# SIGTERM while tracking: stops, exit 0.
"$bin/seamtrackd" --config "$cfg" --scenario "$work/short.yaml" >"$out" 2>"$err" &
pid=$!
sleep 3
kill -TERM "$pid"
wait "$pid"; rc=$?
[ "$rc" -eq 0 ] || fail "SIGTERM: exit $rc, expected 0"
expect_line "$err" "stopped after [0-9.]+ s" "stopped on SIGTERM"

# A camera that stalls for good: the path goes stale, the torch stops, exit 3.
sed 's/^faults: \[\]/faults:\n  - {at_s: 4.0, type: camera_stall}/' "$work/short.yaml" > "$work/stall.yaml"
expect_exit 3 "camera stall" "$bin/seamtrackd" --config "$cfg" --scenario "$work/stall.yaml"
expect_line "$err" "fault: seam_lost" "fault named"

# The scenario's joint is not the cell's.
sed 's/^  joint: v_groove/  joint: fillet/; /groove_angle_deg\|root_gap_mm\|thickness_mm/d' "$work/short.yaml" > "$work/fillet.yaml"
expect_exit 1 "joint mismatch" "$bin/seamtrackd" --config "$cfg" --scenario "$work/fillet.yaml"
expect_line "$err" "joint.type is 'v_groove' but the scenario .* welds a 'fillet' joint" "mismatch named"
expect_exit 1 "missing scenario" "$bin/seamtrackd" --config "$cfg" --scenario /nonexistent.yaml
expect_line "$err" "camera.sim.scenario: /nonexistent.yaml does not load" "missing scenario named"
finish
