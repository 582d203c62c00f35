# One test program per layer, linking that layer alone, so a kernel test
# builds without the command line. A file joins a program by its name's
# prefix; a test_*.cpp that matches no prefix stops the configure. Every
# TEST is a ctest case of its own (gtest_discover_tests).
include(GoogleTest)

set(DRIVEBY_TEST_SUITES kernels stats montecarlo cluster app cli)
set(DRIVEBY_TEST_PREFIXES_kernels
    test_vtbi_ test_fast_solver test_newmark test_irregularity test_random_ test_signal_ test_kernels_)
set(DRIVEBY_TEST_PREFIXES_stats test_stats_)
set(DRIVEBY_TEST_PREFIXES_montecarlo test_montecarlo_ test_study)
# montecarlo/cluster/ exists only with MPI; without it its tests are skipped.
set(DRIVEBY_TEST_PREFIXES_cluster test_cluster_)
set(DRIVEBY_TEST_PREFIXES_app test_app_)
# These run the driveby executable (cli_harness.hpp).
set(DRIVEBY_TEST_PREFIXES_cli test_cli_ test_features_e2e)
set(DRIVEBY_TEST_LINKS_kernels driveby::kernels)
set(DRIVEBY_TEST_LINKS_stats driveby::stats)
set(DRIVEBY_TEST_LINKS_montecarlo driveby::montecarlo)
set(DRIVEBY_TEST_LINKS_cluster driveby::cluster)
set(DRIVEBY_TEST_LINKS_app driveby::app)
set(DRIVEBY_TEST_LINKS_cli driveby::app)

file(GLOB DRIVEBY_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${DRIVEBY_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  set(suite "")
  foreach(s ${DRIVEBY_TEST_SUITES})
    foreach(prefix ${DRIVEBY_TEST_PREFIXES_${s}})
      string(FIND ${name} ${prefix} at)
      if(at EQUAL 0 AND NOT suite)
        set(suite ${s})
      endif()
    endforeach()
  endforeach()
  if(NOT suite)
    set(known "")
    foreach(s ${DRIVEBY_TEST_SUITES})
      list(APPEND known ${DRIVEBY_TEST_PREFIXES_${s}})
    endforeach()
    list(JOIN known ", " known)
    message(FATAL_ERROR "tests/${name}.cpp: the name names no layer; start it with one of: ${known}")
  endif()
  list(APPEND DRIVEBY_TEST_SOURCES_${suite} ${src})
endforeach()

foreach(suite ${DRIVEBY_TEST_SUITES})
  if(NOT DRIVEBY_TEST_SOURCES_${suite} OR (suite STREQUAL "cluster" AND NOT DRIVEBY_MPI))
    continue()
  endif()
  set(target test_${suite})
  add_executable(${target} ${DRIVEBY_TEST_SOURCES_${suite}})
  target_link_libraries(${target} PRIVATE ${DRIVEBY_TEST_LINKS_${suite}} GTest::gtest_main driveby_warnings)
  target_compile_definitions(${target} PRIVATE DRIVEBY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(suite STREQUAL "cli")
    target_compile_definitions(${target} PRIVATE DRIVEBY_BINARY="$<TARGET_FILE:driveby>")
    add_dependencies(${target} driveby)
    if(DRIVEBY_MPI)  # the MPI study tests (test_cli_mpi.cpp) exist only then
      target_compile_definitions(${target} PRIVATE DRIVEBY_MPIEXEC="${MPIEXEC_EXECUTABLE}")
    endif()
  endif()
  # Tests read samples.h5 with the HDF5 C API themselves (hdf5_reader.hpp).
  if(suite STREQUAL "cli" OR suite STREQUAL "montecarlo")
    target_link_libraries(${target} PRIVATE HDF5::HDF5)
  endif()
  # A peak-memory measurement runs alone: beside other tests the worker's
  # peak was seen 2.1 MiB higher in the longer run (twice in six suite runs),
  # while alone it stays flat; the load, not the sample count, moved it.
  set(serial_tests "MpiStudy.PeakMemoryPerRankDoesNotGrowWithTheSamples")
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${serial_tests}" PROPERTIES TIMEOUT 600)
  if(suite STREQUAL "cli" AND DRIVEBY_MPI)
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 TEST_FILTER "${serial_tests}"
                         PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
  endif()
endforeach()

# The layers hold: a source of layer A that includes a header of a layer A
# does not link fails to compile. (Passes on the compiler's "No such file".)
set(DRIVEBY_LAYER_HEADER_stats stats/roc.hpp)
set(DRIVEBY_LAYER_HEADER_montecarlo montecarlo/engine.hpp)
set(DRIVEBY_LAYER_HEADER_apps apps/cli/commands.hpp)
foreach(pair kernels:stats kernels:montecarlo kernels:apps stats:montecarlo stats:apps montecarlo:stats
             montecarlo:apps)
  string(REPLACE ":" ";" pair ${pair})
  list(GET pair 0 layer)
  list(GET pair 1 other)
  set(header ${DRIVEBY_LAYER_HEADER_${other}})
  set(check layering_${layer}_includes_${other})
  # The layer's include directories without a link: the check builds nothing else.
  add_library(${check} OBJECT EXCLUDE_FROM_ALL layering/forbidden_include.cpp)
  target_include_directories(${check} PRIVATE $<TARGET_PROPERTY:driveby_${layer},INTERFACE_INCLUDE_DIRECTORIES>)
  target_compile_definitions(${check} PRIVATE DRIVEBY_FORBIDDEN_HEADER="${header}")
  add_test(NAME Layering.${layer}_cannot_include_${other}
           COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --target ${check})
  set_tests_properties(Layering.${layer}_cannot_include_${other} PROPERTIES
                       PASS_REGULAR_EXPRESSION "${header}: No such file or directory"
                       RESOURCE_LOCK driveby_build_tree TIMEOUT 120)
endforeach()

# Inside apps/, the rooms include one another in one direction only
# (tests/layering/CheckRooms.cmake holds the allowed pairs); the fixture with
# a config file reaching up into the command line shows the check can fail.
# The Python module (python/src/) is the command line's peer: it may include
# every room but cli/, so what both call (analyze_study, run_study...) lives
# below it; the second fixture, a Python source including apps/cli/, fails.
add_test(NAME Layering.AppsRoomsIncludeOnlyTheRoomsBelow
         COMMAND ${CMAKE_COMMAND} -DAPPS=${PROJECT_SOURCE_DIR}/apps -DPYTHON_SRC=${PROJECT_SOURCE_DIR}/python/src
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckRooms.cmake)
add_test(NAME Layering.AppsRoomsCheckRefusesPythonIncludingTheCommandLine
         COMMAND ${CMAKE_COMMAND} -DAPPS=${PROJECT_SOURCE_DIR}/apps
                 -DPYTHON_SRC=${CMAKE_CURRENT_SOURCE_DIR}/layering/python_violation/src
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckRooms.cmake)
set_tests_properties(Layering.AppsRoomsCheckRefusesPythonIncludingTheCommandLine PROPERTIES
                     PASS_REGULAR_EXPRESSION "reaches_cli.cpp: #include \"apps/cli/commands.hpp\" \\(the Python module may include: ")
add_test(NAME Layering.AppsRoomsCheckRefusesAnUpwardInclude
         COMMAND ${CMAKE_COMMAND} -DAPPS=${CMAKE_CURRENT_SOURCE_DIR}/layering/rooms_violation/apps
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckRooms.cmake)
set_tests_properties(Layering.AppsRoomsCheckRefusesAnUpwardInclude PROPERTIES
                     PASS_REGULAR_EXPRESSION "reaches_up.hpp: #include \"apps/cli/commands.hpp\" \\(config may include: common\\)")

# The engine (montecarlo/) knows nothing of montecarlo/cluster/, the MPI
# driver built above it (and only with MPI); the fixture shows the check fails.
add_test(NAME Layering.EngineCannotIncludeCluster
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DSOURCES=montecarlo/*.cpp;montecarlo/*.hpp"
                 -DFORBIDDEN=^montecarlo/cluster/ "-DWHY=the engine is below its MPI driver"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
add_test(NAME Layering.EngineCheckRefusesAClusterInclude
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/includes_violation
                 "-DSOURCES=montecarlo/*.cpp;montecarlo/*.hpp"
                 -DFORBIDDEN=^montecarlo/cluster/ "-DWHY=the engine is below its MPI driver"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
set_tests_properties(Layering.EngineCheckRefusesAClusterInclude PROPERTIES
                     PASS_REGULAR_EXPRESSION "reaches_cluster.hpp: #include \"montecarlo/cluster/study_mpi.hpp\" \\(the engine")

# One owner per file kind (docs/design.md, "Results files"): the schema, the
# file primitives and each samples format build on the schema alone, never on
# the front door results.hpp that picks between them (the old results.cpp <->
# results_hdf5.cpp cycle), and neither format includes the other. The
# fixture, the old include, shows the check fails.
set(DRIVEBY_RESULTS_OWNERS "montecarlo/results_schema.*;montecarlo/result_files.*;montecarlo/csv_rows.hpp;montecarlo/samples_csv.*;montecarlo/samples_hdf5.*;montecarlo/samples_hdf5_*;montecarlo/hdf5_file.*")
add_test(NAME Layering.ResultsOwnersIncludeNoFrontDoor
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DSOURCES=${DRIVEBY_RESULTS_OWNERS}"
                 "-DFORBIDDEN=^montecarlo/results\\.hpp$" "-DWHY=results.hpp dispatches to this file"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
add_test(NAME Layering.ResultsCheckRefusesTheOldCycle
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/includes_violation
                 "-DSOURCES=${DRIVEBY_RESULTS_OWNERS}"
                 "-DFORBIDDEN=^montecarlo/results\\.hpp$" "-DWHY=results.hpp dispatches to this file"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
set_tests_properties(Layering.ResultsCheckRefusesTheOldCycle PROPERTIES
                     PASS_REGULAR_EXPRESSION "samples_hdf5.hpp: #include \"montecarlo/results.hpp\" \\(results.hpp dispatches")
add_test(NAME Layering.SamplesCsvIncludesNoHdf5
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DSOURCES=montecarlo/samples_csv.*;montecarlo/csv_rows.hpp"
                 "-DFORBIDDEN=^montecarlo/samples_hdf5\\.hpp$" "-DWHY=each samples format has one owner"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
add_test(NAME Layering.SamplesHdf5IncludesNoCsv
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DSOURCES=montecarlo/samples_hdf5.*;montecarlo/samples_hdf5_*"
                 "-DFORBIDDEN=^montecarlo/(samples_csv|csv_rows)\\.hpp$" "-DWHY=each samples format has one owner"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
# The HDF5 helpers know no file layout (OpenMC's hdf5_interface under its
# state_point): hdf5_file.* includes no study, engine, schema or samples
# header, only the error they throw (results_error.hpp). The fixture, the
# helpers reaching up into samples.h5's header, shows the check fails.
set(DRIVEBY_FORMAT_HEADERS "^montecarlo/(study|engine|results|results_schema|result_files|csv_rows|samples_[a-z0-9_]+)\\.hpp$")
add_test(NAME Layering.Hdf5FileKnowsNoFormat
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DSOURCES=montecarlo/hdf5_file.*"
                 "-DFORBIDDEN=${DRIVEBY_FORMAT_HEADERS}" "-DWHY=the HDF5 helpers are format-free"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
add_test(NAME Layering.Hdf5FileCheckRefusesASamplesInclude
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/includes_violation
                 "-DSOURCES=montecarlo/hdf5_file.*"
                 "-DFORBIDDEN=${DRIVEBY_FORMAT_HEADERS}" "-DWHY=the HDF5 helpers are format-free"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
set_tests_properties(Layering.Hdf5FileCheckRefusesASamplesInclude PROPERTIES
                     PASS_REGULAR_EXPRESSION "hdf5_file.hpp: #include \"montecarlo/samples_hdf5.hpp\" \\(the HDF5 helpers")
add_test(NAME Layering.ResultsSchemaIncludesNoFormat
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DSOURCES=montecarlo/results_schema.*"
                 "-DFORBIDDEN=^montecarlo/(samples_csv|samples_hdf5|csv_rows|result_files|results)\\.hpp$"
                 "-DWHY=the schema is format-free"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)

# The installed package works for another project: install into a scratch
# prefix, then configure and build a consumer that links driveby::kernels.
add_test(NAME Install.FindPackageConsumer
         COMMAND ${CMAKE_COMMAND} -DDRIVEBY_BUILD=${PROJECT_BINARY_DIR}
                 -DCONSUMER_SOURCE=${CMAKE_CURRENT_SOURCE_DIR}/install_consumer
                 -DSCRATCH=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
                 -DCXX=${CMAKE_CXX_COMPILER} -DLAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}
                 -P ${PROJECT_SOURCE_DIR}/cmake/TestInstallConsumer.cmake)
set_tests_properties(Install.FindPackageConsumer PROPERTIES TIMEOUT 120)

# The per-instruction-set lane kernels share no code through the linker.
add_test(NAME Layering.LaneKernelsShareNoSymbols
         COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM}
                 "-DOBJECTS=$<JOIN:$<TARGET_OBJECTS:driveby_lanes_sse2>$<$<TARGET_EXISTS:driveby_lanes_avx2>:;$<TARGET_OBJECTS:driveby_lanes_avx2>;$<TARGET_OBJECTS:driveby_lanes_avx512>>,;>"
                 -P ${PROJECT_SOURCE_DIR}/cmake/CheckLaneObjects.cmake)
set_tests_properties(Layering.LaneKernelsShareNoSymbols PROPERTIES PASS_REGULAR_EXPRESSION "no shared symbols")

# The GPU check's carried folder (scripts/gpu-bundle.sh, docs/gpu.md): this
# build's programs bundled into a scratch folder with every library `ldd`
# finds for them, checked to load nothing from outside it in a clean
# environment, and the check seen to fail once a library is taken out. No
# CUDA build of its own: the GPU's bundle is built by the script alone.
if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
  set(bundle_programs driveby test_kernels)
  if(DRIVEBY_BUILD_BENCHMARKS)
    list(APPEND bundle_programs bench_montecarlo)
  endif()
  add_test(NAME GpuBundle.LddClosureIsComplete
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/gpu_bundle_closure.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/gpu_bundle ${bundle_programs})
  set_tests_properties(GpuBundle.LddClosureIsComplete PROPERTIES TIMEOUT 300)
endif()

# samples.h5 read the way the Python tools read it (h5py, Debian's python3);
# skipped where h5py is missing.
if(EXISTS /usr/bin/python3)
  add_test(NAME Python.H5pyReadsSamplesH5
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/h5py_reads_samples.py $<TARGET_FILE:driveby>
                   ${CMAKE_CURRENT_BINARY_DIR}/h5py_reads_samples)
  set_tests_properties(Python.H5pyReadsSamplesH5 PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()
