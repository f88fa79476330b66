#!/usr/bin/env bash
# run_shared_refusals.sh BUILD MPIRUN: under mpirun with 2 ranks, gf-precompute refuses what it cannot
# share (dense GFs, the budget, a mesh on standard input) with a usage message, and a
# mesh file that is not there with the file's name; the job fails (nonzero) and no output file is
# left behind.
set -euo pipefail
build=$1 mpirun=$2
src=$(cd "$(dirname "$0")/../.." && pwd)
. "$src/tests/cluster/mpi_env.sh"
mesh=$src/tests/golden/subdivide_icosahedron_L1.h5
tool=$build/bin/gf-precompute
expect_refusal() {  # expect_refusal TEXT ARGS...: the job fails, says TEXT, writes no output
  local text=$1
  shift
  rc=0
  "$mpirun" -np 2 "$tool" "$@" -o "$tmp/out.h5" </dev/null >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
  if [ "$rc" = 0 ]; then echo "FAIL: accepted: $*"; exit 1; fi
  if ! grep -q -- "$text" "$tmp/stderr"; then echo "FAIL: no '$text' for: $*"; cat "$tmp/stderr"; exit 1; fi
  if [ -e "$tmp/out.h5" ]; then echo "FAIL: an output file after: $*"; exit 1; fi
  echo "refused (exit $rc): $*"
}
expect_refusal "the dense GFs are made by one process" "$mesh"
expect_refusal "needs every column at once" "$mesh" --rms-target 0.05
expect_refusal "not standard input" - --epsilon 0.05
expect_refusal "no_such_mesh.h5" "$tmp/no_such_mesh.h5" --epsilon 0.05
