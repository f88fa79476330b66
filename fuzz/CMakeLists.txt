# The fuzz targets (docs/hardening.md). One object per source, linked into one executable per file
# format or kind (the program name selects it), in one of two ways:
#  - GF_FUZZ=ON (clang, `--preset fuzz`): libFuzzer executables in bin/. Each is a CTest smoke
#    test that replays its corpus (fuzz/corpus/<target>/) and runs a few thousand mutations;
#    fuzz/run_campaigns.sh runs the long campaigns.
#  - otherwise, with the tests: the same targets linked with replay_main.cpp into bin/fuzz-replay/,
#    and a CTest test per target that replays its corpus (the seeds and every input a campaign
#    found to crash, kept as regressions). Any compiler; under the asan preset they run with ASan.
set(GF_FUZZ_CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
set(GF_FUZZ_SMOKE_RUNS 2000 CACHE STRING "Mutations per fuzz target in the CTest smoke run")

# The structure-aware HDF5 target reads its edit scripts with LLVM's header-only
# FuzzedDataProvider (Debian: libclang-rt-14-dev); a gcc build finds it there.
find_path(GF_FUZZED_DATA_PROVIDER_DIR fuzzer/FuzzedDataProvider.h
          PATHS /usr/lib/llvm-16/lib/clang/16/include /usr/lib/llvm-15/lib/clang/15.0.6/include
          /usr/lib/llvm-14/lib/clang/14.0.6/include /usr/lib/llvm-14/lib/clang/14/include)

# Only that header: clang's include folder also holds its own stddef.h and friends, which gcc must
# not see, so the build links the one header into a folder of its own.
if(GF_FUZZED_DATA_PROVIDER_DIR AND NOT GF_FUZZ)
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/include/fuzzer)
  file(CREATE_LINK ${GF_FUZZED_DATA_PROVIDER_DIR}/fuzzer/FuzzedDataProvider.h
       ${CMAKE_CURRENT_BINARY_DIR}/include/fuzzer/FuzzedDataProvider.h COPY_ON_ERROR SYMBOLIC)
endif()

function(gf_fuzz_object name source)
  add_library(${name} OBJECT ${source})
  target_link_libraries(${name} PRIVATE gf)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
  if(GF_FUZZED_DATA_PROVIDER_DIR AND NOT GF_FUZZ)
    target_include_directories(${name} SYSTEM PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/include)
  endif()
  target_compile_definitions(${name} PRIVATE GF_FUZZ_CORPUS="${GF_FUZZ_CORPUS}" CGAL_DISABLE_ROUNDING_MATH_CHECK)
endfunction()

function(gf_fuzz_target name object)
  if(GF_FUZZ)
    add_executable(${name} $<TARGET_OBJECTS:${object}>)
    target_link_libraries(${name} PRIVATE gf ${HDF5_C_LIBRARIES} ${BLAS_LIBRARIES})
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    add_test(NAME Fuzz.${name}
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/smoke.sh $<TARGET_FILE:${name}> ${GF_FUZZ_CORPUS}/${name}
                     ${CMAKE_CURRENT_BINARY_DIR}/smoke/${name} ${GF_FUZZ_SMOKE_RUNS})
    set_tests_properties(Fuzz.${name} PROPERTIES TIMEOUT 300)
  else()
    add_executable(replay_${name} $<TARGET_OBJECTS:${object}> replay_main.cpp)
    target_link_libraries(replay_${name} PRIVATE gf ${HDF5_C_LIBRARIES} ${BLAS_LIBRARIES})
    set_target_properties(replay_${name} PROPERTIES OUTPUT_NAME ${name} RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin/fuzz-replay)
    add_test(NAME FuzzReplay.${name} COMMAND replay_${name} ${GF_FUZZ_CORPUS}/${name})
    set_tests_properties(FuzzReplay.${name} PROPERTIES TIMEOUT 600 ENVIRONMENT "OPENBLAS_NUM_THREADS=1")
  endif()
endfunction()

gf_fuzz_object(fuzz_mesh_reader fuzz_mesh_reader.cpp)
gf_fuzz_object(fuzz_h5_image fuzz_h5_image.cpp)
gf_fuzz_object(fuzz_commands_object fuzz_commands.cpp)
foreach(ext obj off ply stl)
  gf_fuzz_target(fuzz_mesh_${ext} fuzz_mesh_reader)
endforeach()
foreach(kind mesh greens wavelet sparse frames hier)
  gf_fuzz_target(fuzz_h5_${kind} fuzz_h5_image)
endforeach()
gf_fuzz_target(fuzz_commands fuzz_commands_object)
if(GF_FUZZ OR GF_FUZZED_DATA_PROVIDER_DIR)
  gf_fuzz_object(fuzz_h5_edit fuzz_h5_edit.cpp)
  foreach(kind mesh greens wavelet sparse frames hier)
    gf_fuzz_target(fuzz_h5edit_${kind} fuzz_h5_edit)
  endforeach()
else()
  message(STATUS "fuzz/: no fuzzer/FuzzedDataProvider.h (Debian: libclang-rt-14-dev), so no replay of the fuzz_h5edit_* corpora")
endif()
