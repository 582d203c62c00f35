# Studies over the ranks of an MPI job (docs/cluster.md): the ranks' protocol
# (study_mpi.hpp) and the bytes their samples travel as (sample_wire.hpp), a
# library above the engine that the engine never includes. Built when CMake
# finds MPI (DRIVEBY_MPI); a build without it links one_rank.cpp into the
# command line instead (apps/CMakeLists.txt): the same interface, one rank.
if(NOT DRIVEBY_MPI)
  return()
endif()
add_library(driveby_cluster STATIC ${CMAKE_CURRENT_SOURCE_DIR}/study_mpi.cpp ${CMAKE_CURRENT_SOURCE_DIR}/sample_wire.cpp)
add_library(driveby::cluster ALIAS driveby_cluster)
# Its headers sit under montecarlo/'s include root; MPI stays out of them.
target_link_libraries(driveby_cluster PUBLIC driveby::montecarlo
                      PRIVATE MPI::MPI_CXX driveby_warnings)
