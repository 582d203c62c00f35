// Fixture of Layering.ClusterCheckRefusesAnotherCaller: one of the MPI
// driver's two callers, which the check lets pass. Never compiled.
#include "montecarlo/cluster/study_mpi.hpp"
