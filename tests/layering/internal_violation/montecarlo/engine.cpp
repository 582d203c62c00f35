// Fixture of Layering.InternalCheckRefuses*: the engine including its own
// internal header, which the check lets pass. Never compiled.
#include "montecarlo/crossing_context.hpp"
#include "hdf5_file.hpp"
