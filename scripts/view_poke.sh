#!/usr/bin/env bash
# view_poke.sh TOOLS MODEL [SCREENSHOT.png [COMPRESSED]]: starts gf-view (from the folder TOOLS) on
# MODEL (and COMPRESSED, the page's second model) on a free port, and pokes it in headless Debian
# chromium with tests/view/poke_in_chromium.mjs: a mouse drag, the force the page shows against
# gf-simulate --stream's for the same command, force mode, the pixels under the probe; then the
# screenshot. Used by the browser test (tests/view/run_browser_test.sh) and by Makefile.models for
# the large models (NAME/view.png).
# Exit 0 passed, 1 failed, 77 skipped (no chromium, node or playwright-core, or chromium cannot start;
# the reason is printed).
set -euo pipefail
tools=$1
model=$2
shot=${3:-}
compressed=${4:-}
src=$(cd "$(dirname "$0")/.." && pwd)
[ -x /usr/bin/chromium ] || [ -n "${GF_CHROMIUM:-}" ] || { echo "SKIP: no /usr/bin/chromium (scripts/install-deps.sh installs it)"; exit 77; }
command -v node >/dev/null || { echo "SKIP: no node (scripts/install-deps.sh installs it)"; exit 77; }
[ -d "$src/lib/view/web/node_modules/playwright-core" ] || { echo "SKIP: no playwright-core (npm ci in lib/view/web)"; exit 77; }
log=$(mktemp)
server=
cleanup() {
  if [ -n "$server" ]; then
    kill "$server" 2>/dev/null || true
    wait "$server" 2>/dev/null || true
  fi
  rm -f "$log"
}
trap cleanup EXIT
"$tools/gf-view" "$model" ${compressed:+"$compressed"} --port 0 -q 2>"$log" &
server=$!
# A large model takes a while to load: up to 10 minutes.
for _ in $(seq 6000); do
  grep -q '^gf-view: serving ' "$log" && break
  kill -0 "$server" 2>/dev/null || { cat "$log" >&2; exit 1; }
  sleep 0.1
done
url=$(sed -n 's/^gf-view: serving //p' "$log" | head -1)
[ -n "$url" ] || { echo "gf-view did not start" >&2; cat "$log" >&2; exit 1; }
rc=0
node "$src/tests/view/poke_in_chromium.mjs" "$url" "$model" "$tools/gf-simulate" "$shot" "$compressed" || rc=$?
kill -0 "$server" 2>/dev/null || { echo "gf-view died during the poke" >&2; cat "$log" >&2; exit 1; }
exit $rc
