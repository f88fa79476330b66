#!/usr/bin/env bash
# run_browser_test.sh BUILD [SCREENSHOT.png [LEVELS]]: builds a small model (the icosahedron's Loop
# sphere at LEVELS levels, 2 by default, dense and thresholded), starts gf-view on a free port with
# both, and runs
# poke_in_chromium.mjs against it (scripts/view_poke.sh).
# Exit 0 passed, 1 failed, 77 skipped (no chromium, node or playwright-core, or chromium cannot start
# here; the reason is printed).
set -euo pipefail
build=$1
shot=${2:-}
levels=${3:-2}
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../.." && pwd)
tools=$build/bin
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$tools/gf-subdivide" "$src/examples/icosahedron.obj" --levels "$levels" --fix lowest:0.15 -q -o "$work/ico.mesh.h5"
"$tools/gf-precompute" "$work/ico.mesh.h5" -q -o "$work/ico.greens.h5"
# The compressed model beside it, for the page's model switch.
"$tools/gf-wavelet" "$work/ico.greens.h5" -q -o "$work/ico.wavelet.h5"
"$tools/gf-threshold" "$work/ico.wavelet.h5" -e 0.05 -q -o "$work/ico.sparse.h5"
rc=0
bash "$src/scripts/view_poke.sh" "$tools" "$work/ico.greens.h5" "$shot" "$work/ico.sparse.h5" || rc=$?
exit $rc
