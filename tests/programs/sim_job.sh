#!/usr/bin/env bash
# seamtrack sim --job end to end (issue 9): the example stiffened panel put down at an unknown
# placement, localised from its synthetic RGB-D cloud, and three of its welds searched,
# tracked and left with the arc off; plus bad input.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
if "$bin/seamtrack" sim --config "$src/config/sim-cell.yaml" --job /nonexistent.yaml 2>&1 | grep -q "no localisation"; then
  echo "skipped: seamtrack built without Open3D"; exit 0
fi

expect_exit 0 "write panel" "$bin/seamtrack" cloud --write-panel "$work/panel"
timeout 500 "$bin/seamtrack" sim --config "$src/config/sim-cell.yaml" --job "$work/panel/panel.yaml" --welds 3 \
  --seed 1 --json >"$out" 2>"$err"
rc=$?
[ "$rc" -eq 0 ] || { fail "sim --job: exit $rc"; sed 's/^/  stdout: /' "$out" >&2; sed 's/^/  stderr: /' "$err" >&2; }
cp "$out" "$work/job.json"
/usr/bin/python3 - "$work/job.json" <<'PY' || fail "sim --job JSON"
import json, sys
j = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1])
assert j["completed"] is True, j
loc = j["localisation"]
assert loc["status"] == "ok", loc
for k in ("fitness", "rmse_mm", "seconds", "pose_error_mm", "pose_error_deg", "parts"): assert k in loc, k
w = j["welds"]
assert len(w) == 3, w
for i, x in enumerate(w):
    assert x["search"] == "found", x
    assert x["start_error_mm"] < 0.5, x           # the search corrects the localisation's error
    assert x["state"] == "FINISHED", x
    assert x["tracking_error_mm"]["max"] < 0.5, x
    assert x["arc_burn_s"] > 5, x
    assert x["arc_on_at_end"] is False, x
    g = x["weld"]   # where the arc burned along the true seam (issue 21)
    assert set(g) == {"start_gap_mm", "end_gap_mm", "welded_mm"}, g
    assert g["welded_mm"] > 0 and abs(g["start_gap_mm"]) <= 1.0, g
    assert x["arc_off_for_transit"] is (True if i < 2 else None), x
    if i < 2:   # the transit flown by the velocity law, above the whole workpiece
        t = x["transit"]
        assert t["reached"] is True and t["final_error_mm"] < 0.2, t
        assert t["min_clearance_mm"] > 29, t   # crossing 30 mm above the tallest stiffener
    else:
        assert x["transit"] is None, x
assert w[0]["posture_change_at_mm"] is not None and abs(w[0]["posture_change_at_mm"] - 250) < 5, w[0]
assert w[1]["posture_change_at_mm"] is None, w[1]
print("sim --job: localised %.2f mm / %.3f deg off in %.1f s; starts within %s mm; tracking max %s mm; "
      "weld gaps start %s end %s mm" % (
    loc["pose_error_mm"], loc["pose_error_deg"], loc["seconds"],
    max(x["start_error_mm"] for x in w), max(x["tracking_error_mm"]["max"] for x in w),
    [x["weld"]["start_gap_mm"] for x in w], [x["weld"]["end_gap_mm"] for x in w]))
PY

# Bad input: a job that does not exist, a scenario and a job at once, neither.
"$bin/seamtrack" sim --config "$src/config/sim-cell.yaml" --job "$work/nope.yaml" >"$out" 2>"$err"
rc=$?; [ "$rc" -eq 1 ] || [ "$rc" -eq 2 ] || fail "missing job: exit $rc"
expect_line "$err" "nope.yaml" "missing job is named"
expect_exit 2 "scenario and job" "$bin/seamtrack" sim --config "$src/config/sim-cell.yaml" \
  --scenario "$src/config/scenarios/butt-straight.yaml" --job "$work/panel/panel.yaml"
expect_exit 2 "neither" "$bin/seamtrack" sim --config "$src/config/sim-cell.yaml"
expect_line "$err" "--scenario FILE or --job FILE" "neither is explained"
finish
