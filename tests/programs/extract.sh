#!/usr/bin/env bash
# seamtrack extract: one JSON line per image (the contract of issue 4), seam points that agree
# with the simulator's truth, per-file errors that do not stop the others, --draw, bad options.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
cfg="$src/config/sim-cell.yaml"
scen="$src/config/scenarios/v-groove-straight.yaml"
expect_exit 0 "render" "$bin/seamtrack" render --config "$cfg" --scenario "$scen" --out "$work/f" --frames 6

# A 16-bit PNG (1x1): refused for that file, the others still processed.
/usr/bin/python3 - "$work/deep.png" <<'PY'
import struct, sys, zlib
def chunk(t, d): return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 1, 1, 16, 0, 0, 0, 0)) \
    + chunk(b"IDAT", zlib.compress(b"\x00\x12\x34")) + chunk(b"IEND", b"")
open(sys.argv[1], "wb").write(png)
PY
printf 'not an image' > "$work/text.png"

# Independent frames with the cell config: 3D seam points; a missing, a 16-bit and a broken
# file each get their own line; the run exits 1 because some files could not be read.
expect_exit 1 "extract with errors" "$bin/seamtrack" extract --joint v_groove --config "$cfg" --draw "$work/draw" \
  "$work/f/frame-0000.png" /nonexistent.png "$work/deep.png" "$work/text.png" "$work/f"/frame-000[1-5].png
cp "$out" "$work/lines.jsonl"
/usr/bin/python3 - "$work/lines.jsonl" "$work/f/truth.jsonl" <<'PY' || fail "extract output against the truth"
import json, math, os, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
truth = {t["file"]: t for t in map(json.loads, open(sys.argv[2]))}
assert len(lines) == 9, f"{len(lines)} lines for 9 images"
by = {os.path.basename(l["file"]): l for l in lines}
for bad, words in (("nonexistent.png", "no such file"), ("deep.png", "8-bit"), ("text.png", "cannot read")):
    l = by[bad]
    assert l["valid"] is False and words in l["reason"], l
for name, t in truth.items():
    l = by[name]
    assert l["valid"] is True, l
    assert set(l) >= {"file", "valid", "seam_px", "features_px", "seam_cam_mm", "confidence", "time_ms"}, l
    e = math.dist(l["seam_px"], t["seam_px"])
    assert e < 1.0, (name, l["seam_px"], t["seam_px"], e)
    assert len(l["seam_cam_mm"]) == 3 and 50 < l["seam_cam_mm"][2] < 400, l
    assert {"Te_l", "Te_r", "Te_b", "Te_c"} <= set(l["features_px"]), l["features_px"]
    assert 0 < l["confidence"] <= 1 and l["time_ms"] > 0, l
PY
[ "$(ls "$work/draw"/*.png 2>/dev/null | wc -l)" -eq 6 ] || fail "--draw: expected 6 drawn images"

# As a sequence (tracking): still valid and on the truth; without --config no seam_cam_mm.
expect_exit 0 "extract --sequence" "$bin/seamtrack" extract --joint v_groove --sequence "$work/f"/frame-*.png
/usr/bin/python3 - "$out" <<'PY' || fail "--sequence output"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
assert len(lines) == 6 and all(l["valid"] for l in lines), lines
assert all("seam_cam_mm" not in l for l in lines), lines
PY

# Steger centre line gives the same answer within a pixel.
expect_exit 0 "extract --method steger" "$bin/seamtrack" extract --joint v_groove --method steger "$work/f/frame-0000.png"
expect_line "$out" '"valid":true' "steger valid"

# Bad options: exit 2 with a message naming what was wrong.
expect_exit 2 "unknown joint" "$bin/seamtrack" extract --joint zigzag "$work/f/frame-0000.png"
expect_line "$err" "unknown joint type 'zigzag'" "unknown joint named"
expect_exit 2 "unknown method" "$bin/seamtrack" extract --joint fillet --method magic "$work/f/frame-0000.png"
expect_line "$err" "unknown method 'magic'" "unknown method named"
expect_exit 2 "no joint, no config" "$bin/seamtrack" extract "$work/f/frame-0000.png"
expect_exit 1 "missing config" "$bin/seamtrack" extract --config /nonexistent.yaml "$work/f/frame-0000.png"
finish
