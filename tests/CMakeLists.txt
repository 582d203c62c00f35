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

# Every file of every room is read: a folder of apps/ that is no room, a
# relative include reaching up, and a file the check cannot read fail.
foreach(case "AnUnknownRoom:rooms_unknown:apps/report/: not a room"
             "ARelativeUpwardInclude:rooms_relative:reaches_up_relatively.cpp: #include \"\\.\\./cli/commands.hpp\" \\(study may include: common"
             "AFileItCannotRead:rooms_unread:apps/analyze/report_fragment.inc: not a source the rooms check reads")
  string(REPLACE ":" ";" parts "${case}")
  list(POP_FRONT parts name fixture)
  list(JOIN parts ":" expected)
  add_test(NAME Layering.AppsRoomsCheckRefuses${name}
           COMMAND ${CMAKE_COMMAND} -DAPPS=${CMAKE_CURRENT_SOURCE_DIR}/layering/${fixture}/apps
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckRooms.cmake)
  set_tests_properties(Layering.AppsRoomsCheckRefuses${name} PROPERTIES PASS_REGULAR_EXPRESSION "${expected}")
endforeach()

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
# Callers above montecarlo/ reach the samples formats through the front door
# (results.hpp picks the format by format_of), never one owner directly: a
# caller that did would stop working for the other format. The fixture, an
# app including samples_hdf5.hpp, shows the check fails.
set(DRIVEBY_RESULTS_CALLERS "apps/*/*.cpp;apps/*/*.hpp;python/src/*.cpp;python/src/*.hpp;benchmarks/*.cpp")
set(DRIVEBY_FORMAT_OWNERS "^montecarlo/(samples_csv|samples_hdf5|samples_hdf5_[a-z0-9_]+|csv_rows|hdf5_file)\\.hpp$")
add_test(NAME Layering.CallersReachFormatsThroughTheFrontDoor
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DSOURCES=${DRIVEBY_RESULTS_CALLERS}"
                 "-DFORBIDDEN=${DRIVEBY_FORMAT_OWNERS}" "-DWHY=include montecarlo/results.hpp, which picks the format"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
add_test(NAME Layering.FormatCheckRefusesAnAppReadingAFormat
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/includes_violation
                 "-DSOURCES=apps/*/*.cpp;apps/*/*.hpp"
                 "-DFORBIDDEN=${DRIVEBY_FORMAT_OWNERS}" "-DWHY=include montecarlo/results.hpp, which picks the format"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
set_tests_properties(Layering.FormatCheckRefusesAnAppReadingAFormat PROPERTIES
                     PASS_REGULAR_EXPRESSION "reads_a_format.cpp: #include \"montecarlo/samples_hdf5.hpp\" \\(include")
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

# A header internal to its directory (montecarlo's pieces split out of
# engine.cpp and samples_hdf5.cpp, its CSV row helpers, the analysis writers'
# helpers) is included from no other directory, tests and benchmarks
# included (none needs one today; a test of such a unit would be named in
# EXEMPT). Internal are those whose top comment says "Internal to ..." and
# hdf5_file.hpp, which brings <hdf5.h> (montecarlo/CMakeLists.txt: HDF5 stays
# out of the public headers). json_record.hpp and study_json.hpp are not:
# apps/ reads and writes its records through them. The fixtures show the
# check fails for a direct, a relative and a listed header's include.
set(DRIVEBY_SOURCE_DIRS "kernels;stats;montecarlo;apps;python;benchmarks;tests")
set(DRIVEBY_INTERNAL_HEADERS "montecarlo/hdf5_file.hpp;montecarlo/crossing_context.hpp;montecarlo/assessment.hpp;montecarlo/first_failure.hpp;montecarlo/samples_hdf5_columns.hpp;montecarlo/samples_hdf5_grid.hpp;montecarlo/csv_rows.hpp;apps/analyze/analysis_internal.hpp")
add_test(NAME Layering.InternalHeadersStayInTheirDirectory
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DDIRS=${DRIVEBY_SOURCE_DIRS}"
                 "-DINTERNAL=${DRIVEBY_INTERNAL_HEADERS}" -DMARKED=ON "-DSKIP=^tests/layering/"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckInternal.cmake)
foreach(case "AnOutsideInclude:apps/study/reaches_engine_internals.cpp: #include \"montecarlo/crossing_context.hpp\""
             "ARelativeInclude:montecarlo/cluster/reaches_down_relatively.cpp: #include \"\\.\\./crossing_context.hpp\""
             "AListedHeader:python/src/reaches_hdf5_helpers.cpp: #include <montecarlo/hdf5_file.hpp>")
  string(FIND "${case}" ":" at)
  string(SUBSTRING "${case}" 0 ${at} name)
  math(EXPR at "${at} + 1")
  string(SUBSTRING "${case}" ${at} -1 expected)
  add_test(NAME Layering.InternalCheckRefuses${name}
           COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/internal_violation
                   "-DDIRS=montecarlo;apps;python" -DINTERNAL=montecarlo/hdf5_file.hpp -DMARKED=ON
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckInternal.cmake)
  # The engine's own include of its internal header passes.
  set_tests_properties(Layering.InternalCheckRefuses${name} PROPERTIES
                       PASS_REGULAR_EXPRESSION "${expected} \\(internal to montecarlo/\\)"
                       FAIL_REGULAR_EXPRESSION "engine\\.cpp:")
endforeach()

# montecarlo/cluster/ (docs/design.md, "MPI in the library"): apps/study/
# and apps/cli/main.cpp are its only callers, besides its own tests.
set(DRIVEBY_CLUSTER_CALLERS "^apps/study/=.*;^apps/cli/main\\.cpp$=.*;^tests/test_cluster_=.*")
set(DRIVEBY_CLUSTER_WHY "the MPI driver's callers are apps/study/ and apps/cli/main.cpp")
add_test(NAME Layering.ClusterHasOnlyItsTwoCallers
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DDIRS=${DRIVEBY_SOURCE_DIRS}"
                 "-DINTERNAL=montecarlo/cluster/*.hpp" "-DEXEMPT=${DRIVEBY_CLUSTER_CALLERS}"
                 "-DWHY=${DRIVEBY_CLUSTER_WHY}" "-DSKIP=^tests/layering/"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckInternal.cmake)
add_test(NAME Layering.ClusterCheckRefusesAnotherCaller
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/cluster_violation
                 "-DDIRS=montecarlo;apps" "-DINTERNAL=montecarlo/cluster/*.hpp" "-DEXEMPT=${DRIVEBY_CLUSTER_CALLERS}"
                 "-DWHY=${DRIVEBY_CLUSTER_WHY}"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckInternal.cmake)
set_tests_properties(Layering.ClusterCheckRefusesAnotherCaller PROPERTIES
                     PASS_REGULAR_EXPRESSION "apps/analyze/reads_over_mpi.cpp: #include \"montecarlo/cluster/study_mpi.hpp\" \\(the MPI"
                     FAIL_REGULAR_EXPRESSION "study_run\\.cpp:")

# Kernels do no I/O (docs/design.md, "Data flow and layers"): no stream,
# C file or console header or call in kernels/ (formatting into memory,
# ostringstream and snprintf, stays allowed); stats/ the same, except
# <cstdio>, which it includes for snprintf. The fixture, a kernel printing,
# shows the check fails.
set(DRIVEBY_IO_HEADERS "^(fstream|iostream|istream|ostream|cstdio|stdio\\.h|filesystem|fcntl\\.h|unistd\\.h)$")
set(DRIVEBY_IO_CALLS "std::(cout|cerr|clog|cin|ifstream|ofstream|fstream|filesystem|printf|fprintf|puts|fputs|fopen|fwrite|fread|perror)|(^|[^A-Za-z0-9_:.])(printf|fprintf|puts|fputs|fopen|fwrite|fread|perror)[ \t]*\\(")
add_test(NAME Layering.KernelsDoNoIo
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -DDIRS=kernels
                 "-DHEADERS=${DRIVEBY_IO_HEADERS}" "-DCALLS=${DRIVEBY_IO_CALLS}" "-DWHY=kernels do no I/O"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckNoIo.cmake)
string(REPLACE "|cstdio|" "|" DRIVEBY_IO_HEADERS_stats "${DRIVEBY_IO_HEADERS}")
add_test(NAME Layering.StatsDoNoIo
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -DDIRS=stats
                 "-DHEADERS=${DRIVEBY_IO_HEADERS_stats}" "-DCALLS=${DRIVEBY_IO_CALLS}" "-DWHY=statistics do no I/O"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckNoIo.cmake)
add_test(NAME Layering.KernelsCheckRefusesIo
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/io_violation -DDIRS=kernels
                 "-DHEADERS=${DRIVEBY_IO_HEADERS}" "-DCALLS=${DRIVEBY_IO_CALLS}" "-DWHY=kernels do no I/O"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckNoIo.cmake)
# Both the include and the print are named; the snprintf line is not.
set_tests_properties(Layering.KernelsCheckRefusesIo PROPERTIES
                     PASS_REGULAR_EXPRESSION "#include <iostream> \\(kernels do no I/O\\).*std::cout << text"
                     FAIL_REGULAR_EXPRESSION "snprintf|sstream")

# apps/config/ writes no files (docs/design.md, "The rooms of apps/"): it
# reads files (<fstream>, std::ifstream) but opens none for writing,
# creates, moves or removes nothing. The fixture, a reader writing back,
# fails.
set(DRIVEBY_WRITE_CALLS "std::(ofstream|fopen)|write_files?_atomically|write_text_atomically|AppendedFile|(std::filesystem|fs)::(create_director(y|ies)|remove(_all)?|rename|copy(_file)?|resize_file)")
add_test(NAME Layering.ConfigWritesNoFiles
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -DDIRS=apps/config
                 "-DHEADERS=^montecarlo/result_files\\.hpp$" "-DCALLS=${DRIVEBY_WRITE_CALLS}"
                 "-DWHY=no files are written in apps/config/"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckNoIo.cmake)
add_test(NAME Layering.ConfigCheckRefusesAWrite
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/io_violation -DDIRS=apps/config
                 "-DHEADERS=^montecarlo/result_files\\.hpp$" "-DCALLS=${DRIVEBY_WRITE_CALLS}"
                 "-DWHY=no files are written in apps/config/"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckNoIo.cmake)
set_tests_properties(Layering.ConfigCheckRefusesAWrite PROPERTIES
                     PASS_REGULAR_EXPRESSION "writes_defaults.cpp: std::ofstream out\\(.*\\(no files are written"
                     FAIL_REGULAR_EXPRESSION "ifstream|include <fstream>")

# apps/common/ knows no study and no command (docs/design.md, "The rooms of
# apps/"): no study, engine, results or statistics header; the CSV table's
# one montecarlo include is the file writer (result_files.hpp). The fixture
# fails.
set(DRIVEBY_STUDY_HEADERS "^(montecarlo/(study|study_json|engine|results|results_schema|samples_[a-z0-9_]+)\\.hpp|stats/.*|apps/cli/.*)$")
add_test(NAME Layering.AppsCommonKnowsNoStudy
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DSOURCES=apps/common/*"
                 "-DFORBIDDEN=${DRIVEBY_STUDY_HEADERS}" "-DWHY=apps/common/ knows no study"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
add_test(NAME Layering.AppsCommonCheckRefusesAStudyInclude
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/includes_violation "-DSOURCES=apps/common/*"
                 "-DFORBIDDEN=${DRIVEBY_STUDY_HEADERS}" "-DWHY=apps/common/ knows no study"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckIncludes.cmake)
set_tests_properties(Layering.AppsCommonCheckRefusesAStudyInclude PROPERTIES
                     PASS_REGULAR_EXPRESSION "knows_the_study.hpp: #include \"montecarlo/study.hpp\" \\(apps/common/ knows no study\\)")

# No non-test source over 600 lines without its reason at the top
# (docs/design.md, "Data flow and layers"): a comment in its first 10 lines
# with the words "stays whole". The fixture, 601 lines with a top comment
# that lacks them, fails; its 601-line counterpart with them passes.
set(DRIVEBY_LONG_FILE_DIRS "kernels;stats;montecarlo;apps;python;benchmarks;cmake")
add_test(NAME Layering.LongFilesSayWhy
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DDIRS=${DRIVEBY_LONG_FILE_DIRS}"
                 -DLIMIT=600 "-DPHRASE=stays whole"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckLongFiles.cmake)
add_test(NAME Layering.LongFilesCheckRefusesAFileWithoutTheReason
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/long_violation "-DDIRS=apps;python"
                 -DLIMIT=600 "-DPHRASE=stays whole"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/CheckLongFiles.cmake)
set_tests_properties(Layering.LongFilesCheckRefusesAFileWithoutTheReason PROPERTIES
                     PASS_REGULAR_EXPRESSION "apps/cli/long_without_reason.cpp: 601 lines, no \"stays whole\""
                     FAIL_REGULAR_EXPRESSION "long_with_reason")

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
