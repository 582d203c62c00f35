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

# What the libraries build against; the installed package finds the same
# (cmake/driveby-dependencies.cmake is shared with driveby-config.cmake).
include(driveby-dependencies)
# The command line alone parses TOML, options and writes JSON.
find_package(CLI11 REQUIRED)
find_package(toml11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
# Studies over the ranks of an MPI job (docs/cluster.md), when MPI is found.
set(MPI_CXX_SKIP_MPICXX ON)  # the C API only: no deprecated MPI-2 C++ bindings
find_package(MPI COMPONENTS CXX)
include(CMakeDependentOption)
cmake_dependent_option(DRIVEBY_MPI "Run studies over MPI ranks (mpirun, srun)" ON "MPI_CXX_FOUND" OFF)

# Warnings for driveby's own sources only: never handed to a consumer.
add_library(driveby_warnings INTERFACE)
target_compile_options(driveby_warnings INTERFACE -Wall -Wextra -Wpedantic)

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
