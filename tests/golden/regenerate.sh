#!/usr/bin/env bash
# Regenerates the golden files from tests/golden/commands.txt with the tools in BUILD_DIR/bin.
# Run it only when a change of output is intended, and say why in the commit message.
set -euo pipefail
build=${1:?usage: tests/golden/regenerate.sh BUILD_DIR}
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
grep -v '^#' tests/golden/commands.txt | grep -v '^\s*$' | while IFS= read -r line; do
  file=${line%%:*}
  cmd=${line#*: }
  tool=${cmd%% *}
  args=${cmd#* }
  args=${args//OUT/tests/golden/$file}
  echo "golden: $file" >&2
  # shellcheck disable=SC2086
  "$build/bin/$tool" $args -q
done
