#!/usr/bin/env bash
# `make demo`'s script (scripts/demo.sh) at CI size, on a coarse default object made by
# `canomap turtle`: every stage's output is checked, then the demo runs again and resumes
# (every fit stage "done earlier", the same summary), and bad inputs fail with one line.
set -euo pipefail
CANOMAP=$(realpath "$1") PYTHON=$2 SRC=$(realpath "$3") OUT=$(realpath -m "$4")
rm -rf "$OUT" && mkdir -p "$OUT"
fail() { echo "FAIL: $*" >&2; exit 1; }
BUILD=$(dirname "$(dirname "$CANOMAP")")

"$CANOMAP" turtle -o "$OUT/turtle" --alpha 0.006 --texture-size 512 > /dev/null
run_demo() {
  OBJECT="$OUT/turtle/turtle.glb" PARTS="$OUT/turtle/parts.json" OUT="$OUT/demo" PYTHON="$PYTHON" DEMO_MINUTES=1.5 DEMO_VERTICES=1200 \
    DEMO_RESOLUTION=160x120 DEMO_HELDOUT=3 DEMO_FIT_FLAGS="--input 160x120" bash "$SRC/scripts/demo.sh" "$BUILD"
}
run_demo > "$OUT/first.log" 2>&1 || { tail -30 "$OUT/first.log"; fail "the demo failed"; }
FIT=$OUT/demo/turtle

# fit: every stage done and timed; the budget was kept (with slack for in-flight frames and eval).
"$PYTHON" - "$FIT" <<'PY' || fail "fit.json"
import json, sys
d = json.load(open(sys.argv[1] + "/fit.json"))
stages = ["prepare", "parts", "heldout", "render", "train", "export", "eval"]
for s in stages:
    assert d["stages"][s]["done"], s
    assert d["stages"][s]["seconds"] >= 0, s
total = sum(d["stages"][s]["seconds"] for s in stages)
assert total < 60 * d["minutes"] + 90, total
assert d["stages"]["heldout"]["frames"] == 3, d["stages"]["heldout"]
assert d["stages"]["render"]["frames"] >= 1, d["stages"]["render"]
assert d["stages"]["train"]["steps"] >= 1, d["stages"]["train"]
s = d["summary"]
assert s["heldout_images"] == 3 and s["heldout_targets"] >= 3, s
for k in ["m1", "adds_rigid", "mssd", "mspd"]:
    assert 0 <= s[k] <= 1, (k, s[k])
PY
# prepare + parts: the bundle reads back, the parts given as points of the scan became geodesic
# balls that NumPy recomputes from geodesics.npy.
"$CANOMAP" info "$FIT/object" --verify > /dev/null || fail "bundle"
"$PYTHON" - "$FIT/object/parts.json" <<'PY' || fail "parts"
import json, sys
d = json.load(open(sys.argv[1]))
names = [p["name"] for p in d["parts"]]
assert names == ["back", "belly", "head", "left_hand", "right_hand", "left_foot", "right_foot"], names
assert all(p["vertices"] and p["seed_vertices"] for p in d["parts"])
PY
"$PYTHON" "$SRC/tests/parts/check_parts.py" "$FIT/object" "$FIT/object/parts.json" > /dev/null || fail "parts: NumPy's geodesic balls differ"
# generate: both datasets pass annotate --check.
for d in heldout data; do "$CANOMAP" annotate "$FIT/$d" --check -q > /dev/null || fail "annotate --check $d"; done
# train, export, eval.
for f in run/curves.png run/val_canonical_map.png model.cmap model.onnx eval/report.md summary.md; do
  [ -s "$FIT/$f" ] || fail "missing $f"
done
grep -q "Grasps, simulated" "$FIT/eval/report.md" || fail "eval ran without --grasp"
grep -q "| held-out targets | M1" "$FIT/summary.md" || fail "summary table"
# infer: one JSON per held-out frame, a BOP19 CSV, an overlay each.
[ "$(ls "$OUT/demo/infer"/*.json | wc -l)" -eq 3 ] || fail "infer: expected 3 JSON files"
[ -s "$OUT/demo/infer/results.csv" ] || fail "infer: results.csv"
[ "$(ls "$OUT/demo/infer/viz"/*.png | wc -l)" -ge 3 ] || fail "infer: overlays"
[ -s "$OUT/demo/parts.png" ] || fail "parts.png"
# grasp: when the tiny model found the object, the grasp files; otherwise the demo says so.
if [ -d "$OUT/demo/grasp" ]; then
  [ -s "$OUT/demo/grasp/grasp.json" ] || grep -q "no grasp on this frame" "$OUT/first.log" || fail "grasp"
else
  # a refused plan writes nothing (the error says why), and the demo says so
  grep -q -e "found in no held-out frame" -e "no grasp on this frame" "$OUT/first.log" || fail "no grasp folder and no reason"
fi
grep -q "== summary" "$OUT/first.log" || fail "no summary"

# Again: the fit resumes with nothing to do and prints the same table.
run_demo > "$OUT/second.log" 2>&1 || { tail -30 "$OUT/second.log"; fail "the second demo failed"; }
[ "$(grep -c "done earlier" "$OUT/second.log")" -eq 7 ] || fail "the second run redid a stage"
diff <(sed -n '/== summary/,/^pictures/p' "$OUT/first.log") <(sed -n '/== summary/,/^pictures/p' "$OUT/second.log") > /dev/null || fail "the summaries differ"

# Bad inputs: one line, non-zero exit, nothing half-written.
if OBJECT="$OUT/none.glb" OUT="$OUT/bad" bash "$SRC/scripts/demo.sh" "$BUILD" > "$OUT/bad.log" 2>&1; then fail "a missing OBJECT passed"; fi
grep -q "OBJECT=.*no such file" "$OUT/bad.log" || fail "missing OBJECT: $(cat "$OUT/bad.log")"
if "$CANOMAP" fit "$OUT/turtle/turtle.glb" -o "$FIT" --minutes 1.5 > "$OUT/bad2.log" 2>&1; then fail "fit into an existing fit passed"; fi
grep -q "pass --resume" "$OUT/bad2.log" || fail "existing fit: $(cat "$OUT/bad2.log")"
if "$CANOMAP" fit "$OUT/turtle/turtle.glb" -o "$FIT" --minutes 1.5 --vertices 1200 --resolution 160x120 --heldout 3 --parts "$OUT/turtle/parts.json" \
    --grasp --input 160x120 --seed 4 --resume > "$OUT/bad3.log" 2>&1; then fail "a resume with another seed passed"; fi
grep -q "fit.json: fit.seed" "$OUT/bad3.log" || fail "resume mismatch: $(cat "$OUT/bad3.log")"
if "$CANOMAP" fit "$OUT/turtle/turtle.glb" -o "$OUT/fit-bad" --minutes 2 --input 7x5 > "$OUT/bad4.log" 2>&1; then fail "--input 7x5 passed"; fi
grep -q "\-\-input" "$OUT/bad4.log" || fail "--input: $(cat "$OUT/bad4.log")"
echo "demo: every stage checked; resumed; bad inputs refused"
