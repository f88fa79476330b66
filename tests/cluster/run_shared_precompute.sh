#!/usr/bin/env bash
# run_shared_precompute.sh BUILD MPIRUN NP: the streamed compression of a small model (the committed
# icosahedron at L = 1, 42 vertices) by BUILD's gf-precompute under MPIRUN -np NP equals the same
# tool's one-process model exactly (gf-diff with no tolerance; the provenance aside), plain and
# quantized, in batches that straddle the ranks' shares, and the hierarchy with the finest model and
# its sampled errors (--timings-json's figures); and the plain one equals the golden model
# the serial pipeline wrote (gf-precompute | gf-wavelet | gf-threshold) to gf-diff's 1e-12, its
# provenance parameters aside.
set -euo pipefail
build=$1 mpirun=$2 np=$3
src=$(cd "$(dirname "$0")/../.." && pwd)
. "$src/tests/cluster/mpi_env.sh"
mesh=$src/tests/golden/subdivide_icosahedron_L1.h5
tool=$build/bin/gf-precompute
for args in "--epsilon 0.1" "--epsilon 0.05 --quantize 8"; do
  # shellcheck disable=SC2086
  "$tool" "$mesh" --poisson 0.25 --scheme lifted-butterfly $args --batch 5 -q -o "$tmp/one.h5"
  # shellcheck disable=SC2086
  "$mpirun" -np "$np" "$tool" "$mesh" --poisson 0.25 --scheme lifted-butterfly $args --batch 5 -q -o "$tmp/shared.h5"
  "$build/bin/gf-diff" --rtol 0 --atol 0 "$tmp/one.h5" "$tmp/shared.h5"
  echo "np $np, $args: equal to the one-process model"
done
# The hierarchy with the finest model and its sampled errors (every level's columns shared).
hier="--epsilon 0.05 --hierarchy --sample-errors 6 --batch 4 -q"
# shellcheck disable=SC2086
"$tool" "$mesh" $hier --finest-output "$tmp/one.sparse.h5" --timings-json "$tmp/one.json" -o "$tmp/one.hier.h5"
# shellcheck disable=SC2086
"$mpirun" -np "$np" "$tool" "$mesh" $hier --finest-output "$tmp/shared.sparse.h5" --timings-json "$tmp/shared.json" \
  -o "$tmp/shared.hier.h5"
"$build/bin/gf-diff" --rtol 0 --atol 0 "$tmp/one.hier.h5" "$tmp/shared.hier.h5"
"$build/bin/gf-diff" --rtol 0 --atol 0 "$tmp/one.sparse.h5" "$tmp/shared.sparse.h5"
for key in sampled_rms_error sampled_max_error_lower_bound kept_blocks; do
  a=$(grep -o "\"$key\": [^,}]*" "$tmp/one.json") b=$(grep -o "\"$key\": [^,}]*" "$tmp/shared.json")
  if [ -z "$a" ] || [ "$a" != "$b" ]; then echo "FAIL: $key: '$a' vs '$b'"; exit 1; fi
done
echo "np $np, --hierarchy --finest-output --sample-errors: equal to the one-process models"
# The golden file is gf-threshold's: its provenance `parameters` are gf-threshold's, not gf-precompute's
# (formats/gf-sparse-greens.md), and that attribute is the one difference gf-diff may report.
"$mpirun" -np "$np" "$tool" "$mesh" --poisson 0.25 --scheme lifted-butterfly --epsilon 0.1 -q -o "$tmp/shared.h5"
rc=0
"$build/bin/gf-diff" "$src/tests/golden/sparse_icosahedron_L1.h5" "$tmp/shared.h5" >"$tmp/diff" 2>&1 || rc=$?
if [ "$rc" != 0 ] && ! { grep -q "differ (1 difference)" "$tmp/diff" && grep -q "^/: attribute 'parameters' differs" "$tmp/diff"; }; then
  cat "$tmp/diff"
  exit 1
fi
echo "np $np: equal to tests/golden/sparse_icosahedron_L1.h5 (to gf-diff's 1e-12, the provenance parameters aside)"
