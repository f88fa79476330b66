#!/usr/bin/env bash
# run_browser_test.sh BUILD [SCREENSHOT.png [LEVELS]]: builds a small model (the icosahedron's Loop
# sphere at LEVELS levels, 2 by default, dense and thresholded), starts gf-view on a free port with
# both, and runs
# poke_in_chromium.mjs against it.
# Exit 0 passed, 1 failed, 77 skipped (chromium cannot start here; the reason is printed).
set -euo pipefail
build=$1
shot=${2:-}
levels=${3:-2}
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../.." && pwd)
tools=$build/bin
work=$(mktemp -d)
server=
cleanup() {
  if [ -n "$server" ]; then
    kill "$server" 2>/dev/null || true
    wait "$server" 2>/dev/null || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT
[ -x /usr/bin/chromium ] || [ -n "${GF_CHROMIUM:-}" ] || { echo "SKIP: no /usr/bin/chromium (scripts/install-deps.sh installs it)"; exit 77; }
command -v node >/dev/null || { echo "SKIP: no node (scripts/install-deps.sh installs it)"; exit 77; }
[ -d "$src/lib/view/web/node_modules/playwright-core" ] || { echo "SKIP: no playwright-core (npm ci in lib/view/web)"; exit 77; }
"$tools/gf-subdivide" "$src/examples/icosahedron.obj" --levels "$levels" --fix lowest:0.15 -q -o "$work/ico.mesh.h5"
"$tools/gf-precompute" "$work/ico.mesh.h5" -q -o "$work/ico.greens.h5"
# The compressed model beside it, for the page's model switch.
"$tools/gf-wavelet" "$work/ico.greens.h5" -q -o "$work/ico.wavelet.h5"
"$tools/gf-threshold" "$work/ico.wavelet.h5" -e 0.05 -q -o "$work/ico.sparse.h5"
"$tools/gf-view" "$work/ico.greens.h5" "$work/ico.sparse.h5" --port 0 -q 2>"$work/server.log" &
server=$!
for _ in $(seq 100); do
  grep -q '^gf-view: serving ' "$work/server.log" && break
  kill -0 "$server" 2>/dev/null || { cat "$work/server.log" >&2; exit 1; }
  sleep 0.1
done
url=$(sed -n 's/^gf-view: serving //p' "$work/server.log" | head -1)
[ -n "$url" ] || { echo "gf-view did not start" >&2; cat "$work/server.log" >&2; exit 1; }
rc=0
node "$here/poke_in_chromium.mjs" "$url" "$work/ico.greens.h5" "$tools/gf-simulate" "$shot" "$work/ico.sparse.h5" || rc=$?
kill -0 "$server" 2>/dev/null || { echo "gf-view died during the test" >&2; cat "$work/server.log" >&2; exit 1; }
exit $rc
