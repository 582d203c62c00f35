# The command line edge: configuration files, CSV/JSON output; may use every
# layer. One library over the rooms (cli/, config/, study/, analyze/,
# simulate/, signal/, common/: docs/design.md "Layout"); the Rooms.* tests
# keep each room to the rooms it may include.
file(GLOB_RECURSE DRIVEBY_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER DRIVEBY_APP_SOURCES EXCLUDE REGEX ".*/cli/main\\.cpp$")
driveby_add_layer(app DIRECTORY apps SOURCES ${DRIVEBY_APP_SOURCES})
# `driveby analyze` carries python/driveby/plot.py (the module driveby.plot,
# runnable as a script) inside the binary (apps/cli/plot_script.hpp): the same
# figures with or without the Python package installed.
set(DRIVEBY_PLOT_PY_FILE ${PROJECT_SOURCE_DIR}/python/driveby/plot.py)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${DRIVEBY_PLOT_PY_FILE})
file(READ ${DRIVEBY_PLOT_PY_FILE} DRIVEBY_PLOT_PY)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/cli/plot_script.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/apps/cli/plot_script.hpp @ONLY)
target_include_directories(driveby_app PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_definitions(driveby_app PUBLIC DRIVEBY_VERSION="${PROJECT_VERSION}")
target_link_libraries(driveby_app PUBLIC driveby::kernels driveby::stats driveby::montecarlo
                      CLI11::CLI11 toml11::toml11 nlohmann_json::nlohmann_json)
# Studies over MPI ranks (montecarlo/cluster/), or one rank without MPI.
if(DRIVEBY_MPI)
  target_link_libraries(driveby_app PUBLIC driveby::cluster)
  target_compile_definitions(driveby_app PUBLIC DRIVEBY_HAVE_MPI=1)
else()
  target_sources(driveby_app PRIVATE ${PROJECT_SOURCE_DIR}/montecarlo/cluster/one_rank.cpp)
endif()
add_executable(driveby cli/main.cpp)
target_link_libraries(driveby PRIVATE driveby::app driveby_warnings)
