#!/usr/bin/env bash
# seamtrack grab: N PNG frames and frames.csv from the simulated cell and from Aravis's Fake
# camera (no network: camera.aravis.interfaces fake); clear errors otherwise.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"

check_grab() {  # check_grab DIR N W H NAME
  /usr/bin/python3 - "$@" <<'PY' || fail "$5: frames.csv / PNGs"
import csv, os, struct, sys
d, n, w, h = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
rows = list(csv.DictReader(open(os.path.join(d, "frames.csv"))))
ok = [r for r in rows if r["status"] == "ok"]
assert len(ok) == n, (len(ok), rows)
pngs = sorted(f for f in os.listdir(d) if f.endswith(".png"))
assert [r["file"] for r in ok] == pngs, (pngs, ok)
seq = [int(r["sequence"]) for r in ok]
t = [float(r["t_s"]) for r in ok]
assert all(b > a for a, b in zip(seq, seq[1:])), seq
assert all(b > a for a, b in zip(t, t[1:])), t
for f in pngs:
    b = open(os.path.join(d, f), "rb").read(33)
    assert b[:8] == b"\x89PNG\r\n\x1a\n", f
    assert struct.unpack(">IIBB", b[16:26]) == (w, h, 8, 0), (f, struct.unpack(">IIBB", b[16:26]))
PY
}

# The simulated cell (config/sim-cell.yaml: camera sim; its robot stands still).
scen="$src/config/scenarios/v-groove-straight.yaml"
expect_exit 0 "grab sim" "$bin/seamtrack" grab --config "$src/config/sim-cell.yaml" --scenario "$scen" --frames 3 \
  --out "$work/sim"
expect_line "$out" "^saved 3 of 3 frames" "grab sim summary"
check_grab "$work/sim" 3 1536 1024 "grab sim"  # no camera.roi: the full sensor

# Timeouts are counted and said (a scripted camera stall), a disconnect ends the grab.
sed 's/^faults: \[\]/faults:\n  - {at_s: 0.2, type: camera_stall, duration_s: 0.5}/' "$scen" > "$work/stall.yaml"
expect_exit 0 "grab through a stall" "$bin/seamtrack" grab --config "$src/config/sim-cell.yaml" \
  --scenario "$work/stall.yaml" --frames 12 --out "$work/stall"
expect_line "$err" "^seamtrack grab: [0-9]+ timeout\(s\) of camera.frame_timeout_ms = [0-9]+ ms \(last: sim camera: no frame" \
  "stall timeouts reported"
expect_line "$work/stall/frames.csv" "^,[0-9]+,[0-9.]+,timeout$" "timeouts in frames.csv"
sed 's/^faults: \[\]/faults:\n  - {at_s: 0.1, type: camera_disconnect}/' "$scen" > "$work/gone.yaml"
expect_exit 1 "grab of a disconnecting camera" "$bin/seamtrack" grab --config "$src/config/sim-cell.yaml" \
  --scenario "$work/gone.yaml" --frames 50 --out "$work/gone"
expect_line "$err" "stopped: the camera is gone" "disconnect reported"

# Aravis's Fake camera with a ROI.
expect_exit 0 "grab fake" "$bin/seamtrack" grab --config "$src/tests/programs/grab-fake-cell.yaml" --frames 5 --out "$work/fake"
expect_line "$out" "^saved 5 of 5 frames \(320x96, camera aravis\)" "grab fake summary"
check_grab "$work/fake" 5 320 96 "grab fake"

# Errors: a config that does not load (exit 2), a camera that does not open (exit 1).
expect_exit 1 "sim without scenario" "$bin/seamtrack" grab --config "$src/config/sim-cell.yaml" --frames 1 --out "$work/x"
expect_line "$err" "camera\.sim\.scenario: the simulated cell needs a scenario file" "sim without scenario reported"
expect_exit 2 "scenario with a real camera" "$bin/seamtrack" grab --config "$src/tests/programs/grab-fake-cell.yaml" \
  --scenario "$scen" --frames 1 --out "$work/x"
printf 'cell:\n  name: x\n' > "$work/bad.yaml"
expect_exit 2 "bad config" "$bin/seamtrack" grab --config "$work/bad.yaml" --frames 1 --out "$work/x"
expect_line "$err" "camera: missing required key" "bad config reported"
expect_exit 1 "missing config" "$bin/seamtrack" grab --config /nonexistent.yaml --frames 1 --out "$work/x"
sed 's/device_id: Fake_1/device_id: NoSuchCamera-1/' "$src/tests/programs/grab-fake-cell.yaml" > "$work/nocam.yaml"
expect_exit 1 "no such camera" "$bin/seamtrack" grab --config "$work/nocam.yaml" --frames 1 --out "$work/x"
expect_line "$err" "camera does not open: camera.aravis: camera 'NoSuchCamera-1' not found" "no such camera reported"
sed 's/backend: aravis/backend: v4l2\n  v4l2: {device: \/dev\/video97}/; /aravis:/,/pixel_format/d' \
  "$src/tests/programs/grab-fake-cell.yaml" > "$work/v4l2.yaml"
expect_exit 1 "no video device" "$bin/seamtrack" grab --config "$work/v4l2.yaml" --frames 1 --out "$work/x"
expect_line "$err" "camera\.v4l2: /dev/video97: no such device" "no video device reported"
expect_exit 2 "zero frames" "$bin/seamtrack" grab --config "$src/tests/programs/grab-fake-cell.yaml" --frames 0 --out "$work/x"
finish
