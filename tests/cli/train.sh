#!/usr/bin/env bash
# canomap train / export at CI size on a small generated dataset (duck, 24 frames, 160x120):
#  - the training loss drops (fixed seed);
#  - two half runs (--stop-after, then --resume) equal one full run bit for bit, single-threaded
#    (compared through the exported model files);
#  - metrics.csv, curves.png and config.json are written; bad inputs fail with one clear line.
set -euo pipefail
CANOMAP=$(realpath "$1") PYTHON=$2 OUT=$(realpath -m "$3")
rm -rf "$OUT" && mkdir -p "$OUT" && cd "$OUT"
fail() { echo "FAIL: $*" >&2; exit 1; }

"$CANOMAP" prepare /usr/share/assimp/models/Collada/duck.dae -o duck --diameter 0.12 -q > /dev/null
"$CANOMAP" generate duck -o data -n 24 --resolution 160x120 --samples 4 --seed 2 -q > /dev/null
TRAIN=("$CANOMAP" train data --steps 30 --batch 4 --input 160x120 --validate-every 15 --seed 5 -j 1 --loader-threads 1 -q)

"${TRAIN[@]}" -o full > full.log
"${TRAIN[@]}" -o halves --stop-after 15 > half1.log
"${TRAIN[@]}" -o halves --resume > half2.log
"$CANOMAP" export full -o full.cmap --onnx full.onnx > /dev/null
[ -s full.onnx ] || fail "no ONNX file"
"$CANOMAP" export halves -o halves.cmap > /dev/null
# The archives' zip metadata differ; every tensor must not. PyTorch (python3-torch) reads them.
"$PYTHON" - full.cmap halves.cmap <<'PY' || fail "a resumed run differs from the uninterrupted one"
import sys, torch
a, b = torch.jit.load(sys.argv[1]), torch.jit.load(sys.argv[2])
ta = {**dict(a.named_parameters()), **dict(a.named_buffers())}
tb = {**dict(b.named_parameters()), **dict(b.named_buffers())}
assert ta.keys() == tb.keys() and len(ta) > 50
for k in ta:
    assert torch.equal(ta[k], tb[k]), f"{k} differs"
for name in dir(a):
    if name.startswith("object") or name == "canomap_config":
        assert torch.equal(getattr(a, name), getattr(b, name)), name
print(f"resume: two half runs equal one full run bit for bit ({len(ta)} tensors)")
PY

"$PYTHON" - full/metrics.csv <<'PY'
import csv, sys
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["loss"]]
assert len(rows) == 30, f"{len(rows)} training rows"
first = sum(float(r["loss"]) for r in rows[:5]) / 5
last = sum(float(r["loss"]) for r in rows[-5:]) / 5
emb0 = sum(float(r["loss_embedding"]) for r in rows[:5]) / 5
emb1 = sum(float(r["loss_embedding"]) for r in rows[-5:]) / 5
val = [r for r in csv.DictReader(open(sys.argv[1])) if r["val_median_ge"]]
print(f"loss: {first:.3f} -> {last:.3f} (embedding {emb0:.3f} -> {emb1:.3f}); validation median geodesic error "
      + ", ".join(f"{float(v['val_median_ge']):.3f}" for v in val) + " of the diameter")
assert last < 0.8 * first, "the training loss did not drop by 20%"
assert emb1 < emb0, "the embedding loss did not drop"
PY
head -c 8 full/curves.png | od -An -c | grep -q "P   N   G" || fail "curves.png is not a PNG"
[ -s full/config.json ] || fail "no config.json"

expect_error() {  # CODE PATTERN command...
  local code=$1 pattern=$2; shift 2
  set +e; "$@" > err.out 2> err.txt; rc=$?; set -e
  [ $rc -eq "$code" ] || fail "exit $rc (expected $code) from $*: $(cat err.txt)"
  grep -q -- "$pattern" err.txt || fail "message of $* lacks '$pattern': $(cat err.txt)"
}
expect_error 1 "objects.json" "$CANOMAP" train duck -o bad1 --steps 2 -q
expect_error 1 "multiple of 8" "$CANOMAP" train data -o bad2 --steps 2 --input 100x75 -q
expect_error 1 "holds a training run" "${TRAIN[@]}" -o full
expect_error 1 "other settings" "$CANOMAP" train data -o full --steps 31 --batch 4 --input 160x120 --seed 5 --resume -q
expect_error 2 "input" "$CANOMAP" train data -o bad3 --input big -q
echo "train.sh: OK"
