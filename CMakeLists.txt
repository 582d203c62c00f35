cmake_minimum_required(VERSION 3.25)
project(driveby VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)

# SIMD width: xsimd follows the compiler flags. DRIVEBY_NATIVE=ON builds for
# this machine (AVX-512 here, 8 doubles per batch); OFF gives a portable
# x86-64 build (SSE2, 2 doubles). Results are bit-identical per lane either
# way because lanes never mix.
option(DRIVEBY_NATIVE "Compile for the host CPU (-march=native)" OFF)
option(DRIVEBY_BUILD_TESTS "Build the GoogleTest suite" ON)
option(DRIVEBY_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)

# The fast solver's GPU backend (kernels/cuda, docs/gpu.md): on by default
# when CMake finds nvcc. Without it the same interface reports that the build
# has no CUDA backend.
include(CheckLanguage)
check_language(CUDA)
if(CMAKE_CUDA_COMPILER)
  set(_driveby_cuda_default ON)
else()
  set(_driveby_cuda_default OFF)
endif()
option(DRIVEBY_CUDA "Build the CUDA backend of the fast solver (needs nvcc)" ${_driveby_cuda_default})
if(DRIVEBY_CUDA)
  if(NOT CMAKE_CUDA_COMPILER)
    message(FATAL_ERROR "DRIVEBY_CUDA=ON but no CUDA compiler was found (put nvcc on PATH or set CMAKE_CUDA_COMPILER)")
  endif()
  # H100 (sm_90) machine code, plus its PTX for later GPUs to compile at load.
  if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
    set(CMAKE_CUDA_ARCHITECTURES "90-real;90-virtual")
  endif()
  # The device sources need C++17 only (CMake 3.25 knows no later dialect of nvcc).
  set(CMAKE_CUDA_STANDARD 17)
  set(CMAKE_CUDA_STANDARD_REQUIRED ON)
  enable_language(CUDA)
  find_package(CUDAToolkit REQUIRED)
endif()

# What the libraries build against; the installed package finds the same
# (cmake/driveby-dependencies.cmake is shared with driveby-config.cmake).
include(driveby-dependencies)
# The command line alone parses TOML and options (JSON: driveby-dependencies,
# for montecarlo's study.json).
find_package(CLI11 REQUIRED)
find_package(toml11 REQUIRED)
# Studies over the ranks of an MPI job (docs/cluster.md), when MPI is found.
set(MPI_CXX_SKIP_MPICXX ON)  # the C API only: no deprecated MPI-2 C++ bindings
find_package(MPI COMPONENTS CXX)
include(CMakeDependentOption)
cmake_dependent_option(DRIVEBY_MPI "Run studies over MPI ranks (mpirun, srun)" ON "MPI_CXX_FOUND" OFF)

# Warnings for driveby's own sources only: never handed to a consumer.
add_library(driveby_warnings INTERFACE)
target_compile_options(driveby_warnings INTERFACE -Wall -Wextra -Wpedantic)

# The Python module (python/, docs/python.md): built against Debian's
# /usr/bin/python3 unless Python_EXECUTABLE says otherwise, never the first
# python3 on PATH (a pyenv interpreter there may lack numpy). It links the
# static layer libraries into a shared object, so they are compiled as
# position-independent code when it is on.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Interpreter the Python module is built for")
endif()
find_package(Python 3.8 COMPONENTS Interpreter Development.Module QUIET)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.6 CONFIG QUIET)
if(Python_FOUND AND pybind11_FOUND)
  set(DRIVEBY_PYTHON_DEFAULT ON)
else()
  set(DRIVEBY_PYTHON_DEFAULT OFF)
  message(STATUS "driveby: Python module not built: needs pybind11 (Debian pybind11-dev) and the headers of "
                 "${Python_EXECUTABLE} (python3-dev); see docs/python.md")
endif()
option(DRIVEBY_PYTHON "Build the Python module driveby (python/)" ${DRIVEBY_PYTHON_DEFAULT})
if(DRIVEBY_PYTHON)
  if(NOT (Python_FOUND AND pybind11_FOUND))
    message(FATAL_ERROR "DRIVEBY_PYTHON=ON needs pybind11 (Debian pybind11-dev) and the development files of "
                        "${Python_EXECUTABLE} (python3-dev); set Python_EXECUTABLE or DRIVEBY_PYTHON=OFF")
  endif()
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

include(DrivebyLayer)
add_subdirectory(kernels)
add_subdirectory(stats)
add_subdirectory(montecarlo)
add_subdirectory(apps)
include(DrivebyInstall)

if(DRIVEBY_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(DRIVEBY_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(benchmarks)
endif()
# After enable_testing(): python/ registers its pytest suite with ctest.
if(DRIVEBY_PYTHON)
  add_subdirectory(python)
endif()
