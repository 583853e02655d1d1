#!/usr/bin/env bash
# seamtrack scan-sim + reconstruct (issue 10): a simulated spatial lap scan reconstructed end to
# end (the JSON shape, the figures against the truth, the SVG, the nominal-path CSV, the text
# output), then bad scan directories and options: exit 2 with a message naming the file and line.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
cfg="$src/config/sim-cell.yaml"
lap="$src/config/scenarios/lap-spatial-curve.yaml"

expect_exit 0 "scan-sim" "$bin/seamtrack" scan-sim --config "$cfg" --scenario "$lap" --out "$work/lap" --noise-px 0.3
expect_line "$out" "simulated scan of .* \(lap joint\): [0-9]+ segments" "scan-sim summary"
[ -f "$work/lap/scan.yaml" ] && [ -f "$work/lap/truth.json" ] && [ -f "$work/lap/segment-000.csv" ] || fail "scan-sim files"

expect_exit 0 "reconstruct --json" "$bin/seamtrack" reconstruct --scan "$work/lap" --config "$cfg" --json \
  --plot "$work/lap.svg" --path "$work/path.csv"
cp "$out" "$work/model.json"
/usr/bin/python3 - "$work/model.json" "$work/path.csv" <<'PY' || fail "reconstruct output"
import csv, json, sys
j = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1])
for k in ("joint", "model", "profiles", "edge_points", "start_mm", "end_mm", "top_start_mm", "top_end_mm", "length_mm",
          "fit_deviation_mm", "curvature_per_mm", "models", "gap_mm", "path", "gap", "truth"):
    assert k in j, k
assert j["joint"] == "lap" and j["model"] == "smoothing_spline", j["joint"]
assert set(j["models"]) == {"smoothing_spline", "bspline"}, j["models"]
assert len(j["start_mm"]) == 3 and len(j["top_end_mm"]) == 3
assert 250 < j["length_mm"] < 350, j["length_mm"]
assert len(j["path"]) > 250 and all(len(p) == 4 for p in j["path"])
assert len(j["gap"]) == len(j["path"])
t = j["truth"]
assert t["seam_mm"]["rms"] <= 0.2, t
assert t["start_mm"] <= 0.4 and t["end_mm"] <= 0.4, t
assert t["top_start_mm"] <= 0.4 and t["top_end_mm"] <= 0.4, t
assert 0.1 < j["gap_mm"]["mean"] < 0.7, j["gap_mm"]
rows = [r for r in csv.reader(l for l in open(sys.argv[2]) if not l.startswith("#"))]
assert rows[0] == ["s_mm", "x_mm", "y_mm", "z_mm", "tx", "ty", "tz", "curvature_per_mm", "gap_mm"], rows[0]
s = [float(r[0]) for r in rows[1:]]
assert len(s) == len(j["path"]) and s[0] == 0 and all(b > a for a, b in zip(s, s[1:])), s[:5]
assert abs(float(rows[1][1]) - j["start_mm"][0]) < 1e-3
PY
grep -q "<svg" "$work/lap.svg" && grep -q "polyline" "$work/lap.svg" || fail "--plot: no SVG written"

# Text output, the B-spline model.
expect_exit 0 "reconstruct text" "$bin/seamtrack" reconstruct --scan "$work/lap" --config "$cfg" --model bspline
expect_line "$out" "^lap joint, bspline model" "text: header"
expect_line "$out" "^start +[0-9.-]+ " "text: start"
expect_line "$out" "against the truth: seam rms 0\.[01]" "text: truth"

# Bad input: exit 2 and a message naming what is wrong.
expect_exit 2 "no such dir" "$bin/seamtrack" reconstruct --scan "$work/nosuch" --config "$cfg"
expect_line "$err" "--scan .*nosuch: no such directory" "no such dir named"
mkdir -p "$work/empty"
expect_exit 2 "no scan.yaml" "$bin/seamtrack" reconstruct --scan "$work/empty" --config "$cfg"
expect_line "$err" "empty/scan.yaml: cannot read" "no scan.yaml named"
# A scan directory whose files point at the good one, with one file changed.
bad() {
  rm -rf "$work/bad"; mkdir -p "$work/bad"
  for f in "$work/lap"/*; do ln -s "$f" "$work/bad/$(basename "$f")"; done
}
bad; rm "$work/bad/segment-000.csv"
sed '5s/^\([0-9]*\),\([0-9]*\),[^,]*,/\1,\2,1.2.3,/' "$work/lap/segment-000.csv" > "$work/bad/segment-000.csv"
expect_exit 2 "malformed number" "$bin/seamtrack" reconstruct --scan "$work/bad" --config "$cfg"
expect_line "$err" "bad/segment-000.csv:5: x_mm: '1.2.3' is not a finite number" "malformed number named"
bad; rm "$work/bad/segment-001.csv"
expect_exit 2 "missing segment file" "$bin/seamtrack" reconstruct --scan "$work/bad" --config "$cfg"
expect_line "$err" "segment file .*bad/segment-001.csv: cannot read" "missing file named"
bad; rm "$work/bad/scan.yaml"
sed '0,/profiles: [0-9]*/s//profiles: many/' "$work/lap/scan.yaml" > "$work/bad/scan.yaml"
expect_exit 2 "bad profile count" "$bin/seamtrack" reconstruct --scan "$work/bad" --config "$cfg"
expect_line "$err" "bad/scan.yaml:[0-9]+: segments\[0\]\.profiles: 'many' is not a finite number" "bad count named"
expect_exit 2 "unknown model" "$bin/seamtrack" reconstruct --scan "$work/lap" --config "$cfg" --model nurbs
expect_line "$err" "unknown curve model 'nurbs'" "unknown model named"
expect_exit 2 "bad p" "$bin/seamtrack" reconstruct --scan "$work/lap" --config "$cfg" --p 0
expect_line "$err" "smoothing parameter must lie in \(0, 1\]" "bad p named"
expect_exit 1 "missing config" "$bin/seamtrack" reconstruct --scan "$work/lap" --config /nonexistent.yaml
expect_exit 2 "scan-sim: fillet" "$bin/seamtrack" scan-sim --config "$cfg" --scenario "$src/config/scenarios/fillet-planar-curve.yaml" --out "$work/f"
expect_line "$err" "lap and v_groove joints only" "scan-sim fillet named"
finish
