#!/usr/bin/env bash
# The prepare benchmark of issue #2 on armadillo.off (26K vertices, K = 256), all in one run:
# per-step breakdown, eigensolve vs SciPy eigsh on the same matrices, geodesic throughput, and
# the whole `canomap prepare` with its wall time and peak memory.
set -euo pipefail
BUILD=${1:-build}
MESH=${2:-$BUILD/testdata/cgal/data/meshes/armadillo.off}
OUT=$BUILD/bench-prepare
rm -rf "$OUT" && mkdir -p "$OUT"
echo "== steps ($MESH)"
"$BUILD/bench/prepare_bench" "$MESH" "$OUT/steps" 256 25000 | tee "$OUT/steps.txt"
rm -f "$OUT/steps/geodesics.npy"
echo "== scipy reference on the same matrices"
/usr/bin/python3 "$(dirname "$0")/eigsh_reference.py" "$OUT/steps" | tee "$OUT/scipy.txt"
ours=$(awk '/^eigensolve_seconds/ {print $2}' "$OUT/steps.txt")
theirs=$(awk '/^eigsh_seconds/ {print $2}' "$OUT/scipy.txt")
awk -v a="$ours" -v b="$theirs" 'BEGIN { printf "eigensolve speed-up over scipy eigsh: %.2fx (%.2f s vs %.2f s)\n", b / a, a, b }'
echo "== canomap prepare end to end"
/usr/bin/time -f "wall %e s, peak memory %M KB" "$BUILD/cli/canomap" prepare "$MESH" -o "$OUT/bundle" --diameter 0.3 -q
