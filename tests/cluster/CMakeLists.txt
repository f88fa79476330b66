# The MPI build's tests (GF_MPI=ON; CMakePresets.json: mpi): gf-precompute under mpirun at np = 1, 2
# and 4, oversubscribed where the machine has fewer cores, against the same tool as one process and
# against the committed golden model; and its refusals. Label: mpi.
find_program(GF_MPIRUN NAMES mpirun mpiexec REQUIRED)
foreach(np 1 2 4)
  add_test(NAME Cluster.SharedColumnsAt${np}RanksGiveTheOneProcessModelExactly
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_shared_precompute.sh ${CMAKE_BINARY_DIR} ${GF_MPIRUN} ${np})
  set_tests_properties(Cluster.SharedColumnsAt${np}RanksGiveTheOneProcessModelExactly PROPERTIES LABELS mpi
                       TIMEOUT 600 RUN_SERIAL TRUE)
endforeach()
add_test(NAME Cluster.BadInputUnderMpirunFailsClearlyAndWritesNothing
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_shared_refusals.sh ${CMAKE_BINARY_DIR} ${GF_MPIRUN})
set_tests_properties(Cluster.BadInputUnderMpirunFailsClearlyAndWritesNothing PROPERTIES LABELS mpi TIMEOUT 300
                     RUN_SERIAL TRUE)
