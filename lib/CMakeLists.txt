# libgf: every algorithm (lib/*.cpp) and the file formats' code (formats/*.cpp), one shared library.
file(GLOB GF_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp ${PROJECT_SOURCE_DIR}/formats/*.cpp)
file(GLOB GF_LIB_HEADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gf/*.h)
file(GLOB GF_FORMAT_HEADERS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/formats/*.h)

configure_file(gf/version.h.in ${CMAKE_BINARY_DIR}/generated/gf/version.h @ONLY)

add_library(gf SHARED ${GF_LIB_SOURCES})
add_library(gf::gf ALIAS gf)
set_target_properties(gf PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR} OUTPUT_NAME gf)
target_include_directories(gf PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/gf>)
target_include_directories(gf PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(gf
  PUBLIC Eigen3::Eigen fmt::fmt
  PRIVATE CGAL::CGAL ${HDF5_C_LIBRARIES} OpenSSL::Crypto ${LAPACK_LIBRARIES} ${BLAS_LIBRARIES} Threads::Threads)
target_compile_definitions(gf PRIVATE ${HDF5_DEFINITIONS} CGAL_DISABLE_ROUNDING_MATH_CHECK)
# Eigen types cross the library interface: fix their alignment (64 bytes, the largest any x86
# vector extension asks for; Eigen never aligns less than its packets) so that programs built without
# -march=native (or with other vector extensions) agree with libgf on the layout of every type.
target_compile_definitions(gf PUBLIC EIGEN_MAX_ALIGN_BYTES=64 EIGEN_MAX_STATIC_ALIGN_BYTES=64)

find_library(CHOLMOD_LIBRARY cholmod)
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
if(CHOLMOD_LIBRARY AND CHOLMOD_INCLUDE_DIR)
  target_include_directories(gf PRIVATE ${CHOLMOD_INCLUDE_DIR})
  target_link_libraries(gf PRIVATE ${CHOLMOD_LIBRARY})
endif()
find_library(TET_LIBRARY tet)
if(TET_LIBRARY)
  target_link_libraries(gf PRIVATE ${TET_LIBRARY})
  target_compile_definitions(gf PRIVATE TETLIBRARY)
endif()

install(TARGETS gf EXPORT gfTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${GF_LIB_HEADERS} ${CMAKE_BINARY_DIR}/generated/gf/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/gf)
install(FILES ${GF_FORMAT_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/gf/formats)
