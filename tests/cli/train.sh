#!/usr/bin/env bash
# canomap train / export at CI size on a small generated dataset (duck, 24 frames, 160x120):
#  - the training loss drops and the validation geodesic error falls (fixed seed);
#  - two half runs (--stop-after, then --resume) equal one full run bit for bit, single-threaded
#    and with two model replicas on two threads (compared through the exported model files);
#  - a --minutes budget anneals the learning rate by its end and spans --resume calls;
#  - metrics.csv, curves.png and config.json are written; bad inputs fail with one clear line.
set -euo pipefail
CANOMAP=$(realpath "$1") PYTHON=$2 OUT=$(realpath -m "$3")
rm -rf "$OUT" && mkdir -p "$OUT" && cd "$OUT"
fail() { echo "FAIL: $*" >&2; exit 1; }

"$CANOMAP" prepare /usr/share/assimp/models/Collada/duck.dae -o duck --diameter 0.12 -q > /dev/null
# The default scene with one duck per frame: these checks are of the trainer, not the recipe (the
# recipe's two targets in 30% of the frames leave 24 frames' validation too noisy to fall
# reliably in 300 steps); cli.infer and cli.demo run the default recipe end to end.
"$PYTHON" - "$(dirname "$(realpath "$0")")/../../scenes/tabletop.json" one-duck.json <<'PY'
import json, sys
scene = json.load(open(sys.argv[1]))
scene["targets"]["instances"] = [1, 1]
scene["targets"].pop("instance_weights", None)
json.dump(scene, open(sys.argv[2], "w"))
PY
"$CANOMAP" generate duck -o data -n 24 --resolution 160x120 --samples 4 --seed 2 --scene one-duck.json -q > /dev/null
# The single-threaded runs in float32, the two-replica ones in bfloat16 (emulated by oneDNN on a
# CPU without it, so both arithmetics are checked on any machine).
TRAIN=("$CANOMAP" train data --steps 30 --batch 4 --input 160x120 --validate-every 15 --seed 5 -j 1 --loader-threads 1 --precision fp32 -q)

"${TRAIN[@]}" -o full > full.log
"${TRAIN[@]}" -o halves --stop-after 10 > half1.log
# As a run killed after its checkpoint at step 10 leaves it: steps 11 and 12 logged, then a torn line.
printf '11,9,9,9,9,9,0.001,1,,,,,,\n12,9,9,9,9,9,0.001,1,,,,,,\n13,9.' >> halves/metrics.csv
"${TRAIN[@]}" -o halves --resume > half2.log
[ "$(awk -F, 'NR > 1 && $2 != "" {print $1}' halves/metrics.csv | sort | uniq -d | wc -l)" -eq 0 ] || fail "metrics.csv repeats steps after a resume"
grep -q "^11,9,9," halves/metrics.csv && fail "metrics.csv kept the lines logged after the checkpoint"
"$CANOMAP" export full -o full.cmap --onnx full.onnx > /dev/null
[ -s full.onnx ] || fail "no ONNX file"
# The archives' zip metadata differ; every tensor must not. PyTorch (python3-torch) reads them.
same_model() {
  "$CANOMAP" export "$1" -o "$1.cmap" > /dev/null
  "$CANOMAP" export "$2" -o "$2.cmap" > /dev/null
  "$PYTHON" - "$1.cmap" "$2.cmap" <<'PY'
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
}
same_model full halves || fail "a resumed run differs from the uninterrupted one"

# Two model replicas, each on a thread of its own, stepping half of every batch: as
# deterministic as one thread (their gradients are summed in a fixed order), and learning.
TRAIN2=("$CANOMAP" train data --steps 30 --batch 4 --input 160x120 --validate-every 15 --seed 5 -j 2 --replicas 2 --loader-threads 1 --val-images 1 --precision bf16)
"${TRAIN2[@]}" -o full2 2> full2.log
grep -q "(2 model replicas)" full2.log || fail "--replicas 2 did not start two replicas: $(head -1 full2.log)"
grep -q "(bfloat16 forward)" full2.log || fail "--precision bf16 not reported: $(head -1 full2.log)"
grep -q " / 1 validation images" full2.log || fail "--val-images 1 did not hold validation to one image: $(head -1 full2.log)"
"${TRAIN2[@]}" -q -o halves2 --stop-after 10 > /dev/null
# Resumed with the default precision (auto), a run keeps the arithmetic it started with.
"${TRAIN2[@]/bf16/auto}" -q -o halves2 --resume > /dev/null
same_model full2 halves2 || fail "a resumed two-replica bfloat16 run differs from the uninterrupted one"
"$PYTHON" - full/config.json full2/config.json <<'PY'
import json, sys
assert "precision" not in json.load(open(sys.argv[1])), "a float32 run recorded a precision"
assert json.load(open(sys.argv[2]))["precision"] == "bf16", "a bfloat16 run did not record its precision"
PY
"$CANOMAP" train data -o odd --steps 1 --batch 3 --replicas 2 -q > odd.log 2>&1 && fail "--replicas 2 with --batch 3 was accepted"
grep -q "must divide the batch" odd.log || fail "unclear error for --replicas 2 --batch 3: $(cat odd.log)"

for run in full full2; do
"$PYTHON" - $run/metrics.csv <<'PY'
import csv, sys
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["loss"]]
assert len(rows) == 30, f"{len(rows)} training rows"
first = sum(float(r["loss"]) for r in rows[:5]) / 5
last = sum(float(r["loss"]) for r in rows[-5:]) / 5
emb0 = sum(float(r["loss_embedding"]) for r in rows[:5]) / 5
emb1 = sum(float(r["loss_embedding"]) for r in rows[-5:]) / 5
print(f"loss: {first:.3f} -> {last:.3f} (embedding {emb0:.3f} -> {emb1:.3f}) over 30 steps")
assert last < 0.8 * first, "the training loss did not drop by 20%"
assert emb1 < emb0, "the embedding loss did not drop"
PY
done
# The geodesic error needs more steps than the loss to move (the first ~100 steps learn the
# mask and spread the embedding): 300 steps, validated every 100 (about 25 s on one core).
# Validation scores whole images at the frames' scale, so this run trains on those alone (no
# crops, no smaller whole images, no camera response): the default recipe spends its first
# hundreds of steps on other views and is checked end to end by cli.infer and cli.demo.
"$CANOMAP" train data --steps 300 --batch 4 --input 160x120 --validate-every 100 --seed 5 -j 1 --loader-threads 1 \
  --crop-probability 0 --scale-min 0.75 --no-camera-augment -q -o learn > /dev/null
"$PYTHON" - learn/metrics.csv <<'PY'
import csv, sys
val = [r for r in csv.DictReader(open(sys.argv[1])) if r["val_median_ge"]]
assert len(val) == 3, f"{len(val)} validation rows"
f = lambda key: ", ".join(f"{float(v[key]):.3f}" for v in val)
print(f"validation at steps 100, 200, 300: geodesic error median {f('val_median_ge')}, mean {f('val_mean_ge')} of the diameter; GPS {f('val_gps')}")
for key in ("val_median_ge", "val_mean_ge"):
    assert float(val[-1][key]) < float(val[0][key]), f"the validation geodesic error ({key}) did not fall"
assert float(val[-1]["val_gps"]) > float(val[0]["val_gps"]), "the validation GPS did not rise"
PY
# The last validation's metrics recomputed by NumPy and SciPy from its point pairs
# (val_correspondences.npy), the bundle's geodesics.npy, and the mirror map made here from
# canonical.ply and object.json's symmetry plane: the trainer's metric code checked against them.
"$PYTHON" - learn duck <<'PY'
import csv, json, sys
import numpy as np
from scipy.spatial import cKDTree
run, bundle = sys.argv[1:]
last = [r for r in csv.DictReader(open(f"{run}/metrics.csv")) if r["val_median_ge"]][-1]
pairs = np.load(f"{run}/val_correspondences.npy")
assert pairs.ndim == 2 and pairs.shape[1] == 3 and len(pairs) > 100 and (pairs[:, 0] == 0).all(), pairs.shape
info = json.load(open(f"{bundle}/object.json"))
geo = np.load(f"{bundle}/geodesics.npy", mmap_mode="r")
d = info["diameter_m"]
gt, pred = pairs[:, 1], pairs[:, 2]
g = np.array([geo[p, v] for p, v in zip(pred, gt)], np.float64)  # float16 metres, as the trainer reads them
err = np.sort(g / d)
data = open(f"{bundle}/canonical.ply", "rb").read()
header, body = data.split(b"end_header\n", 1)
n = int([l for l in header.decode().splitlines() if l.startswith("element vertex")][0].split()[-1])
props = [l.split()[1:] for l in header.decode().splitlines() if l.startswith("property") and "list" not in l]
dt = np.dtype([(name, {"float": "<f4", "double": "<f8", "uchar": "u1"}[t]) for t, name in props])
xyz = np.stack([np.frombuffer(body, dt, n)[c].astype(np.float64) for c in "xyz"], 1)
axis = "xyz".index(info["symmetry"]["plane_normal_axis"])
reflected = xyz.copy()
reflected[:, axis] = 2 * info["symmetry"]["plane_point"][axis] - reflected[:, axis]
flip = cKDTree(xyz).query(reflected)[1]
mirror = np.minimum(g, np.array([geo[p, flip[v]] for p, v in zip(pred, gt)], np.float64)) / d
kappa = 0.15 * d
ref = {"val_median_ge": err[len(err) // 2], "val_mean_ge": err.mean(), "val_under_5": (err < 0.05).mean(), "val_under_10": (err < 0.10).mean(),
       "val_gps": np.exp(-g * g / (2 * kappa * kappa)).mean(), "val_median_ge_mirror": np.sort(mirror)[len(mirror) // 2]}
for key, want in ref.items():
    got = float(last[key])
    assert abs(got - want) <= 1e-4 + 1e-4 * abs(want), f"{key}: trainer {got}, NumPy {want}"
print(f"validation metrics of {len(pairs)} points recomputed by NumPy: " + ", ".join(f"{k} {v:.4f}" for k, v in ref.items()))
PY
# detectron2-style input: the same scene as a bare COCO file (uncompressed RLE masks; polygons are
# unit-tested), no canomap extras, images under --image-root: the same first loss as the canomap dataset
# (no dense points: those come from canomap's vertex maps).
scene=data/train_pbr/000000
"$PYTHON" - "$scene/scene_gt_coco.json" coco.json <<'PY'
import json, sys
import numpy as np
coco = json.load(open(sys.argv[1]))
def rle_decode(counts, h, w):  # pycocotools' compressed string form
    runs, p = [], 0
    while p < len(counts):
        x, k, more = 0, 0, True
        while more:
            c = ord(counts[p]) - 48; x |= (c & 0x1f) << (5 * k); more = bool(c & 0x20); p += 1; k += 1
            if not more and (c & 0x10): x |= -1 << (5 * k)
        if len(runs) > 2: x += runs[-2]
        runs.append(x)
    flat = np.zeros(h * w, np.uint8); pos, v = 0, 0
    for r in runs: flat[pos:pos + r] = v; pos += r; v ^= 1
    return flat.reshape(w, h).T, runs
out = {"images": [{"id": im["id"], "file_name": im["file_name"], "width": im["width"], "height": im["height"]} for im in coco["images"]],
       "categories": coco["categories"], "annotations": []}
for i, a in enumerate(coco["annotations"]):
    h, w = a["segmentation"]["size"]
    mask, runs = rle_decode(a["segmentation"]["counts"], h, w)
    b = {k: a[k] for k in ("id", "image_id", "category_id", "bbox", "area", "iscrowd", "dp_x", "dp_y", "dp_vertex", "ref_model")}
    b["segmentation"] = {"size": [h, w], "counts": runs}
    out["annotations"].append(b)
json.dump(out, open(sys.argv[2], "w"))
PY
COCO_TRAIN=("$CANOMAP" train coco.json --bundle duck --image-root "$scene" --steps 1 --batch 4 --input 160x120 --seed 5 -j 1 --dense-points 0 -q)
"${COCO_TRAIN[@]}" -o coco_run > /dev/null
"$CANOMAP" train data -o native_run --steps 1 --batch 4 --input 160x120 --seed 5 -j 1 --dense-points 0 -q > /dev/null
[ "$(sed -n 2p coco_run/metrics.csv | cut -d, -f1-6)" = "$(sed -n 2p native_run/metrics.csv | cut -d, -f1-6)" ] ||
  fail "COCO input trains differently: $(sed -n 2p coco_run/metrics.csv) vs $(sed -n 2p native_run/metrics.csv)"
echo "detectron2-style COCO input: first losses identical to the canomap dataset's"

# The plots decode (OpenCV) and hold drawings: curves in several colours, canonical-map overlays
# with the input image beside them.
"$PYTHON" - full/curves.png full/val_canonical_map.png <<'PY'
import sys
import cv2
import numpy as np
for path in sys.argv[1:]:
    im = cv2.imread(path, cv2.IMREAD_COLOR)
    assert im is not None, f"{path} does not decode"
    colours = len(np.unique(im.reshape(-1, 3), axis=0))
    assert im.shape[0] >= 120 and im.shape[1] >= 300 and colours >= 50, f"{path}: {im.shape}, {colours} colours"
    print(f"{path}: {im.shape[1]}x{im.shape[0]}, {colours} colours")
PY
# A run stopped early (--stop-after) is scored at the step it stopped.
grep -q "^10,,,,,,,," halves/metrics.csv || fail "no validation at the --stop-after step"
[ -s full/config.json ] || fail "no config.json"

# A time budget (--minutes, 12 s here) anneals the learning rate by the time it ends, and spans
# --resume calls: resuming a run whose budget is spent does no more steps.
"$CANOMAP" train data -o timed --steps 100000 --minutes 0.2 --warmup-steps 5 --batch 4 --input 160x120 --validate-every 100000 --seed 5 -j 1 -q > /dev/null
"$PYTHON" - timed/metrics.csv <<'PY'
import csv, sys
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["loss"]]
lr = [float(r["lr"]) for r in rows]
print(f"--minutes 0.2: {len(rows)} steps, learning rate {max(lr):.2e} at its peak, {lr[-1]:.2e} at the last step")
assert len(rows) > 20, "the timed run made fewer than 20 steps"
assert lr[-1] < 0.15 * max(lr), "the learning rate did not anneal by the end of the time budget"
PY
steps_before=$(grep -c "^[0-9]*,[0-9]" timed/metrics.csv)
"$CANOMAP" train data -o timed --steps 100000 --minutes 0.2 --warmup-steps 5 --batch 4 --input 160x120 --validate-every 100000 --seed 5 -j 1 -q --resume > /dev/null
[ "$(grep -c "^[0-9]*,[0-9]" timed/metrics.csv)" -eq "$steps_before" ] || fail "a resumed run trained on past its spent --minutes budget"
# Resumed without --minutes, the run keeps the budget it was started with (--stop-after bounds a failure).
"$CANOMAP" train data -o timed --steps 100000 --warmup-steps 5 --batch 4 --input 160x120 --validate-every 100000 --seed 5 -j 1 -q --resume --stop-after 5 > /dev/null
[ "$(grep -c "^[0-9]*,[0-9]" timed/metrics.csv)" -eq "$steps_before" ] || fail "a run resumed without --minutes forgot its time budget"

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
expect_error 1 "other settings" "${TRAIN2[@]/bf16/fp32}" -o full2 --resume -q
expect_error 2 "precision" "$CANOMAP" train data -o bad5 --precision fp16 -q
expect_error 2 "input" "$CANOMAP" train data -o bad3 --input big -q
expect_error 1 "ref_model.*unknown mesh duck.*--bundle" "$CANOMAP" train coco.json --image-root "$scene" -o bad4 --steps 1 -q
expect_error 1 "file_name.*no such file" "$CANOMAP" train coco.json --bundle duck -o bad6 --steps 1 -q
# Corrupted COCO inputs and datasets: tests/cli/corrupt_inputs.sh (also under ASan).
for d in bad1 bad2 bad3 bad4 bad5 bad6; do [ ! -e $d ] || fail "$d/ left behind"; done
echo "train.sh: OK"
