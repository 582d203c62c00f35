#pragma once
// Fixture of Layering.ResultsCheckRefusesTheOldCycle: samples.h5's header
// including the front door that dispatches to it, as results_hdf5.hpp did
// (the results.cpp <-> results_hdf5.cpp cycle). Never compiled.
#include "montecarlo/results.hpp"
