find_package(GTest REQUIRED)
include(GoogleTest)
# Test data locations, passed to the tests: the project's own files, and the optional scans.
get_filename_component(GF_SHARED_MODELS ${PROJECT_SOURCE_DIR}/../shared/models ABSOLUTE)
# The helpers every test shares (scratch folders, running tools, the optional scans; the
# fixtures' headers), compiled once.
add_library(gf_test_support STATIC support/test_support.cpp)
target_include_directories(gf_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_compile_definitions(gf_test_support PUBLIC
  GF_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GF_BINARY_DIR="${CMAKE_BINARY_DIR}"
  GF_TOOLS_DIR="${CMAKE_BINARY_DIR}/bin"
  GF_SHARED_MODELS="${GF_SHARED_MODELS}"
  CGAL_DISABLE_ROUNDING_MATH_CHECK)

# One executable per tests/<folder>/test_*.cpp; the folders mirror lib/ (and tools/).
file(GLOB GF_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/test_*.cpp)
if(NOT GF_VIEW_ENABLED)
  list(FILTER GF_TEST_SOURCES EXCLUDE REGEX "/view/test_[^/]*\\.cpp$")  # gf-view is not built (lib/CMakeLists.txt)
endif()
# The C API's tests link only the C API and what their models need (the runtime, the BEM;
# support/capi_models.h), so that the ThreadSanitizer preset (CMakePresets.json: tsan) compiles
# no CGAL, TetGen or CHOLMOD code: they are added here, not with the others.
list(FILTER GF_TEST_SOURCES EXCLUDE REGEX "/capi/test_[a-z_]*\\.cpp$")
foreach(name test_capi test_capi_allocations test_capi_threads)
  add_executable(${name} capi/${name}.cpp)
  target_link_libraries(${name} PRIVATE gf_capi gf_runtime gf_bem gf_test_support GTest::gtest GTest::gtest_main
                                        Threads::Threads)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endforeach()
foreach(src ${GF_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE gf gf_test_support GTest::gtest GTest::gtest_main CGAL::CGAL Threads::Threads)
  target_include_directories(${name} PRIVATE ${HDF5_INCLUDE_DIRS})
  if(src MATCHES "/view/")
    target_link_libraries(${name} PRIVATE gf_view Boost::headers)
    target_compile_definitions(${name} PRIVATE BOOST_ASIO_NO_DEPRECATED BOOST_ERROR_CODE_HEADER_ONLY)
    add_dependencies(${name} gf-view)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "GF_SHARED_MODELS=${GF_SHARED_MODELS}")
endforeach()

# gf-view in a real browser: headless Debian chromium (SwiftShader's WebGL) driven by the pinned
# playwright-core (lib/view/web/package-lock.json); skipped, with the reason, only where chromium,
# node or the npm packages are missing or chromium cannot start.
if(GF_VIEW_ENABLED)
  add_test(NAME View.PokeInChromiumMatchesStreamForce
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/view/run_browser_test.sh ${CMAKE_BINARY_DIR})
  set_tests_properties(View.PokeInChromiumMatchesStreamForce PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()

# find_package(gf) from an installed tree, in programs built without the project's flags: one that
# links everything, and one that links only the runtime (its link line is checked).
add_test(NAME Install.ConsumerOfEveryComponentBuildsAndRuns
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer/run.sh ${CMAKE_BINARY_DIR} all)
add_test(NAME Install.CapiConsumersInCAndCxxProbeWithoutCgalTetgenOrCholmod
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer/run.sh ${CMAKE_BINARY_DIR} capi)
add_test(NAME Install.RuntimeOnlyConsumerPokesWithoutCgalTetgenOrCholmod
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer/run.sh ${CMAKE_BINARY_DIR} runtime)

# Habits every commit keeps: one formatter, and every docs/algorithms.md citation resolves.
find_program(GF_CLANG_FORMAT clang-format)
if(GF_CLANG_FORMAT)
  add_test(NAME Style.EveryCppFileIsClangFormatted
           COMMAND bash -c "git ls-files '*.cpp' '*.h' '*.c' | xargs ${GF_CLANG_FORMAT} --dry-run -Werror"
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endif()

# A long --stream run in miniature (docs/hardening.md; the 10^6-command run is the same script):
# random valid and invalid commands, contact on and off, on a dense and a thresholded model; every
# reply well-formed, no crash. Needs python3 (scripts/install-deps.sh installs it).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME Layering.LibraryDependenciesRunOneWay
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_layering.py ${PROJECT_SOURCE_DIR})
  add_test(NAME Docs.EveryAlgorithmsCitationResolves
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_citations.py ${PROJECT_SOURCE_DIR})
  foreach(kind dense sparse)
    add_test(NAME Hardening.LongStreamRun.${kind}
             COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/long_stream_run.py ${CMAKE_BINARY_DIR}
                     --commands 40000 --kind ${kind} --seed 7)
    set_tests_properties(Hardening.LongStreamRun.${kind} PROPERTIES TIMEOUT 600)
  endforeach()
endif()
