cmake_minimum_required(VERSION 3.25)
# cmake -DROOT=<dir> -DDIRS=<dir;...> -DHEADERS=<regex> -DCALLS=<regex> -DWHY=<text> -P CheckNoIo.cmake
# A layer that does no I/O (docs/design.md, "Data flow and layers": kernels
# do no I/O; files and the console exist only at the apps edge): no C++ or
# CUDA source under DIRS (recursive) includes a header matching HEADERS
# (either include form) or, outside // comments, uses a name matching CALLS
# (streams, printf and friends, C files). Formatting into memory
# (std::ostringstream, snprintf) is not I/O and stays allowed. Fails naming
# every file and line that breaks it.
get_filename_component(ROOT "${ROOT}" ABSOLUTE)
if(NOT IS_DIRECTORY "${ROOT}")
  message(FATAL_ERROR "CheckNoIo: ROOT=${ROOT} is not a directory")
endif()
set(sources "")
foreach(dir IN LISTS DIRS)
  if(NOT IS_DIRECTORY "${ROOT}/${dir}")
    message(FATAL_ERROR "CheckNoIo: ${ROOT}/${dir} is not a directory")
  endif()
  foreach(ext cpp hpp h cc cu cuh inl)
    file(GLOB_RECURSE found RELATIVE "${ROOT}" "${ROOT}/${dir}/*.${ext}")
    list(APPEND sources ${found})
  endforeach()
endforeach()
if(NOT sources)
  message(FATAL_ERROR "CheckNoIo: no source under ${ROOT} (${DIRS})")
endif()
set(broken "")
foreach(source IN LISTS sources)
  # One element per line: semicolons and brackets would split or join CMake
  # list elements, so they are taken out first.
  file(READ "${ROOT}/${source}" text)
  foreach(special ";" "[" "]" "\\")
    string(REPLACE "${special}" " " text "${text}")
  endforeach()
  string(REPLACE "\n" ";" lines "${text}")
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
  message(FATAL_ERROR "I/O in a layer that does none:${broken}")
endif()
list(LENGTH sources n)
message(STATUS "${n} files hold: no I/O header, no I/O call")
