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

# gf-view's mouse-to-frame latency in headless chromium (bench/view_latency.mjs): on
# GF_VIEW_BENCH_MODEL, by default the dragon of the models build when it is there.
if(GF_VIEW_ENABLED)
  set(GF_VIEW_BENCH_MODEL ${PROJECT_SOURCE_DIR}/../dragon/models/dragon3.greens.h5 CACHE FILEPATH
      "Model for bench_view (bench/view_latency.mjs)")
  add_custom_target(bench_view
    COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/view_latency.mjs $<TARGET_FILE:gf-view> ${GF_VIEW_BENCH_MODEL}
    DEPENDS gf-view USES_TERMINAL
    COMMENT "gf-view latency on ${GF_VIEW_BENCH_MODEL}")
endif()
