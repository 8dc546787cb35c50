#!/usr/bin/env bash
# Step 1 of Algorithm 1 at the issue's size (20K pixels x 25K vertices x D = 16, top 5), all in
# one run: our fused top-K and a plain BLAS GEMM of the same shape alternating (ROUNDS each), then
# NumPy on the same data (chunked argmin, and top-K by argpartition). Ratios of the best of each.
set -euo pipefail
BUILD=${1:-build}
OUT=$BUILD/bench-matching
rm -rf "$OUT" && mkdir -p "$OUT"
"$BUILD/bench/matching_bench" "$OUT" 20000 25000 16 5 "${ROUNDS:-3}" | tee "$OUT/ours.txt"
/usr/bin/python3 "$(dirname "$0")/matching_numpy.py" "$OUT" 5 | tee "$OUT/numpy.txt"
ours=$(awk '/^ours_seconds/ {print $2}' "$OUT/ours.txt")
gemm=$(awk '/^gemm_seconds/ {print $2}' "$OUT/ours.txt")
np_min=$(awk '/^numpy_argmin_seconds/ {print $2}' "$OUT/numpy.txt")
np_top=$(awk '/^numpy_topk_seconds/ {print $2}' "$OUT/numpy.txt")
awk -v o="$ours" -v g="$gemm" -v a="$np_min" -v t="$np_top" 'BEGIN {
  printf "fused top-5 %.3f s: %.2fx the GEMM of the same shape (%.3f s), %.1fx NumPy argmin (%.3f s), %.1fx NumPy top-5 (%.3f s)\n", o, g / o, g, a / o, a, t / o, t }'
