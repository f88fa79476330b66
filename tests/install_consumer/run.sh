#!/usr/bin/env bash
# run.sh BUILD all|runtime|capi: installs the build into a scratch prefix and builds a program outside
# the project with find_package(gf), in a tree built without the project's flags.
#   all:     links gf::gf; subdivides, writes and reads a file.
#   capi:    find_package(gf COMPONENTS capi) from a C-only project (examples/haptic_loop.c, which
#            must run 1 s at 1 kHz and exit 2 on bad arguments) and from a C++ one (capi/cxx),
#            whose force on the tool must be minus gf-simulate --stream's for the same sphere (to
#            1e-9); neither may link CGAL's libraries, TetGen, CHOLMOD or the other components.
#   runtime: links only gf::runtime; loads a model and presses a sphere into it. It must not have
#            CGAL's libraries (gmp, mpfr), TetGen or CHOLMOD on its link line nor among the
#            libraries it loads, and its force must equal gf-simulate --stream's for the same
#            sphere, digit for digit.
set -euo pipefail
build=$1
which=${2:-all}
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" >/dev/null
if [ "$which" = all ]; then
  cmake -S "$here" -B "$work/build" -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$work/build" >/dev/null
  "$work/build/consumer" "$work/out.h5"
  exit 0
fi

if [ "$which" = capi ]; then
  tools=$build/bin
  cmake -S "$here/capi/c" -B "$work/c" -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$work/c" >/dev/null
  cmake -S "$here/capi/cxx" -B "$work/cxx" -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$work/cxx" >/dev/null
  for target in c/CMakeFiles/haptic_loop.dir cxx/CMakeFiles/capi_cxx_consumer.dir; do
    link=$(cat "$work/$target/link.txt")
    for lib in cgal gmp mpfr tet cholmod gf_mesh gf_bem gf_fem gf_precompute gf_studies; do
      grep -qi "lib$lib" <<<"$link" && { echo "run.sh: $target links lib$lib" >&2; echo "$link" >&2; exit 1; }
    done
  done
  "$tools/gf-subdivide" "$here/../../examples/icosahedron.obj" --levels 2 --fix lowest:0.15 -q \
    --export-mesh "$work/model.obj" -o "$work/model.mesh.h5"
  "$tools/gf-precompute" "$work/model.mesh.h5" -q -o "$work/model.greens.h5"
  set +e
  "$work/c/haptic_loop" >/dev/null 2>&1
  code=$?
  set -e
  [ "$code" = 2 ] || { echo "run.sh: haptic_loop without arguments exited $code, not 2" >&2; exit 1; }
  out=$("$work/c/haptic_loop" "$work/model.greens.h5" 1)
  echo "$out"
  grep -q "deadline misses" <<<"$out" || { echo "run.sh: haptic_loop printed no summary" >&2; exit 1; }
  cz=$(awk '$1 == "v" && ($4 > top || top == "") {top = $4} END {printf "%.17g", top + 0.5 - 0.02}' "$work/model.obj")
  got=$("$work/cxx/capi_cxx_consumer" "$work/model.greens.h5" 0 0 "$cz")
  want=$(printf 'probe sphere 0 0 %s 0.5\nsolve\n' "$cz" | "$tools/gf-simulate" "$work/model.greens.h5" --stream | tail -1)
  echo "C API consumer: $got"
  echo "gf-simulate:    $want"
  awk -v g="$got" -v w="$want" 'BEGIN {
    split(g, a, " "); split(w, b, " ");
    scale = sqrt(b[3] * b[3] + b[4] * b[4] + b[5] * b[5]);
    for (i = 0; i < 3; ++i) { d = a[2 + i] + b[3 + i]; if (d < 0) d = -d; if (!(d <= 1e-9 * scale)) exit 1 }
  }' || { echo "run.sh: the C API's force is not minus gf-simulate's" >&2; exit 1; }
  exit 0
fi

cmake -S "$here/runtime" -B "$work/runtime" -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$work/runtime" >/dev/null
link=$(cat "$work/runtime/CMakeFiles/runtime_consumer.dir/link.txt")
loaded=$(ldd "$work/runtime/runtime_consumer")
fail() {
  echo "run.sh: the runtime-only consumer $1" >&2
  printf '%s\n%s\n' "$link" "$loaded" >&2
  exit 1
}
# What CGAL links (gmp, mpfr), TetGen, CHOLMOD and the other gf components: not on its link line.
for lib in cgal gmp mpfr tet cholmod gf_mesh gf_bem gf_fem gf_precompute gf_studies; do
  grep -qi "lib$lib" <<<"$link" && fail "has lib$lib on its link line"
done
# Nor loaded at run time. (libgmp may be: Debian's libhdf5 loads it through libcurl and GnuTLS.)
for lib in mpfr tet cholmod gf_mesh gf_bem gf_fem gf_precompute gf_studies; do
  grep -qi "lib$lib" <<<"$loaded" && fail "loads lib$lib"
done

tools=$build/bin
"$tools/gf-subdivide" "$here/../../examples/icosahedron.obj" --levels 2 --fix lowest:0.15 -q \
  --export-mesh "$work/model.obj" -o "$work/model.mesh.h5"
"$tools/gf-precompute" "$work/model.mesh.h5" -q -o "$work/model.greens.h5"
# The sphere touches the top (z = max) 0.02 deep.
cz=$(awk '$1 == "v" && ($4 > top || top == "") {top = $4} END {printf "%.17g", top + 0.5 - 0.02}' "$work/model.obj")
got=$("$work/runtime/runtime_consumer" "$work/model.greens.h5" 0 0 "$cz")
want=$(printf 'probe sphere 0 0 %s 0.5\nsolve\n' "$cz" | "$tools/gf-simulate" "$work/model.greens.h5" --stream | tail -1)
echo "runtime consumer: $got"
echo "gf-simulate:      $want"
gf=$(awk '{print $2, $3, $4}' <<<"$got")
sim=$(awk '{print $3, $4, $5}' <<<"$want")
[ "$gf" = "$sim" ] || { echo "run.sh: forces differ" >&2; exit 1; }
