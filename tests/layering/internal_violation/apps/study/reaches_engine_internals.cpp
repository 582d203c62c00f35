// Fixture of Layering.InternalCheckRefusesAnOutsideInclude: apps/ reaching
// past the engine's interface into one of its internal headers. Never
// compiled.
#include "montecarlo/crossing_context.hpp"
