#pragma once
// Fixture of Layering.Hdf5FileCheckRefusesASamplesInclude: the format-free
// HDF5 helpers reaching up into the samples.h5 format built on them. Never
// compiled.
#include "montecarlo/samples_hdf5.hpp"
