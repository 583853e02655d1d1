#!/usr/bin/env bash
# seamtrack render: PNG frames in order, one truth line per frame, clear errors.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
cfg="$src/config/sim-cell.yaml"
for scen in "$src"/config/scenarios/*.yaml; do
  name=$(basename "$scen" .yaml)
  expect_exit 0 "render $name" "$bin/seamtrack" render --config "$cfg" --scenario "$scen" --out "$work/$name" --frames 4
  [ "$(ls "$work/$name"/frame-*.png 2>/dev/null | wc -l)" -eq 4 ] || fail "render $name: not 4 PNGs"
  /usr/bin/python3 - "$work/$name" <<'PY' || fail "render $name: truth.jsonl"
import json, os, sys
d = sys.argv[1]
lines = [json.loads(l) for l in open(os.path.join(d, "truth.jsonl"))]
assert len(lines) == 4, len(lines)
files = sorted(f for f in os.listdir(d) if f.endswith(".png"))
assert [l["file"] for l in lines] == files, (files, [l["file"] for l in lines])
for i, l in enumerate(lines):
    assert l["frame"] == i and isinstance(l["t_s"], float), l
    assert len(l["seam_px"]) == 2 and len(l["seam_base_mm"]) == 3, l
    assert isinstance(l["features_px"], dict) and l["features_px"], l
    assert isinstance(l["corrupt"], bool), l
    assert l["visible"] is True, l
    assert l["t_s"] > lines[i - 1]["t_s"] or i == 0
PY
done
# The PNG is 8-bit mono at the camera's resolution.
/usr/bin/python3 - "$work/butt-straight/frame-0000.png" <<'PY' || fail "PNG header"
import struct, sys
b = open(sys.argv[1], "rb").read(33)
assert b[:8] == b"\x89PNG\r\n\x1a\n"
w, h, depth, color = struct.unpack(">IIBB", b[16:26])
assert (w, h, depth, color) == (1536, 1024, 8, 0), (w, h, depth, color)
PY
# Bad input: a broken scenario is exit 2 with file:line: key: message; a missing one exit 1.
printf 'seed: 1\nworkpiece:\n  joint: zigzag\n  seam:\n    points_mm: [[0, 0, 0]]\n' > "$work/bad.yaml"
expect_exit 2 "bad scenario" "$bin/seamtrack" render --config "$cfg" --scenario "$work/bad.yaml" --out "$work/x"
expect_line "$err" "^$work/bad.yaml:3: workpiece\.joint: " "bad joint reported with its line"
expect_exit 1 "missing scenario" "$bin/seamtrack" render --config "$cfg" --scenario /nonexistent.yaml --out "$work/x"
expect_exit 2 "zero frames" "$bin/seamtrack" render --config "$cfg" --scenario "$src/config/scenarios/butt-straight.yaml" --out "$work/x" --frames 0
finish
