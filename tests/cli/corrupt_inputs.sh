#!/usr/bin/env bash
# Datasets and COCO files that are not what they claim, read by annotate --check and train (also
# under ASan + UBSan: label "sanitize"). A tiny generated dataset is corrupted one way at a time:
#  - annotate --check: a mask smaller than its image (was an out-of-bounds read), a short
#    scene_gt_info record and a non-numeric image key (were crashes), dp_x outside [0, 256):
#    one error each naming the file, the other frames still checked, exit status 1;
#  - train on a detectron2-style COCO file: a field of the wrong type, unequal CSE arrays, an
#    image whose size differs from its record, a truncated RLE, dp_x outside [0, 256) (the same
#    rule and message as annotate --check): one line naming the file and the field, exit 1, and
#    no run folder.
set -uo pipefail
CANOMAP=$(realpath "$1") PYTHON=$2 OUT=$(realpath -m "$3") HERE=$(cd "$(dirname "$0")" && pwd)
rm -rf "$OUT" && mkdir -p "$OUT" && cd "$OUT" || exit 1
source "$HERE/../support/expect_error.sh"
set -e
"$CANOMAP" prepare /usr/share/assimp/models/Collada/duck.dae -o duck --diameter 0.12 --vertices 800 -q > /dev/null
"$CANOMAP" generate duck -o data -n 4 --resolution 96x72 --samples 2 --seed 4 --workers 1 -q > /dev/null
set +e
S=data/train_pbr/000000

# annotate --check.
cp -r data corrupt
"$PYTHON" - corrupt/train_pbr/000000 <<'PY'
import json, sys
import cv2
s = sys.argv[1]
m = cv2.imread(f"{s}/mask_visib/000000_000000.png", cv2.IMREAD_UNCHANGED)
cv2.imwrite(f"{s}/mask_visib/000000_000000.png", m[: m.shape[0] // 2, : m.shape[1] // 2])
info = json.load(open(f"{s}/scene_gt_info.json"))
info["1"] = [{"visib_fract": 0.5}]
json.dump(info, open(f"{s}/scene_gt_info.json", "w"))
gt = json.load(open(f"{s}/scene_gt.json"))
gt["x7"] = gt["2"]
json.dump(gt, open(f"{s}/scene_gt.json", "w"))
coco = json.load(open(f"{s}/scene_gt_coco.json"))
a = [a for a in coco["annotations"] if a["image_id"] == 3][0]
a["dp_x"][0] = 300.0
json.dump(coco, open(f"{s}/scene_gt_coco.json", "w"))
PY
"$CANOMAP" annotate corrupt --check > check.out 2> check.err
rc=$?
[ $rc -eq 1 ] || fail "annotate --check of corrupted files exited $rc: $(tail -3 check.err)"
grep -q "mask_visib/000000_000000.png: size differs" check.err || fail "the small mask was not named: $(cat check.err)"
grep -q "scene_gt_info.json: entry for image 1" check.err || fail "the short scene_gt_info entry was not named: $(cat check.err)"
grep -q "scene_gt.json: image key 'x7'" check.err || fail "the non-numeric key was not named: $(cat check.err)"
grep -q "scene_gt_coco.json: annotations\[id [0-9]*\].dp_x: entry 0 = 300.0 is outside \[0, 256)" check.err || fail "dp_x out of range was not named: $(cat check.err)"
grep -q "checked 5 frames: 4 with problems" check.out || fail "not every frame was checked: $(cat check.out)"
[ $failures -eq 0 ] && echo "ok   annotate --check: 4 corruptions, each named, every frame checked"

# train on COCO files made from the scene's, one fault each.
"$PYTHON" - "$S/scene_gt_coco.json" <<'PY'
import json, sys
src = json.load(open(sys.argv[1]))
def variant(name, change):
    c = json.loads(json.dumps(src))
    change(c)
    json.dump(c, open(name, "w"))
variant("coco.json", lambda c: None)
variant("type.json", lambda c: c["annotations"][0].update(bbox="wide"))
variant("lengths.json", lambda c: c["annotations"][0]["dp_vertex"].pop())
variant("size.json", lambda c: c["images"][0].update(width=200))
variant("rle.json", lambda c: c["annotations"][0]["segmentation"].update(counts=c["annotations"][0]["segmentation"]["counts"][:3]))
variant("dpx.json", lambda c: c["annotations"][0]["dp_x"].__setitem__(0, 300.0))
variant("vertex.json", lambda c: c["annotations"][0]["dp_vertex"].__setitem__(0, 800))
PY
T=(--bundle duck --image-root "$S" --steps 1 --batch 2 --input 96x72 -j 1 -q)
"$CANOMAP" train coco.json "${T[@]}" -o good > /dev/null 2>&1 || fail "the unmodified COCO file does not train"
expect_error type "type.json: annotations[id 1].bbox: expected an array, got \"wide\"" "$CANOMAP" train type.json "${T[@]}" -o run_type
expect_error lengths "lengths.json: annotations[id 1].dp_x: dp_x, dp_y and dp_vertex differ in length" "$CANOMAP" train lengths.json "${T[@]}" -o run_lengths
expect_error size "size.json: images[id 0].width: 200x72 but $S/rgb/000000.jpg is 96x72" "$CANOMAP" train size.json "${T[@]}" -o run_size
expect_error rle "rle.json: annotations[id 1].segmentation.counts: RLE covers" "$CANOMAP" train rle.json "${T[@]}" -o run_rle
expect_error dpx "dpx.json: annotations[id 1].dp_x: entry 0 = 300.0 is outside [0, 256)" "$CANOMAP" train dpx.json "${T[@]}" -o run_dpx
expect_error vertex "vertex.json: annotations[id 1].dp_vertex: vertex id 800 out of range for duck (800 vertices)" "$CANOMAP" train vertex.json "${T[@]}" -o run_vertex
for d in run_type run_lengths run_size run_rle run_dpx run_vertex; do [ ! -e $d ] || fail "$d/ was made for a bad input"; done
# The dataset itself with the bad dp_x: train refuses it with annotate --check's words.
expect_error dataset "scene_gt_coco.json: annotations[id" "$CANOMAP" train corrupt "${T[@]}" -o run_dataset
[ ! -e run_dataset ] || fail "run_dataset/ was made for a bad dataset"
[ $failures -eq 0 ] && echo "corrupt_inputs.sh: OK" || { echo "$failures failure(s)"; exit 1; }
