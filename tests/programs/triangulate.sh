#!/usr/bin/env bash
# seamtrack triangulate: pixel -> camera -> base with the example cell's calibration.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
cfg="$src/config/sim-cell.yaml"
expect_exit 0 "triangulate centre pixel" "$bin/seamtrack" triangulate --config "$cfg" --pixel 768 512 --pose 400 -100 300 180 0 0
/usr/bin/python3 - "$out" <<'PY' || fail "triangulate output"
import json, sys
j = json.loads(open(sys.argv[1]).read())
assert j["ok"] is True and len(j["camera_mm"]) == 3 and len(j["base_mm"]) == 3, j
assert j["camera_mm"][2] > 0, j
PY
expect_nonzero "triangulate with a missing config" "$bin/seamtrack" triangulate --config /nonexistent.yaml --pixel 1 2
expect_nonzero "triangulate with one coordinate" "$bin/seamtrack" triangulate --config "$cfg" --pixel 1
finish
