# libgf, built as components split by what they link (docs/architecture.md draws the graph):
#
#   gf::runtime     core/, the subdivision-mesh data of mesh/, wavelets/, formats/, models/ and
#                   runtime/:
#                   everything a program needs to load a model and simulate it. Eigen, HDF5,
#                   LAPACK/BLAS and libcrypto (the SHA-256 of provenance attributes) only.
#   gf::mesh        mesh readers (CGAL for PLY/STL), procedural shapes, scan fitting (CGAL).
#   gf::bem         the collocation BEM (paper §3-4).
#   gf::fem         the finite element backend: TetGen meshes, CHOLMOD factorisations.
#   gf::precompute  what gf-precompute orchestrates: BEM or FEM dispatch, the memory plan, the
#                   discretisation record (nlohmann-json),
#                   and the reference problem's direct solvers rebuilt from a model.
#   gf::studies     measurements behind gf-stats and the benchmarks (Table II, degradation).
#   gf::capi        the C API for real-time embedding (gf/gf.h, C linkage): links gf::runtime only,
#                   and a C program needs neither Eigen nor fmt to use it.
#   gf::gf          all of the above, for the tools and for programs that want everything.
#
# Each component is one shared library (libgf_runtime.so, ...) so that a haptics program that
# links gf::runtime loads neither CGAL's dependencies, TetGen nor CHOLMOD.

configure_file(gf/core/version.h.in ${CMAKE_BINARY_DIR}/generated/gf/core/version.h @ONLY)

set(GF_COMPONENTS)
# gf_component(NAME DIRS dir... [SOURCES file...] [EXCLUDE file...] [PUBLIC dep...] [PRIVATE dep...])
function(gf_component name)
  cmake_parse_arguments(arg "" "" "DIRS;SOURCES;EXCLUDE;PUBLIC;PRIVATE" ${ARGN})
  set(sources ${arg_SOURCES})
  foreach(dir ${arg_DIRS})
    file(GLOB found CONFIGURE_DEPENDS ${dir}/*.cpp)
    list(APPEND sources ${found})
  endforeach()
  foreach(file ${arg_EXCLUDE})
    list(REMOVE_ITEM sources ${file})
  endforeach()
  add_library(gf_${name} SHARED ${sources})
  add_library(gf::${name} ALIAS gf_${name})
  set_target_properties(gf_${name} PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
                                              EXPORT_NAME ${name})
  target_include_directories(gf_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/gf>)
  target_link_libraries(gf_${name} PUBLIC ${arg_PUBLIC} PRIVATE ${arg_PRIVATE})
  target_compile_definitions(gf_${name} PRIVATE CGAL_DISABLE_ROUNDING_MATH_CHECK)
  install(TARGETS gf_${name} EXPORT gfTargets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  set(GF_COMPONENTS ${GF_COMPONENTS} ${name} PARENT_SCOPE)
endfunction()

set(src ${CMAKE_CURRENT_SOURCE_DIR})
set(mesh_runtime ${src}/mesh/support.cpp ${src}/mesh/loop_subdivide.cpp
                 ${src}/mesh/closed_manifold.cpp)

gf_component(runtime
  DIRS ${src}/core ${src}/wavelets ${src}/models ${src}/runtime ${PROJECT_SOURCE_DIR}/formats
  SOURCES ${mesh_runtime}
  PUBLIC Eigen3::Eigen fmt::fmt
  PRIVATE ${HDF5_C_LIBRARIES} OpenSSL::Crypto ${LAPACK_LIBRARIES} ${BLAS_LIBRARIES} Threads::Threads)
target_include_directories(gf_runtime PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(gf_runtime PRIVATE ${HDF5_DEFINITIONS})
# Eigen types cross the library interface: fix their alignment (64 bytes, the largest any x86
# vector extension asks for; Eigen never aligns less than its packets) so that programs built without
# -march=native (or with other vector extensions) agree with libgf on the layout of every type.
target_compile_definitions(gf_runtime PUBLIC EIGEN_MAX_ALIGN_BYTES=64 EIGEN_MAX_STATIC_ALIGN_BYTES=64)

gf_component(mesh DIRS ${src}/mesh EXCLUDE ${mesh_runtime}
  PUBLIC gf_runtime PRIVATE CGAL::CGAL)

gf_component(bem DIRS ${src}/bem
  PUBLIC gf_runtime PRIVATE ${LAPACK_LIBRARIES} ${BLAS_LIBRARIES} Threads::Threads)
# The hierarchical-matrix solver (gf/bem/bem_hmatrix.h) links hmat-oss (GPL-2.0-or-later) when it is
# found; without it gf_bem builds all the same and `--solver hmatrix` says that the build lacks it.
option(GF_WITH_HMATRIX "Build the hierarchical-matrix BEM solver when hmat-oss (libhmat-oss-dev) is found" ON)
if(GF_WITH_HMATRIX)
  find_package(HMAT CONFIG QUIET)
endif()
if(GF_WITH_HMATRIX AND HMAT_FOUND)
  target_link_libraries(gf_bem PRIVATE HMAT::hmat)
  target_compile_definitions(gf_bem PRIVATE GF_HAVE_HMAT)
  message(STATUS "gf: hierarchical-matrix solver with hmat-oss ${HMAT_VERSION}")
else()
  message(STATUS "gf: no hierarchical-matrix solver (GF_WITH_HMATRIX=${GF_WITH_HMATRIX}, hmat-oss found: ${HMAT_FOUND})")
endif()

gf_component(fem DIRS ${src}/fem
  PUBLIC gf_runtime PRIVATE ${LAPACK_LIBRARIES} ${BLAS_LIBRARIES} Threads::Threads)
find_library(CHOLMOD_LIBRARY cholmod)
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
if(CHOLMOD_LIBRARY AND CHOLMOD_INCLUDE_DIR)
  target_include_directories(gf_fem PRIVATE ${CHOLMOD_INCLUDE_DIR})
  target_link_libraries(gf_fem PRIVATE ${CHOLMOD_LIBRARY})
endif()
find_library(TET_LIBRARY tet)
if(TET_LIBRARY)
  target_link_libraries(gf_fem PRIVATE ${TET_LIBRARY})
  target_compile_definitions(gf_fem PRIVATE TETLIBRARY)
endif()

find_package(nlohmann_json 3 REQUIRED)  # header-only: the reader of the GF files' discretisation record
gf_component(precompute DIRS ${src}/precompute
  PUBLIC gf_runtime gf_bem gf_fem PRIVATE ${HDF5_C_LIBRARIES} nlohmann_json::nlohmann_json)
target_include_directories(gf_precompute PRIVATE ${HDF5_INCLUDE_DIRS})

gf_component(studies DIRS ${src}/studies
  PUBLIC gf_runtime PRIVATE ${HDF5_C_LIBRARIES})
target_include_directories(gf_studies PRIVATE ${HDF5_INCLUDE_DIRS})

gf_component(capi DIRS ${src}/capi PRIVATE gf_runtime)

# gf::cluster (GF_MPI=ON only): gf-precompute's runs over the ranks of an MPI job. MPI stays private
# (its headers name no MPI type), so that a program links it through gf::cluster alone.
if(GF_MPI)
  gf_component(cluster DIRS ${src}/cluster PUBLIC gf_precompute PRIVATE MPI::MPI_CXX)
  target_compile_definitions(gf_cluster PUBLIC GF_MPI)
endif()

add_library(gf INTERFACE)
add_library(gf::gf ALIAS gf)
target_link_libraries(gf INTERFACE gf_runtime gf_mesh gf_bem gf_fem gf_precompute gf_studies gf_capi
                                   $<$<BOOL:${GF_MPI}>:gf_cluster>)
install(TARGETS gf EXPORT gfTargets)
set(GF_COMPONENTS ${GF_COMPONENTS} PARENT_SCOPE)

# Installed headers keep the source tree's paths: <gf/runtime/simulator.h>, and the formats' under
# gf/ (<formats/greens_file.h> resolves through include/gf).
install(DIRECTORY gf/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/gf FILES_MATCHING PATTERN "*.h")
install(FILES ${CMAKE_BINARY_DIR}/generated/gf/core/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/gf/core)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/formats/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/gf/formats
        FILES_MATCHING PATTERN "*.h")

# gf::view: gf-view's server (Boost.Beast over Asio, header-only) and its page, with three.js
# embedded at build time. Built when Boost's headers are found and the page's npm packages are
# installed (scripts/install-deps.sh runs npm ci in lib/view/web); not part of gf::gf, nor installed
# as a library for others: gf-view is its one user.
option(GF_BUILD_VIEW "Build gf-view (needs Boost >= 1.74 and npm ci in lib/view/web)" ON)
set(GF_VIEW_WEB ${src}/view/web)
set(GF_VIEW_FILES
  "/index.html|text/html|${GF_VIEW_WEB}/index.html"
  "/app.js|text/javascript|${GF_VIEW_WEB}/app.js"
  "/three.module.js|text/javascript|${GF_VIEW_WEB}/node_modules/three/build/three.module.js"
  "/three.core.js|text/javascript|${GF_VIEW_WEB}/node_modules/three/build/three.core.js"
  "/addons/math/Lut.js|text/javascript|${GF_VIEW_WEB}/node_modules/three/examples/jsm/math/Lut.js"
  "/addons/controls/OrbitControls.js|text/javascript|${GF_VIEW_WEB}/node_modules/three/examples/jsm/controls/OrbitControls.js"
  "/LICENSE.three.txt|text/plain|${GF_VIEW_WEB}/node_modules/three/LICENSE")
set(GF_VIEW_ENABLED OFF)
if(GF_BUILD_VIEW)
  find_package(Boost 1.74 CONFIG COMPONENTS headers)
  if(NOT Boost_FOUND)
    message(STATUS "gf-view: not built (Boost's headers not found: apt-get install libboost-dev)")
  elseif(NOT EXISTS ${GF_VIEW_WEB}/node_modules/three/build/three.module.js)
    message(STATUS "gf-view: not built (three.js is not installed: run scripts/install-deps.sh, or npm ci in lib/view/web)")
  else()
    set(GF_VIEW_ENABLED ON)
  endif()
endif()
set(GF_VIEW_ENABLED ${GF_VIEW_ENABLED} PARENT_SCOPE)
if(GF_VIEW_ENABLED)
  set(assets_cpp ${CMAKE_BINARY_DIR}/generated/view_assets.cpp)
  set(asset_files)
  foreach(entry ${GF_VIEW_FILES})
    string(REPLACE "|" ";" parts "${entry}")
    list(GET parts 2 f)
    list(APPEND asset_files ${f})
  endforeach()
  set(assets_list ${CMAKE_BINARY_DIR}/generated/view_assets_list.cmake)
  file(CONFIGURE OUTPUT ${assets_list} CONTENT "set(FILES \"${GF_VIEW_FILES}\")\n")
  add_custom_command(OUTPUT ${assets_cpp}
    COMMAND ${CMAKE_COMMAND} -DOUT=${assets_cpp} -DLIST=${assets_list} -P ${src}/view/embed_assets.cmake
    VERBATIM
    DEPENDS ${asset_files} ${src}/view/embed_assets.cmake ${assets_list}
    COMMENT "Embedding gf-view's page and three.js")
  set_source_files_properties(${assets_cpp} PROPERTIES OBJECT_DEPENDS "${asset_files}")
  add_library(gf_view SHARED ${src}/view/view_server.cpp ${src}/view/view_protocol.cpp ${assets_cpp})
  add_library(gf::view ALIAS gf_view)
  set_target_properties(gf_view PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
  target_include_directories(gf_view PRIVATE ${src}/view)
  target_link_libraries(gf_view PUBLIC gf_runtime PRIVATE Boost::headers Threads::Threads)
  # Asio without Boost.System's library (header-only since 1.69), and no deprecated interfaces.
  target_compile_definitions(gf_view PRIVATE BOOST_ASIO_NO_DEPRECATED BOOST_ERROR_CODE_HEADER_ONLY)
  install(TARGETS gf_view LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()
