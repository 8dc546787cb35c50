#!/usr/bin/env bash
# The whole pipeline on the bundled default object, at small scale: the stages that exist so far
# (prepare, parts, generate, annotate, train, export, infer, eval, grasp).
set -euo pipefail
BUILD=${1:-build}
cd "$(dirname "$0")/.."
OUT=demo-output
SCAN=/usr/share/assimp/models/Collada/duck.dae   # textured COLLADA duck from assimp-testmodels
mkdir -p "$OUT"
echo "== canomap prepare $SCAN"
"$BUILD/cli/canomap" prepare "$SCAN" -o "$OUT/duck" --diameter 0.12 --force
echo
echo "== canomap info $OUT/duck --verify"
"$BUILD/cli/canomap" info "$OUT/duck" --verify
echo
echo "== canomap parts: a wing (from a point of the canonical frame), its mirror, the face; drawn in parts.png"
rm -f "$OUT/duck/parts.json"
"$BUILD/cli/canomap" parts add "$OUT/duck" --name left_wing --seed-point 0,0.02,0.04 --radius 0.02
"$BUILD/cli/canomap" parts mirror "$OUT/duck" --name left_wing
"$BUILD/cli/canomap" parts add "$OUT/duck" --name face --seed-point 0.05,0,0 --radius 0.03
"$BUILD/cli/canomap" parts render "$OUT/duck" -o "$OUT/parts.png"
echo "(to make parts in a browser: $BUILD/cli/canomap parts serve $OUT/duck)"
echo
echo "== canomap generate $OUT/duck -o $OUT/data -n 8 (tabletop, 320x240)"
rm -rf "$OUT/data"
"$BUILD/cli/canomap" generate "$OUT/duck" -o "$OUT/data" -n 8 --resolution 320x240 --seed 1
echo
echo "== canomap annotate $OUT/data --check"
"$BUILD/cli/canomap" annotate "$OUT/data" --check
echo
echo "== canomap train $OUT/data -o $OUT/run --steps 40 (a demonstration: a useful model needs ~1,000 frames and an hour)"
rm -rf "$OUT/run"
"$BUILD/cli/canomap" train "$OUT/data" -o "$OUT/run" --steps 40 --batch 4 --validate-every 20
echo
echo "== canomap export $OUT/run -o $OUT/duck.cmap --onnx $OUT/duck.onnx"
"$BUILD/cli/canomap" export "$OUT/run" -o "$OUT/duck.cmap" --onnx "$OUT/duck.onnx"
echo
echo "== canomap infer $OUT/duck.cmap $OUT/data/train_pbr -o $OUT/infer --viz $OUT/infer/viz (RGB-D: poses of every instance)"
rm -rf "$OUT/infer"
"$BUILD/cli/canomap" infer "$OUT/duck.cmap" "$OUT/data/train_pbr" -o "$OUT/infer" --viz "$OUT/infer/viz" --parts "$OUT/duck/parts.json"
echo
echo "== canomap eval $OUT/duck.cmap $OUT/data -o $OUT/eval (scored on its own training frames: a smoke test, not a measurement)"
rm -rf "$OUT/eval"
"$BUILD/cli/canomap" eval "$OUT/duck.cmap" "$OUT/data" -o "$OUT/eval" --default-only --parts "$OUT/duck/parts.json" --grasp
echo
echo "== canomap grasp: frame 0's duck, the extrinsics from its frame spec, a hand-off, checked in MuJoCo"
rm -rf "$OUT/grasp"
POSES=$(ls "$OUT/infer"/*.json | head -1)
if ! "$BUILD/cli/canomap" grasp "$POSES" --model "$OUT/duck.cmap" --world-from-camera "$OUT/data/train_pbr/000000/canomap/specs/000000.json" \
    --gripper soft-4finger --handoff --viz --simulate -o "$OUT/grasp"; then
  echo "(no grasp: the model of this 40-step demonstration may not have found the duck)"
fi
echo
echo "parts: $OUT/duck/parts.json, $OUT/parts.png"
echo "images: $OUT/data/train_pbr/000000/rgb/, masks: mask_visib/, canonical vertices: canomap/vertex/"
echo "training: $OUT/run/curves.png, $OUT/run/val_canonical_map.png; model: $OUT/duck.cmap, $OUT/duck.onnx"
echo "grasp: $OUT/grasp/grasp.json, $OUT/grasp/arm1.script, $OUT/grasp/grasp.png; simulated M3/M4: $OUT/eval/report.md"
echo "inference: $OUT/infer/*.json, $OUT/infer/results.csv (BOP19), $OUT/infer/viz/*.png; evaluation: $OUT/eval/report.md"
