#!/usr/bin/env bash
# seamtrackd --weld FILE (issue 21): one seam taught in the base frame, run as a job of one
# weld on the simulated cell in real time: moved to its scan pose, its start searched along
# the taught direction (the start taught 2.5 mm short of the true one), back onto the found
# start, tracked with the arc on to the taught end (length_mm); and without the search
# (search: false). Bad taught files and a joint that is not the cell's exit 1 with the reason.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
. "$src/tests/programs/daemon_lib.bash"

# The short V-groove runs from y = -120 to -10 mm; the seam taught from y = -122.5, 90 mm long.
cat > "$work/seam.yaml" <<'YAML'
name: root pass
joint: v_groove
start_mm: [400, -122.5, 200]
direction: [0, 2, 0]
normal: [0, 0, 1]
length_mm: 90
YAML
expect_exit 0 "taught seam to its end" "$bin/seamtrackd" --config "$cell" --scenario "$work/short.yaml" \
  --weld "$work/seam.yaml" --start --once --log-level info
expect_line "$err" "seam 'root pass' taught at \[400.00, -122.50, 200.00\] mm along \[0.000, 1.000, 0.000\], ending at \[400.00, -32.50, 200.00\] mm; start searched" "the taught seam logged"
expect_line "$err" "job: weld 1/1 root pass: move to the scan pose" "moved to the scan pose"
expect_line "$err" "job: weld 1/1 root pass: search the start along the scan direction, arc off" "searched"
expect_line "$err" "job: weld 1/1 root pass: start found at" "the start found"
expect_line "$err" "job: weld 1/1 root pass: track, arc on once on the seam" "tracked"
expect_line "$err" "job 'root pass' FINISHED after [0-9.]+ s: 1 of 1 welds finished" "finished"
grep -Eq "FAULT|critical" "$err" && { fail "taught seam: a fault or a critical line"; show_log "$err"; }
# The start the search found: the true one (y = -120), not the taught one.
found=$(grep -oE "start found at \[[-0-9.]+, [-0-9.]+, [-0-9.]+\] mm" "$err" | head -1 | sed -E 's/.*\[[-0-9.]+, ([-0-9.]+), .*/\1/')
/usr/bin/python3 -c "import sys; y = float(sys.argv[1]); sys.exit(0 if abs(y + 120) < 0.5 else 1)" "${found:-nan}" ||
  fail "the search found the start at y = ${found:-none} mm, not within 0.5 mm of the true -120"
# Welded from the found start to the taught end: 87.5 mm along the measured path.
welded=$(grep -oE "weld: [0-9.]+ mm welded" "$err" | tail -1 | grep -oE "[0-9.]+")
/usr/bin/python3 -c "import sys; w = float(sys.argv[1]); sys.exit(0 if 86 <= w <= 89 else 1)" "${welded:-nan}" ||
  fail "welded ${welded:-none} mm, expected 86-89 mm (from the true start at -120 to the taught end at -32.5)"

# search: false: no search phase; tracking begins at the scan pose of the taught start (2.5 mm
# short of the plates: APPROACH creeps on to the first valid frames), the arc on at the
# measured start, off at the taught end.
sed 's/^length_mm: 90$/length_mm: 90\nsearch: false/' "$work/seam.yaml" > "$work/nosearch.yaml"
grep -q "^search: false" "$work/nosearch.yaml" || fail "the test's search: false file was not written"
expect_exit 0 "taught seam without a search" "$bin/seamtrackd" --config "$cell" --scenario "$work/short.yaml" \
  --weld "$work/nosearch.yaml" --start --once --log-level info
expect_line "$err" "seam 'root pass' taught at .*; start as taught" "the taught seam logged without a search"
expect_line "$err" "job: weld 1/1 root pass: move to the scan pose" "no search: moved to the scan pose"
expect_line "$err" "job: weld 1/1 root pass: track, arc on once on the seam" "no search: tracked"
expect_line "$err" "job 'root pass' FINISHED after [0-9.]+ s: 1 of 1 welds finished" "no search: finished"
grep -q "search the start" "$err" && fail "search: false: a search phase ran"
welded=$(grep -oE "weld: [0-9.]+ mm welded" "$err" | tail -1 | grep -oE "[0-9.]+")
/usr/bin/python3 -c "import sys; w = float(sys.argv[1]); sys.exit(0 if 86 <= w <= 89 else 1)" "${welded:-nan}" ||
  fail "search: false: welded ${welded:-none} mm, expected 86-89 mm (from the plates' start at -120 to the taught end)"

# A taught file with mistakes: every one named, exit 1, nothing moves.
cat > "$work/bad.yaml" <<'YAML'
start_mm: [400, -120]
direction: [0, 0, 0]
end_mm: [400, -50, 200]
length_mm: 70
colour: red
YAML
expect_exit 1 "a bad taught seam" "$bin/seamtrackd" --config "$cell" --scenario "$work/short.yaml" --weld "$work/bad.yaml" --start --once
expect_line "$err" "bad.yaml:1: start_mm:" "the short start_mm named"
expect_line "$err" "bad.yaml:2: direction: \[0, 0, 0\] is not a direction" "the zero direction named"
expect_line "$err" "colour" "the unknown key named"
# A seam of another joint than the cell's.
sed 's/^joint: v_groove/joint: fillet/' "$work/seam.yaml" > "$work/fillet.yaml"
expect_exit 1 "a fillet seam on a V-groove cell" "$bin/seamtrackd" --config "$cell" --scenario "$work/short.yaml" --weld "$work/fillet.yaml" --start --once
expect_line "$err" "the seam is a fillet joint but the cell's joint.type is v_groove" "the joint mismatch named"
finish
