# Benchmarks print figures; they are run by hand or by `make bench`, never by the tests.
file(GLOB GF_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
set(GF_BENCH_TARGETS)
get_filename_component(GF_SHARED_MODELS ${PROJECT_SOURCE_DIR}/../shared/models ABSOLUTE)
foreach(src ${GF_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE gf benchmark::benchmark CGAL::CGAL)
  target_compile_definitions(${name} PRIVATE GF_SHARED_MODELS="${GF_SHARED_MODELS}" GF_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CGAL_DISABLE_ROUNDING_MATH_CHECK)
  list(APPEND GF_BENCH_TARGETS ${name})
endforeach()
add_custom_target(bench DEPENDS ${GF_BENCH_TARGETS})
