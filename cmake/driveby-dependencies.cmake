# The third-party packages the driveby libraries build against, found the
# same way by driveby's own build and by a project calling
# find_package(driveby) (this file is installed beside driveby-config.cmake).
# Inside find_package(driveby) a missing package makes driveby "not found"
# with the reason; in driveby's own build it is an error.
if(CMAKE_FIND_PACKAGE_NAME STREQUAL "driveby")
  include(CMakeFindDependencyMacro)
  macro(_driveby_require)
    find_dependency(${ARGN})
  endmacro()
else()
  macro(_driveby_require)
    find_package(${ARGN} REQUIRED)
  endmacro()
endif()

# kernels
_driveby_require(Eigen3 3.4 NO_MODULE)
_driveby_require(xsimd)
_driveby_require(PkgConfig)
# montecarlo
_driveby_require(TBB)
# montecarlo: study.json (montecarlo/study_json.hpp; Debian nlohmann-json3-dev)
_driveby_require(nlohmann_json 3.10)
# montecarlo: samples.h5 (the HDF5 C library; Debian libhdf5-dev)
# FindHDF5 test-compiles with the C compiler.
get_property(_driveby_languages GLOBAL PROPERTY ENABLED_LANGUAGES)
if(NOT "C" IN_LIST _driveby_languages)
  enable_language(C)
endif()
# HL: the dimension scales of samples.h5 (H5DS), which name its netCDF-4 dimensions.
find_package(HDF5 COMPONENTS C HL)
if(NOT HDF5_FOUND)
  set(_driveby_hdf5_why "driveby needs the HDF5 C library and headers for samples.h5 (Debian: apt-get install libhdf5-dev, as scripts/install-deps.sh does; elsewhere set HDF5_ROOT to an HDF5 >= 1.10 install)")
  if(CMAKE_FIND_PACKAGE_NAME STREQUAL "driveby")
    set(driveby_NOT_FOUND_MESSAGE "${_driveby_hdf5_why}")
    set(driveby_FOUND FALSE)
    return()
  endif()
  message(FATAL_ERROR "${_driveby_hdf5_why}")
endif()
# the GPU backend's runtime, when the libraries were built with it
if(DRIVEBY_CUDA)
  _driveby_require(CUDAToolkit)
endif()

if(CMAKE_FIND_PACKAGE_NAME STREQUAL "driveby")
  pkg_check_modules(FFTW3 QUIET IMPORTED_TARGET fftw3)
  find_path(DRIVEBY_RANDOM123_INCLUDE_DIR Random123/philox.h)
  if(NOT FFTW3_FOUND OR NOT DRIVEBY_RANDOM123_INCLUDE_DIR)
    set(driveby_NOT_FOUND_MESSAGE "driveby needs FFTW3 (pkg-config fftw3) and Random123 (Random123/philox.h)")
    set(driveby_FOUND FALSE)
    return()
  endif()
else()
  pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
  find_path(DRIVEBY_RANDOM123_INCLUDE_DIR Random123/philox.h REQUIRED)
endif()

# Debian's xsimd target names a link library "xtl" that does not exist;
# xsimd is header-only, so take its include directory alone.
if(NOT TARGET driveby::xsimd)
  get_target_property(_driveby_xsimd_include xsimd INTERFACE_INCLUDE_DIRECTORIES)
  add_library(driveby::xsimd INTERFACE IMPORTED)
  set_target_properties(driveby::xsimd PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_driveby_xsimd_include}")
endif()
if(NOT TARGET driveby::random123)
  add_library(driveby::random123 INTERFACE IMPORTED)
  set_target_properties(driveby::random123 PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${DRIVEBY_RANDOM123_INCLUDE_DIR}")
endif()
