# `cmake --install` puts the libraries, their headers (include/driveby/<layer>/)
# and the driveby executable under the prefix, with a package that another
# CMake project loads with find_package(driveby) to link driveby::kernels,
# driveby::stats or driveby::montecarlo. The command line's own library
# (driveby_app) is not installed: configuration files are the CLI's business.
include(CMakePackageConfigHelpers)

set(DRIVEBY_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/driveby)
# montecarlo/cluster/ (the MPI study driver) is the command line's, as driveby_app is.
# montecarlo's internal headers (montecarlo::detail and ::hdf5, shared by its
# own files only) stay out: the HDF5 ones include <hdf5.h>, which the
# installed package does not promise.
foreach(layer kernels stats montecarlo)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${layer} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/driveby
          FILES_MATCHING PATTERN "*.hpp" PATTERN "cluster" EXCLUDE
          PATTERN "first_failure.hpp" EXCLUDE PATTERN "crossing_context.hpp" EXCLUDE
          PATTERN "assessment.hpp" EXCLUDE PATTERN "hdf5_file.hpp" EXCLUDE PATTERN "samples_hdf5_*.hpp" EXCLUDE)
endforeach()
install(TARGETS driveby_kernels driveby_stats driveby_montecarlo EXPORT driveby-targets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS driveby RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(EXPORT driveby-targets NAMESPACE driveby:: DESTINATION ${DRIVEBY_INSTALL_CMAKEDIR})

configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/driveby-config.cmake.in
                              ${PROJECT_BINARY_DIR}/driveby-config.cmake
                              INSTALL_DESTINATION ${DRIVEBY_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/driveby-config-version.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/driveby-config.cmake ${PROJECT_BINARY_DIR}/driveby-config-version.cmake
              ${CMAKE_CURRENT_LIST_DIR}/driveby-dependencies.cmake
        DESTINATION ${DRIVEBY_INSTALL_CMAKEDIR})
