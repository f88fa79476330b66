cmake_minimum_required(VERSION 3.25)
project(gf VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Multiresolution Green's function toolchain for interactive elastostatics")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# ccache, where installed, recompiles only what changed. Paths are hashed relative to the
# checkout (CCACHE_BASEDIR) so that two clones of the same commit on one machine share the cache.
if(NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(GF_CCACHE ccache)
  if(GF_CCACHE)
    set(gf_launcher env CCACHE_BASEDIR=${PROJECT_SOURCE_DIR} CCACHE_NOHASHDIR=1 ${GF_CCACHE})
    set(CMAKE_CXX_COMPILER_LAUNCHER ${gf_launcher})
    set(CMAKE_C_COMPILER_LAUNCHER ${gf_launcher})
  endif()
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(GF_NATIVE "Optimise for this machine's CPU (-march=native)" ON)
option(GF_BUILD_TESTS "Build the tests" ON)
option(GF_BUILD_BENCH "Build the benchmarks" ON)
option(GF_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GF_FUZZ "Build the libFuzzer targets in fuzz/ (clang only; everything with ASan + UBSan)" OFF)

# Release: fast, but IEEE-exact (no -ffast-math: golden files and round-off tests need it).
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
if(GF_NATIVE AND NOT GF_SANITIZE)
  add_compile_options($<$<CONFIG:Release>:-march=native>)
endif()
option(GF_WERROR "Treat warnings as errors" ON)
add_compile_options(-Wall -Wextra -Wshadow -Wconversion)
if(GF_WERROR)
  add_compile_options(-Werror)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND NOT GF_SANITIZE)
  # GCC 12's flow analysis reports warnings in code it inlined from system headers,
  # none of which is in gf's code: -W(maybe-)uninitialized and -Warray-bounds inside the AVX-512
  # intrinsics that Eigen's vectorised kernels expand to at -O3 -march=native, and -Wrestrict
  # inside std::string's operator+ (GCC bug 105329). They stay warnings (not errors) so that a
  # real one in gf's own code is still seen; the sanitizer build (-O1) keeps them as errors.
  add_compile_options(-Wno-error=maybe-uninitialized -Wno-error=uninitialized -Wno-error=array-bounds
                      -Wno-error=restrict)
endif()
if(GF_SANITIZE)
  # Line tables only (-g1): the sanitizers' stack traces need no more, and full debug information
  # of Eigen-heavy code under ASan made the build several times slower (too slow for CI).
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=address,undefined)
endif()
if(GF_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "GF_FUZZ needs clang's libFuzzer: CC=clang CXX=clang++ cmake -DGF_FUZZ=ON ... (docs/hardening.md)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
# GF_MPI=ON (CMakePresets.json: mpi; docs/cluster.md): gf-precompute runs under mpirun, its ranks
# sharing a run's GF columns. One process links one HDF5, so the whole tree then links Debian's
# parallel HDF5 (libhdf5-openmpi-dev, found through h5pcc) and Open MPI.
option(GF_MPI "Build gf-precompute for MPI jobs: Open MPI and the parallel HDF5 across the whole tree" OFF)
if(GF_MPI)
  set(HDF5_PREFER_PARALLEL TRUE)
endif()
find_package(HDF5 REQUIRED COMPONENTS C)
if(GF_MPI)
  if(NOT HDF5_IS_PARALLEL)
    message(FATAL_ERROR "GF_MPI=ON needs the parallel HDF5 (Debian: libhdf5-openmpi-dev); found a serial one: "
                        "${HDF5_C_LIBRARIES}")
  endif()
  find_package(MPI REQUIRED COMPONENTS C CXX)
  # The parallel HDF5's headers include mpi.h: every file that includes HDF5's sees MPI's too.
  list(APPEND HDF5_INCLUDE_DIRS ${MPI_C_INCLUDE_DIRS})
  list(APPEND HDF5_C_LIBRARIES MPI::MPI_C)
endif()
find_package(CGAL REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
find_package(Threads REQUIRED)
set(BLA_VENDOR OpenBLAS)
find_package(BLAS REQUIRED)
find_package(LAPACK REQUIRED)

add_subdirectory(lib)  # sets GF_COMPONENTS, used by cmake/gfConfig.cmake.in
add_subdirectory(tools)
add_subdirectory(examples)  # haptic_loop, the C API's example

if(GF_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GF_MPI)
  enable_testing()
  add_subdirectory(tests/cluster)  # the shared runs under mpirun at np = 1, 2 and 4
endif()
if(GF_FUZZ OR GF_BUILD_TESTS)
  enable_testing()
  add_subdirectory(fuzz)  # libFuzzer targets, or their corpus replays in the tests
endif()
if(GF_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  endif()
endif()

# Package config: find_package(gf) gives the imported target gf::gf.
include(CMakePackageConfigHelpers)
install(EXPORT gfTargets NAMESPACE gf:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gf)
configure_package_config_file(cmake/gfConfig.cmake.in ${CMAKE_BINARY_DIR}/gfConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gf)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/gfConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_BINARY_DIR}/gfConfig.cmake ${CMAKE_BINARY_DIR}/gfConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gf)
install(DIRECTORY formats/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/formats FILES_MATCHING PATTERN "*.md")
install(FILES LICENSE README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
