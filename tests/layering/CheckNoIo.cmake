cmake_minimum_required(VERSION 3.25)
# cmake -DROOT=<dir> -DDIRS=<dir;...> -DHEADERS=<regex> -DCALLS=<regex> -DWHY=<text> -P CheckNoIo.cmake
# A part of the tree that does no I/O, or none of a kind (docs/design.md:
# kernels do no I/O, "Data flow and layers"; apps/config/ writes no files,
# "The rooms of apps/"): no C++ or CUDA source under DIRS (recursive)
# includes a header matching HEADERS (either include form) or, outside //
# comments, uses a name matching CALLS. What is allowed is what the regexes
# leave out (the callers' comments say what: formatting into memory,
# reading a configuration file). Fails naming every file and line that
# breaks it.
get_filename_component(ROOT "${ROOT}" ABSOLUTE)
if(NOT IS_DIRECTORY "${ROOT}")
  message(FATAL_ERROR "CheckNoIo: ROOT=${ROOT} is not a directory")
endif()
include(${CMAKE_CURRENT_LIST_DIR}/SourceFiles.cmake)
layering_sources(sources "${ROOT}" "${DIRS}" "${LAYERING_CXX_REGEX}")
set(broken "")
foreach(source IN LISTS sources)
  layering_lines(lines "${ROOT}/${source}")
  foreach(line IN LISTS lines)
    if(line MATCHES "^[ \t]*#[ \t]*include[ \t]*[<\"]([^>\"]+)[>\"]")
      if(CMAKE_MATCH_1 MATCHES "${HEADERS}")
        string(APPEND broken "\n  ${source}: #include <${CMAKE_MATCH_1}> (${WHY})")
      endif()
      continue()
    endif()
    string(REGEX REPLACE "//.*$" "" code "${line}")
    if(code MATCHES "${CALLS}")
      string(STRIP "${line}" line)
      string(APPEND broken "\n  ${source}: ${line} (${WHY})")
    endif()
  endforeach()
endforeach()
if(broken)
  message(FATAL_ERROR "I/O where there is to be none:${broken}")
endif()
list(LENGTH sources n)
message(STATUS "${n} files hold: no I/O header, no I/O call")
