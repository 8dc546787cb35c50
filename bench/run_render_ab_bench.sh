#!/usr/bin/env bash
# Old renders (Blender defaults, no camera model, PNG) vs new (clamps, camera model, JPEG 95) as
# training data: the same first 400 scenes (seed 0), 800 steps each, one thread each; both scored
# by canomap eval on old- and new-style held-out frames of the same scenes (seed 1).
# usage: run_render_ab_bench.sh [BUILD] OLD_TRAIN_DATA OLD_VAL_DATA BUNDLE (OLD_* made with seed 0 / 1
# by an older canomap; the new renders are made here from the same seeds, so the same scenes).
set -euo pipefail
BUILD=${1:-build}
OLD=$(realpath "$2") OLDVAL=$(realpath "$3") BUNDLE=$(realpath "$4")
C=$(realpath "$BUILD/cli/canomap") E=$(realpath -m "$BUILD/bench-render-ab")
mkdir -p $E && cd $E
if [ ! -d old400 ]; then
  cp -al $OLD old400.tmp
  /usr/bin/python3 - old400.tmp/train_pbr/000000 <<'PY'
import json, os, sys
d = sys.argv[1]
c = json.load(open(f"{d}/scene_gt_coco.json"))
c["images"] = [i for i in c["images"] if i["id"] < 400]
c["annotations"] = [a for a in c["annotations"] if a["image_id"] < 400]
os.remove(f"{d}/scene_gt_coco.json")
json.dump(c, open(f"{d}/scene_gt_coco.json", "w"))
PY
  mv old400.tmp old400
fi
[ -f new400/canomap/objects.json ] && [ "$(ls new400/train_pbr/000000/canomap/annotations | wc -l)" -eq 400 ] ||
  $C generate $BUNDLE -o new400 -n 400 --seed 0 --resolution 320x240 -q $( [ -d new400 ] && echo --resume ) > new400.log 2>&1
[ -d newval ] || $C generate $BUNDLE -o newval -n 100 --seed 1 --resolution 320x240 -q > newval.log 2>&1
for v in old400 new400; do
  rm -rf run-$v
  $C train $v --val $OLDVAL --val-images 100 --steps 800 --validate-every 400 --batch 8 --seed 0 -j 1 -q -o run-$v > run-$v.log 2>&1 &
done
wait
for v in old400 new400; do
  $C export run-$v -o run-$v.cmap > /dev/null
  for val in $OLDVAL $E/newval; do
    echo "trained on $v, held out $(basename $val): $($C eval run-$v.cmap $val -o eval-$v-$(basename $val) --default-only --quiet | tail -1)"
  done
done
