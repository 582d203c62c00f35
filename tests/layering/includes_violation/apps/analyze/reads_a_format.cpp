// Fixture for Layering.FormatCheckRefusesAnAppReadingAFormat: an app reaching
// past the results front door into one samples format's owner.
#include "montecarlo/samples_hdf5.hpp"
