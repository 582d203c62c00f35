// Fixture of Layering.ClusterCheckRefusesAnotherCaller: the analysis room
// calling the MPI driver, which only the study runner and main may. Never
// compiled.
#include "montecarlo/cluster/study_mpi.hpp"
