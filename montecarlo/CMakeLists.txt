# Monte Carlo engine: sampling, scheduling (TBB), results I/O. No TOML, no
# command line: apps/config/study_config.cpp turns a study file into a Study.
file(GLOB DRIVEBY_MC_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
driveby_add_layer(montecarlo SOURCES ${DRIVEBY_MC_SOURCES})
# TBB and HDF5 stay out of the public headers; nlohmann_json is in
# study_json.hpp's (the record holds the resolved study as JSON).
target_link_libraries(driveby_montecarlo PUBLIC driveby::kernels nlohmann_json::nlohmann_json PRIVATE TBB::tbb HDF5::HDF5 ${HDF5_HL_LIBRARIES})
# montecarlo/cluster/: the MPI study driver, a target of its own (optional).
add_subdirectory(cluster)
