#pragma once
// Fixture of Layering.EngineCheckRefusesAClusterInclude: the engine reaching
// up into the MPI driver built above it. Never compiled.
#include "montecarlo/cluster/study_mpi.hpp"
