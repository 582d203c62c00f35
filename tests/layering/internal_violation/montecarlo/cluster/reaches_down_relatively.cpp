// Fixture of Layering.InternalCheckRefusesARelativeInclude: the MPI driver,
// a target above the engine, reaching into its internals by a relative path.
// Never compiled.
#include "../crossing_context.hpp"
