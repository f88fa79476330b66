#!/usr/bin/env bash
# Runs fuzz campaigns: every target (or those named) for SECONDS each under ASan + UBSan, JOBS at a
# time, with the seed corpus fuzz/corpus/<target>/ read-only (new inputs go to WORK/<target>/, crash
# reproducers to WORK/artifacts/). Prints one line of figures per target and keeps each log.
#
# Usage: fuzz/run_campaigns.sh FUZZ_BUILD_DIR WORK [SECONDS=600] [JOBS=2] [TARGET...]
#   FUZZ_BUILD_DIR: a build configured with --preset fuzz (or -DGF_FUZZ=ON with clang)
# Replay a reproducer: FUZZ_BUILD_DIR/bin/<target> WORK/artifacts/<target>-crash-...
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=$(cd "${1:?usage: run_campaigns.sh FUZZ_BUILD_DIR WORK [SECONDS] [JOBS] [TARGET...]}" && pwd)
work=${2:?usage: run_campaigns.sh FUZZ_BUILD_DIR WORK [SECONDS] [JOBS] [TARGET...]}
seconds=${3:-600}
jobs=${4:-2}
shift $(( $# < 4 ? $# : 4 ))
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(fuzz_mesh_obj fuzz_mesh_off fuzz_mesh_ply fuzz_mesh_stl
           fuzz_h5_mesh fuzz_h5_greens fuzz_h5_wavelet fuzz_h5_sparse fuzz_h5_frames fuzz_h5_hier
           fuzz_h5edit_mesh fuzz_h5edit_greens fuzz_h5edit_wavelet fuzz_h5edit_sparse fuzz_h5edit_frames fuzz_h5edit_hier
           fuzz_commands)
fi
mkdir -p "$work/artifacts" "$work/logs"
work=$(cd "$work" && pwd)
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$here/lsan.supp}
export OPENBLAS_NUM_THREADS=1

run_one() {
  local t=$1
  mkdir -p "$work/$t"
  local log="$work/logs/$t.log" rc=0
  "$build/bin/$t" -max_total_time="$seconds" -timeout=30 -rss_limit_mb=2048 -malloc_limit_mb=1024 \
    -print_final_stats=1 -artifact_prefix="$work/artifacts/$t-" "$work/$t" "$here/corpus/$t" > "$log" 2>&1 || rc=$?
  local execs cov ft units rss
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | awk '{print $2}' | tail -1)
  rss=$(grep -o 'stat::peak_rss_mb: *[0-9]*' "$log" | awk '{print $2}' | tail -1)
  units=$(grep -o 'stat::new_units_added: *[0-9]*' "$log" | awk '{print $2}' | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | awk '{print $2}' | tail -1)
  ft=$(grep -o 'ft: [0-9]*' "$log" | awk '{print $2}' | tail -1)
  printf '%-22s exit %-3s executions %-9s cov %-6s ft %-7s new_units %-6s corpus %-5s peak_rss_mb %-5s %s\n' "$t" "$rc" "${execs:-?}" \
    "${cov:-?}" "${ft:-?}" "${units:-?}" "$(ls "$work/$t" | wc -l)" "${rss:-?}" \
    "$(ls "$work/artifacts" | grep "^$t-" | head -3 | tr '\n' ' ')"
}
export -f run_one
export build work seconds here
printf '%s\n' "${targets[@]}" | xargs -P "$jobs" -I{} bash -c 'run_one {}'
