// Fixture of Layering.InternalCheckRefusesAListedHeader: the Python module
// reaching into montecarlo's HDF5 helpers. Never compiled.
#include <montecarlo/hdf5_file.hpp>
