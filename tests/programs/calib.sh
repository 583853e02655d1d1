#!/usr/bin/env bash
# seamtrack calib (issue 8): a calibration set rendered with known truth (pixel noise and robot
# pose noise on), every step run on it as a technician would, the recovered values against the
# truth within the issue's bounds, the YAML dropped into the cell config, and bad inputs that
# exit 2 naming what is wrong.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
cfg="$src/config/sim-cell.yaml"
st="$bin/seamtrack"
set_dir="$work/set"
board=(--board 9x6 --square-mm 7)

expect_exit 0 "calib render" "$st" calib render --config "$cfg" --out "$set_dir"
expect_line "$out" "camera/ +15 board views" "render: camera views"
for f in truth.yaml truth.json handeye/poses.txt camera/board-00.png plane/pair-00-board.png plane/pair-00-laser.png \
         handeye/pose-00.png check/check-00-laser.png; do
  [ -s "$set_dir/$f" ] || fail "render: $f missing"
done

# A frame with no board in it among the camera images: rejected and listed, the rest used.
/usr/bin/python3 - "$set_dir/camera/board-99.png" <<'PY'
import struct, sys, zlib
w, h = 1536, 1024
def chunk(t, d): return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
raw = b"".join(b"\x00" + bytes([90]) * w for _ in range(h))
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)) \
    + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
open(sys.argv[1], "wb").write(png)
PY

# The four steps, each reading the previous one's YAML.
expect_exit 0 "calib camera" "$st" calib camera --images "$set_dir/camera" "${board[@]}" \
  --out "$work/camera.yaml" --report "$work/camera.json"
cp "$out" "$work/camera.txt"
expect_line "$work/camera.txt" "^rejected \(1\)" "camera: rejected images counted"
expect_line "$work/camera.txt" "board-99.png: board of 9x6 inner corners not found" "camera: rejected image named"
expect_line "$work/camera.txt" "^reprojection error: 0\.[0-9]+ px RMS over 15 views" "camera: reprojection error"
expect_line "$work/camera.txt" "^  board-03.png +yes +yes +0\.[0-9]+" "camera: per-image error"
expect_line "$work/camera.txt" "^coverage: " "camera: coverage"
expect_exit 0 "calib plane" "$st" calib plane --intrinsics "$work/camera.yaml" --images "$set_dir/plane" "${board[@]}" \
  --out "$work/plane.yaml" --report "$work/plane.json"
expect_line "$out" "^fit: RMS 0\.0[0-9]+ mm" "plane: RMS"
expect_line "$out" "^poses: .* mm from the camera, tilt" "plane: spread of the poses"
expect_exit 0 "calib handeye" "$st" calib handeye --intrinsics "$work/plane.yaml" --poses "$set_dir/handeye/poses.txt" \
  --images "$set_dir/handeye" "${board[@]}" --out "$work/handeye.yaml" --report "$work/handeye.json"
expect_line "$out" "^refined \(LM\): +translation mean 0\.[0-9]+ mm" "handeye: mean errors"
expect_line "$out" "<- chosen" "handeye: methods"
expect_exit 0 "calib check" "$st" calib check --calibration "$work/handeye.yaml" --images "$set_dir/check" "${board[@]}" \
  --report "$work/check.json" --max-mean-error-mm 0.05
expect_line "$out" "^squares: 24, mean \|e\| 0\.0[0-9]+ mm, mean e [-+]0\.[0-9]+ mm, range " "check: mean and range"
cp "$out" "$work/check.txt"

/usr/bin/python3 - "$work" "$set_dir/truth.json" <<'PY' || fail "recovered calibration against the truth"
import json, math, os, sys
work, truth = sys.argv[1], json.load(open(sys.argv[2]))
rep = {s: json.load(open(os.path.join(work, s + ".json"))) for s in ("camera", "plane", "handeye", "check")}
def rot(rpy):
    rx, ry, rz = (math.radians(a) for a in rpy)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    return [[cz*cy, cz*sy*sx - sz*cx, cz*sy*cx + sz*sx], [sz*cy, sz*sy*sx + cz*cx, sz*sy*cx - cz*sx], [-sy, cy*sx, cy*cx]]
def angle_deg(a, b):
    tr = sum(a[k][i] * b[k][i] for i in range(3) for k in range(3))
    return math.degrees(math.acos(max(-1.0, min(1.0, (tr - 1) / 2))))
k, t = rep["camera"]["intrinsics"], truth["intrinsics"]
figures = {}
for f in ("fx_px", "fy_px"):
    figures[f] = abs(k[f] / t[f] - 1) * 100
    assert figures[f] < 0.5, (f, k[f], t[f])
for c in ("cx_px", "cy_px"):
    figures[c] = abs(k[c] - t[c])
    assert figures[c] < 1.0, (c, k[c], t[c])
assert rep["camera"]["used_views"] == 15 and len(rep["camera"]["rejected"]) == 1, rep["camera"]["rejected"]
p, tp = rep["plane"]["laser_plane"], truth["laser_plane"]
dot = p["a"] * tp["a"] + p["b"] * tp["b"] + p["c"] * tp["c"]
figures["plane_deg"] = math.degrees(math.acos(min(1.0, dot)))
figures["plane_d_mm"] = abs(p["d_mm"] - tp["d_mm"])
assert figures["plane_deg"] < 0.1 and figures["plane_d_mm"] < 0.05, figures
x, tx = rep["handeye"]["tool_T_camera"], truth["tool_T_camera"]
figures["handeye_mm"] = math.dist(x["xyz_mm"], tx["xyz_mm"])
figures["handeye_deg"] = angle_deg(rot(x["rpy_deg"]), rot(tx["rpy_deg"]))
assert figures["handeye_mm"] < 0.2 and figures["handeye_deg"] < 0.05, figures
assert rep["handeye"]["after"]["mean_t_mm"] < 0.2, rep["handeye"]["after"]
figures["check_mean_mm"] = rep["check"]["mean_abs_error_mm"]
assert figures["check_mean_mm"] <= 0.05 and len(rep["check"]["squares"]) == 24, rep["check"]
print(" ".join(f"{k} {v:.4f}" for k, v in figures.items()))
PY

# The last step's YAML is a complete calibration section: it drops into the cell config.
/usr/bin/python3 - "$cfg" "$work/handeye.yaml" "$work/cell.yaml" <<'PY'
import sys
cell, cal, out = (open(sys.argv[1]).read(), open(sys.argv[2]).read(), sys.argv[3])
a, b = cell.index("\ncalibration:\n"), cell.index("\njoint:\n")
open(out, "w").write(cell[:a + 1] + cal + cell[b:])
PY
expect_exit 0 "spliced cell config" "$st" check-config "$work/cell.yaml"
for step in camera plane handeye; do
  expect_line "$work/$step.yaml" "^calibration:" "$step.yaml has a calibration section"
done
expect_line "$work/handeye.yaml" "^    tool_T_camera:" "handeye.yaml: tool_T_camera"
expect_line "$work/handeye.yaml" "^  laser_plane:" "handeye.yaml: copies the plane"

# A sensor fixed in the cell (board on the tool): AX = ZB, base_T_camera.
expect_exit 0 "calib render --mount fixed" "$st" calib render --config "$cfg" --out "$work/fixed" --mount fixed \
  --views 1 --pairs 1 --checks 1 --poses 10
expect_exit 0 "calib handeye --mount fixed" "$st" calib handeye --mount fixed --intrinsics "$work/fixed/truth.yaml" \
  --poses "$work/fixed/handeye/poses.txt" --images "$work/fixed/handeye" "${board[@]}" --report "$work/fixed.json"
expect_line "$out" "^#   base_T_camera.xyz_mm: " "fixed: base_T_camera written"
/usr/bin/python3 - "$work/fixed.json" "$work/fixed/truth.json" <<'PY' || fail "fixed sensor against the truth"
import json, math, sys
r, t = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
def rot(rpy):
    rx, ry, rz = (math.radians(a) for a in rpy)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    return [[cz*cy, cz*sy*sx - sz*cx, cz*sy*cx + sz*sx], [sz*cy, sz*sy*sx + cz*cx, sz*sy*cx - cz*sx], [-sy, cy*sx, cy*cx]]
a, b = rot(r["base_T_camera"]["rpy_deg"]), rot(t["base_T_camera"]["rpy_deg"])
tr = sum(a[k][i] * b[k][i] for i in range(3) for k in range(3))
e_mm = math.dist(r["base_T_camera"]["xyz_mm"], t["base_T_camera"]["xyz_mm"])
e_deg = math.degrees(math.acos(max(-1.0, min(1.0, (tr - 1) / 2))))
assert e_mm < 0.2 and e_deg < 0.05, (e_mm, e_deg)
print(f"fixed_mm {e_mm:.4f} fixed_deg {e_deg:.4f}")
PY

# Bad inputs: exit 2 with a message naming what is wrong.
expect_exit 2 "missing folder" "$st" calib camera --images "$work/nosuch" "${board[@]}"
expect_line "$err" "--images .*/nosuch: no such folder" "missing folder named"
expect_exit 2 "malformed board" "$st" calib camera --images "$set_dir/camera" --board 9by6 --square-mm 7
expect_line "$err" "--board '9by6'" "malformed board named"
mkdir -p "$work/few" && cp "$set_dir"/camera/board-0[0-2].png "$work/few/"
expect_exit 2 "too few images" "$st" calib camera --images "$work/few" "${board[@]}"
expect_line "$err" "need at least 6" "too few images explained"
expect_exit 2 "wrong board size" "$st" calib camera --images "$work/few" --board 8x6 --square-mm 7 --min-views 3
expect_line "$err" "no image shows a board of 8x6 inner corners: check --board" "wrong board size explained"
printf 'not an image' > "$work/few/board-03.png"
expect_exit 2 "unreadable image" "$st" calib camera --images "$work/few" "${board[@]}"
expect_line "$err" "board-03.png: cannot read image" "unreadable image named"
awk '/^#/ {print; next} {if (!r) r = $5 " " $6 " " $7; print $1, $2, $3, $4, r}' "$set_dir/handeye/poses.txt" \
  > "$work/degenerate.txt"
expect_exit 2 "degenerate poses" "$st" calib handeye --intrinsics "$work/plane.yaml" --poses "$work/degenerate.txt" \
  --images "$set_dir/handeye" "${board[@]}"
expect_line "$err" "degenerate robot poses" "degenerate poses explained"
printf 'pose-00.png 1 2 3 4 5\n' > "$work/short.txt"
expect_exit 2 "bad poses line" "$st" calib handeye --intrinsics "$work/plane.yaml" --poses "$work/short.txt" \
  --images "$set_dir/handeye" "${board[@]}"
expect_line "$err" "short.txt:1: expected IMAGE X Y Z RX RY RZ \(7 fields\), got 6" "bad poses line located"
printf 'pose-77.png 1 2 3 4 5 6\n' > "$work/noimg.txt"
expect_exit 2 "pose of a missing image" "$st" calib handeye --intrinsics "$work/plane.yaml" --poses "$work/noimg.txt" \
  --images "$set_dir/handeye" "${board[@]}"
expect_line "$err" "noimg.txt:1: pose-77.png: no such image" "missing pose image named"
mkdir -p "$work/unpaired" && cp "$set_dir/plane/pair-00-board.png" "$work/unpaired/"
expect_exit 2 "unpaired plane image" "$st" calib plane --intrinsics "$work/camera.yaml" --images "$work/unpaired" "${board[@]}"
expect_line "$err" "pair-00-board.png has no pair-00-laser image" "unpaired image named"
expect_exit 2 "plane without intrinsics" "$st" calib plane --intrinsics "$set_dir/truth.json" --images "$set_dir/plane" "${board[@]}"
expect_line "$err" "truth.json: no 'calibration:' mapping" "file without a calibration section named"
expect_exit 2 "check without a plane" "$st" calib check --calibration "$work/camera.yaml" --images "$set_dir/check" "${board[@]}"
expect_line "$err" "no calibration.laser_plane" "check without a plane explained"
expect_exit 2 "unknown mount" "$st" calib handeye --mount ceiling --intrinsics "$work/plane.yaml" \
  --poses "$set_dir/handeye/poses.txt" --images "$set_dir/handeye" "${board[@]}"
expect_line "$err" "unknown mount 'ceiling'" "unknown mount named"
expect_exit 2 "unknown step" "$st" calib nosuch
expect_exit 1 "missing intrinsics file" "$st" calib plane --intrinsics /nonexistent.yaml --images "$set_dir/plane" "${board[@]}"
expect_line "$err" "/nonexistent.yaml: cannot read the file" "missing intrinsics file named"
finish
