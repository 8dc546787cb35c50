#!/usr/bin/env bash
# Issue #5's training-speed benchmark: `canomap train` (C++ data loading and augmentation
# included) vs the same network, losses, batch, input and threads in PyTorch on ready-made random
# batches (bench/train_pytorch.py), in one run. Data: 48 rendered duck frames at 320x240.
set -euo pipefail
BUILD=${1:-build}
STEPS=${2:-30}
OUT=$(realpath -m "$BUILD/bench-train")
CANOMAP=$(realpath "$BUILD/cli/canomap")
rm -rf "$OUT" && mkdir -p "$OUT"
"$CANOMAP" prepare /usr/share/assimp/models/Collada/duck.dae -o "$OUT/duck" --diameter 0.12 -q > /dev/null
"$CANOMAP" generate "$OUT/duck" -o "$OUT/data" -n 48 --resolution 320x240 --samples 4 -q > /dev/null
threads=$(nproc)
"$CANOMAP" train "$OUT/data" -o "$OUT/run" --steps "$STEPS" --batch 8 --input 320x240 --validate-every 100000 -j "$threads" -q | tee "$OUT/ours.txt"
ours=$(grep -o '[0-9.]* images/s' "$OUT/ours.txt" | awk '{print $1}')
points=$(( 100 + 128 ))  # keypoints + dense points per instance, one instance per image
vertices=$(/usr/bin/python3 -c "import json; print(json.load(open('$OUT/duck/object.json'))['vertex_count'])")
/usr/bin/python3 "$(dirname "$0")/train_pytorch.py" 320 240 8 "$threads" "$STEPS" "$points" "$vertices" | tee "$OUT/pytorch.txt"
theirs=$(awk '{print $2}' "$OUT/pytorch.txt")
awk -v a="$ours" -v b="$theirs" 'BEGIN { printf "training speed: canomap %.2f images/s, PyTorch %.2f images/s: %.2fx (goal 1.2x)\n", a, b, a / b }'
