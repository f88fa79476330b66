# Sourced by the MPI tests: Open MPI as root (CI runs as root), more ranks than cores allowed, one
# OpenBLAS thread per rank, and a temporary folder removed on exit.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_rmaps_base_oversubscribe=1
export OPENBLAS_NUM_THREADS=1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
