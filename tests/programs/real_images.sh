#!/usr/bin/env bash
# The real laser-stripe images (../shared/data/real-stripes, when present): every image is
# processed with every joint model, one JSON line each, never a crash, the stripe found in
# each; the joints docs/extraction.md names are found (what was checked by eye there).
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
dir="$src/../shared/data/real-stripes"
if [ ! -d "$dir" ]; then echo "no $dir: skipped"; exit 0; fi
for joint in v_groove fillet lap butt; do
  expect_exit 0 "extract $joint" "$bin/seamtrack" extract --joint "$joint" --draw "$work/$joint" "$dir"/*.png
  cp "$out" "$work/$joint.jsonl"
done
SRC="$src" /usr/bin/python3 - "$work" "$dir" <<'PY' || fail "real images"
import glob, json, os, sys
work, d = sys.argv[1], sys.argv[2]
images = sorted(os.path.basename(p) for p in glob.glob(os.path.join(d, "*.png")))
res = {}
for joint in ("v_groove", "fillet", "lap", "butt"):
    lines = [json.loads(l) for l in open(os.path.join(work, joint + ".jsonl"))]
    assert sorted(os.path.basename(l["file"]) for l in lines) == images, joint
    for l in lines:
        assert isinstance(l["valid"], bool) and (l["valid"] or l["reason"]), l
        assert l["stripe_columns"] > 300, ("stripe not found", l)  # every image shows a stripe
        res[(os.path.basename(l["file"]), joint)] = l
    assert len(glob.glob(os.path.join(work, joint, "*.png"))) == len(images), joint
# What the extractor finds, as checked by eye (docs/extraction.md, "Real images").
expected = json.load(open(os.path.join(os.environ["SRC"], "tests/programs/real_images.json")))
for name, joints in expected.items():
    for joint, seam in joints.items():
        l = res[(name, joint)]
        assert l["valid"], (name, joint, l)
        du, dv = l["seam_px"][0] - seam[0], l["seam_px"][1] - seam[1]
        assert du * du + dv * dv < 25, (name, joint, l["seam_px"], seam)
PY
finish
