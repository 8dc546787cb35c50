#!/usr/bin/env bash
# `make demo`: scan to grasp on the default object (a plush-turtle-like scan the project makes), or
# on yours: `make demo OBJECT=scan.glb [PARTS=parts.json]`.
#   canomap fit     prepare -> held-out and training frames -> train -> export -> eval with
#                   simulated grasps, in one time budget (resumable: run the demo again after a stop)
#   canomap infer   the model on the held-out frames: masks, canonical maps, object and part poses
#   canomap grasp   one held-out frame's object: a grasp and a hand-off, checked in MuJoCo
# then one summary table and where the pictures are.
#
# Sizes (environment): DEMO_MINUTES (25: the fit's budget; about 30 minutes in all on 2 cores),
# DEMO_VERTICES (25000), DEMO_RESOLUTION (320x240), DEMO_HELDOUT (30 frames), OUT (demo-output).
set -euo pipefail
BUILD=${1:-build}
cd "$(dirname "$0")/.."
CANOMAP=$BUILD/cli/canomap
OUT=${OUT:-demo-output}
MINUTES=${DEMO_MINUTES:-25}
VERTICES=${DEMO_VERTICES:-25000}
RESOLUTION=${DEMO_RESOLUTION:-320x240}
HELDOUT=${DEMO_HELDOUT:-30}
PYTHON=${PYTHON:-/usr/bin/python3}

if [ -z "${OBJECT:-}" ]; then
  echo "== the default object: cmake --build $BUILD --target default_object (canomap turtle)"
  cmake --build "$BUILD" --target default_object
  OBJECT=$BUILD/objects/turtle/turtle.glb
  PARTS=${PARTS:-$BUILD/objects/turtle/parts.json}
fi
[ -f "$OBJECT" ] || { echo "demo: error: OBJECT=$OBJECT: no such file" >&2; exit 2; }
[ -z "${PARTS:-}" ] || [ -f "$PARTS" ] || { echo "demo: error: PARTS=$PARTS: no such file" >&2; exit 2; }
STEM=$(basename "${OBJECT%.*}")
FIT=$OUT/$STEM
mkdir -p "$OUT"

echo
echo "== canomap fit $OBJECT -o $FIT --minutes $MINUTES --grasp"
RESUME=()
[ -f "$FIT/fit.json" ] && RESUME=(--resume)  # a demo that was stopped continues where it was
"$CANOMAP" fit "$OBJECT" -o "$FIT" --minutes "$MINUTES" --vertices "$VERTICES" --resolution "$RESOLUTION" --heldout "$HELDOUT" \
  ${PARTS:+--parts "$PARTS"} --grasp ${DEMO_FIT_FLAGS:-} "${RESUME[@]}"

PARTS_ARG=()
if [ -f "$FIT/object/parts.json" ]; then
  PARTS_ARG=(--parts "$FIT/object/parts.json")
  "$CANOMAP" parts render "$FIT/object" "$FIT/object/parts.json" -o "$OUT/parts.png" > /dev/null
fi
echo
echo "== canomap infer $FIT/model.cmap $FIT/heldout/train_pbr -o $OUT/infer --viz $OUT/infer/viz"
rm -rf "$OUT/infer"
"$CANOMAP" infer "$FIT/model.cmap" "$FIT/heldout/train_pbr" -o "$OUT/infer" --viz "$OUT/infer/viz" "${PARTS_ARG[@]}" --quiet

# The first held-out frame in which the object was found: its poses, and the camera's pose in the
# world from that frame's spec (a robot would give its calibrated extrinsics, or `table`).
POSES=$("$PYTHON" - "$OUT/infer" <<'EOF'
import json, pathlib, sys
for p in sorted(pathlib.Path(sys.argv[1]).glob("*.json")):
    d = json.loads(p.read_text())
    if any(i.get("object") for i in d.get("instances", [])):
        print(p); break
EOF
)
echo
rm -rf "$OUT/grasp"
if [ -n "$POSES" ]; then
  FRAME=$(basename "$POSES" .json)
  SPEC=$FIT/heldout/train_pbr/${FRAME%_*}/canomap/specs/${FRAME#*_}.json
  echo "== canomap grasp $POSES --world-from-camera $SPEC --handoff --simulate --viz -o $OUT/grasp"
  "$CANOMAP" grasp "$POSES" --model "$FIT/model.cmap" --world-from-camera "$SPEC" --gripper soft-4finger --handoff --viz --simulate -o "$OUT/grasp" \
    || echo "(no grasp on this frame: the error above says why; eval's grasp table has every frame)"
else
  echo "(the object was found in no held-out frame: a longer fit is needed, DEMO_MINUTES)"
fi

echo
echo "== summary ($FIT/summary.md)"
sed -n '3,$p' "$FIT/summary.md" | sed '/^Files:/d'
echo "pictures:"
[ -f "$OUT/parts.png" ] && echo "  parts on the mesh             $OUT/parts.png"
echo "  canonical mesh (geodesics)    $FIT/object/preview.png"
echo "  training curves               $FIT/run/curves.png"
echo "  canonical maps (validation)   $FIT/run/val_canonical_map.png"
echo "  masks, canonical maps, axes   $OUT/infer/viz/*.png"
[ -f "$OUT/grasp/grasp.png" ] && echo "  grasp frames                  $OUT/grasp/grasp.png"
echo "  evaluation plots              $FIT/eval/*.png"
echo "files: model $FIT/model.cmap (libtorch) and $FIT/model.onnx (OpenCV DNN); poses $OUT/infer/*.json, $OUT/infer/results.csv (BOP19);"
echo "       report $FIT/eval/report.md; robot programs $OUT/grasp/*.script"
