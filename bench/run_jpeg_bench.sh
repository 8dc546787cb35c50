#!/usr/bin/env bash
# JPEG quality 95 vs PNG as training input (docs/generate.md): the same frames of a dataset (its
# RGB re-encoded by PIL at quality 95, 4:4:4, as stb writes it at this quality), the same schedule
# and seed, one thread each, both scored by train's validation on the same held-out dataset.
# usage: run_jpeg_bench.sh [BUILD] TRAIN_DATA VAL_DATA [STEPS]
set -euo pipefail
BUILD=${1:-build}
DATA=$(realpath "$2") VAL=$(realpath "$3") STEPS=${4:-800}
OUT=$(realpath -m "$BUILD/bench-jpeg")
CANOMAP=$(realpath "$BUILD/cli/canomap")
rm -rf "$OUT" && mkdir -p "$OUT"
cp -al "$DATA" "$OUT/jpg"
/usr/bin/python3 - "$DATA" "$OUT/jpg" <<'PY'
import glob, json, os, sys
from PIL import Image
src, dst = sys.argv[1:]
for coco_file in glob.glob(f"{src}/*/*/scene_gt_coco.json"):
    scene = os.path.dirname(coco_file)
    out = os.path.join(dst, os.path.relpath(scene, src))
    coco = json.load(open(coco_file))
    for im in coco["images"]:
        if im["file_name"].endswith(".png"):
            os.remove(os.path.join(out, im["file_name"]))
            Image.open(os.path.join(scene, im["file_name"])).convert("RGB").save(
                os.path.join(out, im["file_name"][:-4] + ".jpg"), quality=95, subsampling=0)
            im["file_name"] = im["file_name"][:-4] + ".jpg"
    os.remove(os.path.join(out, "scene_gt_coco.json"))
    json.dump(coco, open(os.path.join(out, "scene_gt_coco.json"), "w"))
PY
for v in png jpg; do
  data=$DATA; [ $v = jpg ] && data=$OUT/jpg
  "$CANOMAP" train "$data" --val "$VAL" --val-images 100 --steps "$STEPS" --validate-every "$STEPS" --batch 8 --seed 0 -j 1 -q -o "$OUT/run-$v" > "$OUT/$v.log" 2>&1 &
done
wait
for v in png jpg; do echo "$v: $(grep -v '^[0-9]*,[0-9]' "$OUT/run-$v/metrics.csv" | tail -1)"; done
echo "columns: step,$(head -1 "$OUT/run-png/metrics.csv" | cut -d, -f9-)"
