#!/usr/bin/env bash
# Ctrl-C during the geodesics keeps the finished work in OUT.partial/; --resume finishes it, and
# the result is byte-identical to an uninterrupted run.
set -uo pipefail
CANOMAP=$1
CGAL_MESHES=$2
DIR=$3
rm -rf "$DIR" && mkdir -p "$DIR"
SCAN="$CGAL_MESHES/armadillo.off"
ARGS=(--vertices 8000 --lbo 16 -j 1)
fail() { echo "FAIL: $*"; exit 1; }

"$CANOMAP" prepare "$SCAN" -o "$DIR/interrupted" "${ARGS[@]}" 2> "$DIR/first.log" &
pid=$!
for _ in $(seq 1 600); do  # wait until the geodesics are under way
  grep -q "^geodesics" "$DIR/first.log" 2>/dev/null && break
  sleep 0.1
done
sleep 3
kill -INT $pid
wait $pid
rc=$?
[ $rc -eq 130 ] || fail "interrupted run exited $rc, not 130: $(tail -3 "$DIR/first.log")"
[ ! -e "$DIR/interrupted" ] || fail "an interrupted run left a bundle that looks complete"
[ -f "$DIR/interrupted.partial/geodesics.batches" ] || fail "no finished batches were kept"
done_batches=$(tr -cd 1 < "$DIR/interrupted.partial/geodesics.batches" | wc -c)
total_batches=$(wc -c < "$DIR/interrupted.partial/geodesics.batches")
[ "$done_batches" -gt 0 ] && [ "$done_batches" -lt "$total_batches" ] || fail "$done_batches of $total_batches batches kept"
echo "interrupted with $done_batches of $total_batches geodesic batches done"

"$CANOMAP" prepare "$SCAN" -o "$DIR/interrupted" "${ARGS[@]}" --resume 2> "$DIR/resume.log" || fail "resume failed: $(tail -3 "$DIR/resume.log")"
grep -q "resuming" "$DIR/resume.log" || fail "the resumed run did not reuse the partial bundle"
[ ! -e "$DIR/interrupted.partial" ] || fail "partial folder left after completion"

"$CANOMAP" prepare "$SCAN" -o "$DIR/fresh" "${ARGS[@]}" -q || fail "fresh run failed"
for f in geodesics.npy lbo_basis.npy canonical.ply render_to_canonical.npy symmetry.npy; do
  cmp -s "$DIR/interrupted/$f" "$DIR/fresh/$f" || fail "$f differs between the resumed and the fresh run"
done
"$CANOMAP" info "$DIR/interrupted" --verify > /dev/null || fail "resumed bundle does not verify"
echo "resumed bundle is identical to a fresh run"

# One SIGTERM (as timeout, Slurm and Kubernetes send it) in the middle of a long step stops
# prepare within seconds, with exit status 130 and no bundle.
term_mid_step() {  # LABEL STARTED_PATTERN FINISHED_PATTERN DELAY_S OUT PREPARE_ARGS...
  local label=$1 started=$2 finished=$3 delay=$4 out=$5
  shift 5
  "$CANOMAP" prepare "$@" -o "$out" -j 1 2> "$out.log" &
  local pid=$!
  for _ in $(seq 1 600); do
    grep -q "$started" "$out.log" 2>/dev/null && break
    sleep 0.05
  done
  sleep "$delay"
  grep -q "$finished" "$out.log" && fail "the $label ended before the signal: nothing was tested"
  local start
  start=$(date +%s%N)
  kill -TERM $pid
  wait $pid
  local rc=$?
  local took_ms=$(( ($(date +%s%N) - start) / 1000000 ))
  [ $rc -eq 130 ] || fail "SIGTERM mid-$label: exit $rc, not 130: $(tail -3 "$out.log")"
  grep -q "$finished" "$out.log" && fail "the $label ran to its end after SIGTERM"
  [ ! -e "$out" ] || fail "a terminated run left a bundle"
  [ "$took_ms" -lt 5000 ] || fail "SIGTERM took $took_ms ms to stop the $label"
  echo "SIGTERM mid-$label stopped prepare in $took_ms ms"
}
# The full-size armadillo: K = 256 on 25K vertices takes seconds; the Laplacian line is printed
# just before the eigensolve starts.
term_mid_step eigensolve "Laplacian:" "Laplacian-Beltrami" 0.5 "$DIR/termed" "$SCAN"
# assimp's 18-piece spider at the default size: the wrap takes 10-20 s; the topology line is
# printed just before it starts, and the wrap comes before any partial bundle exists.
term_mid_step wrap "topology:" "alpha wrap" 1 "$DIR/termed_wrap" /usr/share/assimp/models/OBJ/spider.obj --diameter 0.3
[ ! -e "$DIR/termed_wrap.partial" ] || fail "a wrap stopped by SIGTERM left a partial bundle"
