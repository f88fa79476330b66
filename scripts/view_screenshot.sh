#!/usr/bin/env bash
# view_screenshot.sh BUILD: refreshes docs/img/view.png, the README's picture of gf-view, by the
# browser test (tests/view/run_browser_test.sh) on the 642-vertex sphere.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/tests/view/run_browser_test.sh" "$1" "$root/docs/img/view.png" 3
