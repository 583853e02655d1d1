#!/usr/bin/env bash
# The real laser-stripe images (../shared/data/real-stripes) through `seamtrack extract` as a
# new user runs it (no cell config, each image an independent first frame): every image with
# every joint model gives one JSON line, never a crash, the stripe found in each; and every
# image's labelled joint (tests/data/real-stripes-labels.json, labelled by eye) is answered
# within the label's tolerance or refused with a reason, "refuse" labels refused, none wrong,
# at least 11 of the 13 answered. Without the data: a failure when CI=true, a loud skip else.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
dir="${SEAMTRACK_REAL_STRIPES:-$src/../shared/data/real-stripes}"
if [ ! -d "$dir" ]; then
  if [ "${CI:-}" = "true" ]; then echo "FAIL: CI=true and $dir is missing" >&2; exit 1; fi
  echo "*** no $dir: the real-image test is SKIPPED ***" >&2; exit 0
fi
for joint in v_groove fillet lap butt; do
  expect_exit 0 "extract $joint" "$bin/seamtrack" extract --joint "$joint" --draw "$work/$joint" "$dir"/*.png
  cp "$out" "$work/$joint.jsonl"
done
/usr/bin/python3 - "$work" "$dir" "$src/tests/data/real-stripes-labels.json" <<'PY' || fail "real images"
import glob, json, math, os, sys
work, d, labels = sys.argv[1], sys.argv[2], sys.argv[3]
images = sorted(os.path.basename(p) for p in glob.glob(os.path.join(d, "*.png")))
res = {}
for joint in ("v_groove", "fillet", "lap", "butt"):
    lines = [json.loads(l) for l in open(os.path.join(work, joint + ".jsonl"))]
    assert sorted(os.path.basename(l["file"]) for l in lines) == images, joint
    for l in lines:
        assert isinstance(l["valid"], bool) and (l["valid"] or l["reason"]), l
        assert l["stripe_columns"] > 300, ("stripe not found", l)  # every image shows a stripe
        assert isinstance(l["candidates"], int), l
        res[(os.path.basename(l["file"]), joint)] = l
    assert len(glob.glob(os.path.join(work, joint, "*.png"))) == len(images), joint
right = wrong = 0
for name, lab in json.load(open(labels))["images"].items():
    l = res[(name, lab["joint"])]
    if lab.get("refuse"):
        if l["valid"]:
            wrong += 1; print("WRONG: %s shows no single seam, answered %s" % (name, l["seam_px"]))
        continue
    if not l["valid"]:
        print("%s (%s): refused, %s" % (name, lab["joint"], l["reason"])); continue
    e = math.hypot(l["seam_px"][0] - lab["seam_px"][0], l["seam_px"][1] - lab["seam_px"][1])
    if e <= lab["tol_px"]:
        right += 1
    else:
        wrong += 1; print("WRONG: %s (%s) answered %s, %.1f px from the label %s" % (name, lab["joint"], l["seam_px"], e, lab["seam_px"]))
print("real images: %d answered within the label, %d wrong" % (right, wrong))
assert wrong == 0 and right >= 11
PY
finish
