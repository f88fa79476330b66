find_package(GTest REQUIRED)
include(GoogleTest)
# Test data locations, passed to the tests: the project's own files, and the optional scans.
get_filename_component(GF_SHARED_MODELS ${PROJECT_SOURCE_DIR}/../shared/models ABSOLUTE)
file(GLOB GF_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${GF_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/test_support.cpp)
  target_link_libraries(${name} PRIVATE gf GTest::gtest GTest::gtest_main CGAL::CGAL Threads::Threads)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
  target_compile_definitions(${name} PRIVATE
    GF_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GF_BINARY_DIR="${CMAKE_BINARY_DIR}"
    GF_TOOLS_DIR="${CMAKE_BINARY_DIR}/bin"
    GF_SHARED_MODELS="${GF_SHARED_MODELS}"
    CGAL_DISABLE_ROUNDING_MATH_CHECK)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "GF_SHARED_MODELS=${GF_SHARED_MODELS}")
endforeach()

# find_package(gf) from an installed tree, in a program built without the project's flags.
add_test(NAME InstallAndFindPackage COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer/run.sh ${CMAKE_BINARY_DIR})

# A long --stream run in miniature (docs/hardening.md; the 10^6-command run is the same script):
# random valid and invalid commands, contact on and off, on a dense and a thresholded model; every
# reply well-formed, no crash. Needs python3 (scripts/install-deps.sh installs it).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  foreach(kind dense sparse)
    add_test(NAME Hardening.LongStreamRun.${kind}
             COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/long_stream_run.py ${CMAKE_BINARY_DIR}
                     --commands 40000 --kind ${kind} --seed 7)
    set_tests_properties(Hardening.LongStreamRun.${kind} PROPERTIES TIMEOUT 600)
  endforeach()
endif()
