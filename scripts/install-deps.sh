#!/usr/bin/env bash
# Installs the Debian 12 packages gf needs, only those that are missing. Idempotent; run as root.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  ccache             # rebuilds only what changed (CMakeLists.txt uses it where present)
  libeigen3-dev      # dense and sparse linear algebra at every interface
  libcli11-dev       # command-line parsing in tools/
  libhdf5-dev hdf5-tools  # the binary file formats; h5dump/h5diff for inspection and diffs
  libcgal-dev        # mesh readers (OBJ/OFF/PLY/STL), simplification, AABB trees, Loop reference
  libfmt-dev         # formatted messages and reports
  nlohmann-json3-dev # JSON reader (header-only) of the gf-greens discretisation record
  libopenblas-dev liblapack-dev liblapacke-dev  # threaded dense LU (dgetrf/dgetrs)
  libsuitesparse-dev # CHOLMOD sparse Cholesky (finite element backend)
  libhmat-oss-dev    # hierarchical matrices (ACA+, H-LU): gf-precompute --solver hmatrix (optional, GPL-2.0+)
  libssl-dev         # SHA-256 of input files (provenance attributes)
  libgtest-dev googletest  # unit and regression tests under CTest
  libbenchmark-dev   # bench/ targets
  libtet1.5-dev tetgen calculix-ccx  # tetrahedral meshes and the independent reference solver
  python3 gnuplot-nox povray fonts-dejavu-core  # Makefile.models paper/demo: results scripts, plots, pictures
  clang libclang-rt-14-dev  # fuzz/: libFuzzer (cmake --preset fuzz) and the corpus replays in the tests
  clang-format       # the one formatter; the test Style.EveryCppFileIsClangFormatted checks every file
  libboost-dev       # gf-view's server: Boost.Beast and Asio (header-only)
  chromium           # gf-view's browser test and benchmark (headless, WebGL by SwiftShader)
  openmpi-bin libhdf5-openmpi-dev  # the MPI build (cmake --preset mpi): mpirun, Open MPI and the parallel HDF5
)
# node and npm: Debian's nodejs and npm, unless a node with its own npm is installed already.
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  packages+=(nodejs npm)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present" >&2
else
  echo "install-deps: installing ${missing[*]}" >&2
  if [ "$(id -u)" -ne 0 ]; then
    echo "install-deps: need root to install packages (run with sudo)" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# gf-view's page and its browser test: three and playwright-core at the versions of the committed
# lockfile (npm ci: exactly those, checked against their integrity hashes). No browser is downloaded
# (playwright-core has no download step; the variable makes sure): the tests use Debian's chromium.
web="$(cd "$(dirname "$0")/.." && pwd)/lib/view/web"
if [ ! -d "$web/node_modules/three" ] || [ ! -d "$web/node_modules/playwright-core" ] ||
   [ "$web/package-lock.json" -nt "$web/node_modules/.package-lock.json" ]; then
  echo "install-deps: npm ci in $web" >&2
  (cd "$web" && PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --no-audit --no-fund)
fi
