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
# The solvers side by side: ours alone (prepare_bench's eigensolve mode, same matrices) and
# SciPy's eigsh, alternating, ROUNDS times each; the ratio of the best of each (this machine is
# shared: a single pair moved by 20% between sittings), with every time printed.
ROUNDS=${ROUNDS:-3}
echo "== eigensolve: ours vs scipy eigsh on the same matrices, alternating, $ROUNDS rounds"
for r in $(seq "$ROUNDS"); do
  "$BUILD/bench/prepare_bench" "$MESH" "$OUT/solver" 256 25000 0 eigensolve > "$OUT/ours-$r.txt"
  /usr/bin/python3 "$(dirname "$0")/eigsh_reference.py" "$OUT/steps" > "$OUT/scipy-$r.txt"
  echo "round $r: ours $(awk '/^eigensolve_seconds/ {print $2}' "$OUT/ours-$r.txt") s, scipy $(awk '/^eigsh_seconds/ {print $2}' "$OUT/scipy-$r.txt") s; $(head -1 "$OUT/scipy-$r.txt" | sed 's/^scipy eigsh: [0-9.]* s; //')"
done
ours=$(cat "$OUT"/ours-*.txt | awk '/^eigensolve_seconds/ {print $2}' | sort -g | head -1)
theirs=$(cat "$OUT"/scipy-*.txt | awk '/^eigsh_seconds/ {print $2}' | sort -g | head -1)
awk -v a="$ours" -v b="$theirs" 'BEGIN { printf "eigensolve speed-up over scipy eigsh, best of each: %.2fx (%.2f s vs %.2f s)\n", b / a, a, b }'
echo "== canomap prepare end to end"
/usr/bin/time -f "wall %e s, peak memory %M KB" "$BUILD/cli/canomap" prepare "$MESH" -o "$OUT/bundle" --diameter 0.3 -q
