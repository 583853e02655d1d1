#!/usr/bin/env bash
# seamtrack teach (issue 20): the joint: block it prints for rendered V-groove, fillet, butt and
# lap frames loads as the joint section of the simulated cell (seamtrackd --check-config) and its
# values are near the scenarios' geometry; with several images it uses them all; the error paths
# (no such file, an image without a joint, bad usage); a real fillet image when the data is there.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
cfg="$src/config/sim-cell.yaml"

# splice BLOCK OUT: a copy of the simulated cell with its joint section replaced by BLOCK.
splice() {
  /usr/bin/python3 - "$cfg" "$1" "$2" <<'PY'
import re, sys
cell, block, out = sys.argv[1:4]
lines = open(cell).read().splitlines(keepends=True)
start = next(i for i, l in enumerate(lines) if l.startswith("joint:"))
end = next((i for i in range(start + 1, len(lines)) if re.match(r"[A-Za-z_]", lines[i])), len(lines))
open(out, "w").write("".join(lines[:start]) + open(block).read() + "\n" + "".join(lines[end:]))
PY
}

# value FILE KEY: the value of the (first) line "KEY: value" of a printed block.
value() { sed -n "s/^ *$2: *\([^ #]*\).*/\1/p" "$1" | head -1; }

# ---- V-groove: 60 deg included angle (config/scenarios/v-groove-straight.yaml) ----
expect_exit 0 "render v-groove" "$bin/seamtrack" render --config "$cfg" \
  --scenario "$src/config/scenarios/v-groove-straight.yaml" --out "$work/vg" --frames 3
expect_exit 0 "teach v_groove" "$bin/seamtrack" teach --joint v_groove --config "$cfg" "$work/vg"/frame-000[0-2].png
cp "$out" "$work/vg.yaml"
expect_line "$work/vg.yaml" "^joint:$" "v_groove: a joint: block"
expect_line "$work/vg.yaml" "^  type: v_groove$" "v_groove: the joint type"
expect_line "$work/vg.yaml" "^    v_groove_max_bevel_asymmetry_deg: [0-9.]+$" "v_groove: the bevel asymmetry"
expect_line "$work/vg.yaml" "over 3 images" "v_groove: every image used"
expect_line "$work/vg.yaml" "^ *# .*(30 %|±)" "v_groove: the margin is said"
angle=$(value "$work/vg.yaml" groove_angle_deg)
/usr/bin/python3 -c "import sys; a = float(sys.argv[1]); sys.exit(0 if abs(a - 60) <= 2 else 1)" "${angle:-0}" \
  || fail "v_groove: groove_angle_deg '$angle' is not near the scenario's 60 deg"
asym=$(value "$work/vg.yaml" v_groove_max_bevel_asymmetry_deg)
/usr/bin/python3 -c "import sys; a = float(sys.argv[1]); sys.exit(0 if 0 < a <= 8 else 1)" "${asym:-0}" \
  || fail "v_groove: v_groove_max_bevel_asymmetry_deg '$asym' is not a tolerance around a symmetric groove"
# Every key has a comment line above it saying what was measured.
/usr/bin/python3 - "$work/vg.yaml" <<'PY' || fail "v_groove: a key without its comment line"
import sys
lines = open(sys.argv[1]).read().splitlines()
start = lines.index("  template:")
for i in range(start + 1, len(lines)):
    if not lines[i].lstrip().startswith("#"):
        assert lines[i - 1].lstrip().startswith("# "), (lines[i - 1], lines[i])
PY
splice "$work/vg.yaml" "$work/vg-cell.yaml"
expect_exit 0 "the taught v_groove block loads" "$bin/seamtrackd" --check-config "$work/vg-cell.yaml"
expect_line "$out" "joint v_groove" "v_groove: check-config summary"

# ---- fillet: 90 deg between the plates (config/scenarios/fillet-planar-curve.yaml) ----
expect_exit 0 "render fillet" "$bin/seamtrack" render --config "$cfg" \
  --scenario "$src/config/scenarios/fillet-planar-curve.yaml" --out "$work/fi" --frames 3
expect_exit 0 "teach fillet" "$bin/seamtrack" teach --joint fillet --config "$cfg" "$work/fi"/frame-000[0-2].png
cp "$out" "$work/fi.yaml"
expect_line "$work/fi.yaml" "^  type: fillet$" "fillet: the joint type"
expect_line "$work/fi.yaml" "^    deeper: down$" "fillet: the reference mounting found (deeper: down)"
for k in min_angle_deg fillet_max_angle_deg fillet_min_leg_px fillet_max_step_px; do
  expect_line "$work/fi.yaml" "^    $k: [0-9.]+$" "fillet: $k"
done
/usr/bin/python3 - "$(value "$work/fi.yaml" groove_angle_deg)" "$(value "$work/fi.yaml" min_angle_deg)" \
  "$(value "$work/fi.yaml" fillet_max_angle_deg)" "$(value "$work/fi.yaml" fillet_min_leg_px)" \
  "$(value "$work/fi.yaml" fillet_max_step_px)" <<'PY' || fail "fillet: the measured template is not near the scenario"
import sys
groove, lo, hi, leg, step = map(float, sys.argv[1:6])
assert abs(groove - 90) <= 3, f"groove_angle_deg {groove} (scenario: 90)"
assert 5 <= lo < hi <= 179, (lo, hi)
assert leg >= 80, f"fillet_min_leg_px {leg}: the plates cross most of the image"
assert step <= 10, f"fillet_max_step_px {step}: a clean corner has no step"
PY
splice "$work/fi.yaml" "$work/fi-cell.yaml"
expect_exit 0 "the taught fillet block loads" "$bin/seamtrackd" --check-config "$work/fi-cell.yaml"
expect_line "$out" "joint fillet" "fillet: check-config summary"
# One image: a range of one value; the same keys.
expect_exit 0 "teach fillet, one image" "$bin/seamtrack" teach --joint fillet "$work/fi/frame-0000.png"
expect_line "$out" "over 1 image" "fillet, one image: said"
cp "$out" "$work/fi1.yaml"
splice "$work/fi1.yaml" "$work/fi1-cell.yaml"
expect_exit 0 "the one-image fillet block loads" "$bin/seamtrackd" --check-config "$work/fi1-cell.yaml"

# ---- butt (1 mm gap: ~10 px at 0.1 mm/px) and lap (3 mm sheet: ~12.6 px at 4.2 px/mm) ----
for case in "butt butt-straight" "lap lap-spatial-curve"; do
  set -- $case
  expect_exit 0 "render $2" "$bin/seamtrack" render --config "$cfg" --scenario "$src/config/scenarios/$2.yaml" \
    --out "$work/$1" --frames 3
  expect_exit 0 "teach $1" "$bin/seamtrack" teach --joint "$1" --config "$cfg" "$work/$1"/frame-000[0-2].png
  cp "$out" "$work/$1.yaml"
  splice "$work/$1.yaml" "$work/$1-cell.yaml"
  expect_exit 0 "the taught $1 block loads" "$bin/seamtrackd" --check-config "$work/$1-cell.yaml"
done
/usr/bin/python3 - "$(value "$work/butt.yaml" butt_gap_px)" "$(value "$work/butt.yaml" butt_min_gap_px)" \
  "$(value "$work/butt.yaml" butt_max_gap_px)" <<'PY' || fail "butt: the gap is not near the scenario's 1 mm"
import sys
gap, lo, hi = map(float, sys.argv[1:4])
assert 8 <= gap <= 12 and lo < gap < hi, (gap, lo, hi)
PY
grep -q "step from the top sheet to the lower plate 1[0-5]" "$work/lap.yaml" \
  || { fail "lap: the measured step is not near the 3 mm sheet's ~12.6 px"; cat "$work/lap.yaml" >&2; }

# ---- errors ----
# An image without a joint (an all-black frame): exit 1, the image and the reason named; no block.
/usr/bin/python3 - "$work/black.png" <<'PY'
import struct, sys, zlib
w, h = 320, 240
def chunk(t, d): return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
raw = b"".join(b"\x00" + bytes(w) for _ in range(h))
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)) \
    + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
open(sys.argv[1], "wb").write(png)
PY
expect_exit 1 "teach on an image without a joint" "$bin/seamtrack" teach --joint v_groove "$work/vg/frame-0000.png" "$work/black.png"
expect_line "$err" "black.png: no v_groove joint in this image \(.+\)" "no joint: the image and the reason"
[ -s "$out" ] && fail "no joint: a block was printed anyway"
# A fillet frame is no V-groove.
expect_exit 1 "teach v_groove on a fillet frame" "$bin/seamtrack" teach --joint v_groove "$work/fi/frame-0000.png"
expect_line "$err" "frame-0000.png: no v_groove joint" "fillet frame as v_groove: refused"
expect_exit 1 "teach on a missing file" "$bin/seamtrack" teach --joint fillet /nonexistent/frame.png
expect_line "$err" "/nonexistent/frame.png: cannot read image: no such file" "missing file named"
expect_exit 2 "unknown joint" "$bin/seamtrack" teach --joint zigzag "$work/fi/frame-0000.png"
expect_line "$err" "unknown joint type 'zigzag' \(expected one of: v_groove, fillet, lap, butt\)" "unknown joint named"
expect_exit 2 "no --joint" "$bin/seamtrack" teach "$work/fi/frame-0000.png"
expect_exit 2 "no image" "$bin/seamtrack" teach --joint fillet
expect_exit 1 "missing config" "$bin/seamtrack" teach --joint fillet --config /nonexistent.yaml "$work/fi/frame-0000.png"

# ---- a real fillet image (when the data is there) ----
real="$src/../shared/data/real-stripes/test105_4.png"
if [ -f "$real" ]; then
  expect_exit 0 "teach fillet on test105_4.png" "$bin/seamtrack" teach --joint fillet "$real"
  cp "$out" "$work/real.yaml"
  expect_line "$work/real.yaml" "^    fillet_min_leg_px: [0-9]+$" "real fillet: fillet_min_leg_px"
  splice "$work/real.yaml" "$work/real-cell.yaml"
  expect_exit 0 "the real fillet block loads" "$bin/seamtrackd" --check-config "$work/real-cell.yaml"
else
  echo "($real not found: the real image is skipped)"
fi
finish
