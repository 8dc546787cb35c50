#!/usr/bin/env bash
# Issue #5's training-speed benchmark, in one run: `canomap train` (C++ data loading and
# augmentation included; once as one model, once with its default model replicas) vs the same
# network, losses, data pipeline, batch, input, threads and loader workers in PyTorch
# (bench/train_pytorch.py), and PyTorch on batches made beforehand.
#   bash bench/run_train_bench.sh [BUILD] [STEPS] [DATASET BUNDLE]
# Without DATASET/BUNDLE: 48 duck frames rendered at 320x240 (2,100 vertices).
set -euo pipefail
BUILD=${1:-build}
STEPS=${2:-30}
OUT=$(realpath -m "$BUILD/bench-train")
CANOMAP=$(realpath "$BUILD/cli/canomap")
rm -rf "$OUT" && mkdir -p "$OUT"
if [ $# -ge 4 ]; then
  DATA=$(realpath "$3") BUNDLE=$(realpath "$4")
else
  DATA="$OUT/data" BUNDLE="$OUT/duck"
  "$CANOMAP" prepare /usr/share/assimp/models/Collada/duck.dae -o "$BUNDLE" --diameter 0.12 -q > /dev/null
  "$CANOMAP" generate "$BUNDLE" -o "$DATA" -n 48 --resolution 320x240 --samples 4 -q > /dev/null
fi
threads=$(nproc) loader=1 loss_vertices=4096
# canomap three times: one model with every operation on all threads (as PyTorch runs), its default
# of one model replica per thread (each operation on one thread), both in float32 as PyTorch runs;
# then the replicas with a bfloat16 forward (--precision bf16, what `auto` picks on a CPU with
# AVX512-BF16 or AMX; emulated, and slower, without).
for mode in one-model replicas replicas-bf16; do
  extra=(--precision fp32)
  [ $mode = one-model ] && extra=(--precision fp32 --replicas 1)
  [ $mode = replicas-bf16 ] && extra=(--precision bf16)
  rm -rf "$OUT/run"
  "$CANOMAP" train "$DATA" -o "$OUT/run" --steps "$STEPS" --batch 8 --input 320x240 --validate-every 100000 -j "$threads" \
    --loader-threads $loader --loss-vertices $loss_vertices "${extra[@]}" -q | tee "$OUT/ours-$mode.txt"
done
one=$(grep -o '[0-9.]* images/s' "$OUT/ours-one-model.txt" | awk '{print $1}')
rep=$(grep -o '[0-9.]* images/s' "$OUT/ours-replicas.txt" | awk '{print $1}')
bf16=$(grep -o '[0-9.]* images/s' "$OUT/ours-replicas-bf16.txt" | awk '{print $1}')
/usr/bin/python3 "$(dirname "$0")/train_pytorch.py" "$DATA" "$BUNDLE" 320 240 8 "$threads" "$STEPS" $loader $loss_vertices | tee "$OUT/pytorch.txt"
pipeline=$(awk '{print $2}' "$OUT/pytorch.txt") ready=$(awk '{print $4}' "$OUT/pytorch.txt")
awk -v a="$one" -v r="$rep" -v h="$bf16" -v b="$pipeline" -v c="$ready" 'BEGIN {
  printf "training speed: canomap %.2f images/s (one model; %.2f with its default replicas); PyTorch with its data pipeline %.2f images/s: %.2fx (replicas %.2fx; goal 1.2x); PyTorch on ready batches %.2f images/s: %.2fx (replicas %.2fx)\n", a, r, b, a / b, r / b, c, a / c, r / c
  printf "bfloat16 forward: %.2f images/s with the replicas, %.2fx their float32\n", h, h / r }'
