#!/usr/bin/env bash
# CTest smoke run of one fuzz target: replay the seeds and run N mutations (new inputs go to a
# scratch folder, never into the committed corpus). Usage: smoke.sh TARGET CORPUS_DIR SCRATCH_DIR N
set -euo pipefail
target=$1 corpus=$2 scratch=$3 runs=$4
rm -rf "$scratch" && mkdir -p "$scratch"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$(dirname "$0")/lsan.supp}
export OPENBLAS_NUM_THREADS=1
exec "$target" -runs="$runs" -seed=1 -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=30 \
  -artifact_prefix="$scratch/" "$scratch" "$corpus"
