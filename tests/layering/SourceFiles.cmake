# Shared by the Layering checks (include()d by CheckInternal, CheckLongFiles,
# CheckNoIo): which files they read and how a file is split into lines.

# layering_sources(<out> <root> <dirs> <regex>): the files under each of
# <dirs> (recursive, relative to <root>) whose path matches <regex>, sorted,
# each once. A missing directory fails: a check must not pass on nothing.
function(layering_sources out root dirs regex)
  set(files "")
  foreach(dir IN LISTS dirs)
    if(NOT IS_DIRECTORY "${root}/${dir}")
      message(FATAL_ERROR "${CMAKE_SCRIPT_MODE_FILE}: ${root}/${dir} is not a directory")
    endif()
    file(GLOB_RECURSE found RELATIVE "${root}" "${root}/${dir}/*")
    list(APPEND files ${found})
  endforeach()
  list(FILTER files INCLUDE REGEX "${regex}")
  list(REMOVE_DUPLICATES files)
  if(NOT files)
    message(FATAL_ERROR "${CMAKE_SCRIPT_MODE_FILE}: no file under ${root} (${dirs}) matches ${regex}")
  endif()
  set(${out} "${files}" PARENT_SCOPE)
endfunction()

# layering_lines(<out> <file> [<count>]): the file's lines, one list element
# each, empty ones kept (the first <count> only, when given). Semicolons,
# brackets and backslashes would split or join CMake list elements, so each
# becomes a space: the lines are for matching words, not for quoting code.
function(layering_lines out file)
  file(READ "${file}" text)
  foreach(special ";" "[" "]" "\\")
    string(REPLACE "${special}" " " text "${text}")
  endforeach()
  string(REGEX REPLACE "\n$" "" text "${text}")
  string(REPLACE "\n" ";" lines "${text}")
  if(ARGC GREATER 2)
    list(LENGTH lines n)
    if(n GREATER ARGV2)
      list(SUBLIST lines 0 ${ARGV2} lines)
    endif()
  endif()
  set(${out} "${lines}" PARENT_SCOPE)
endfunction()

# The C++ and CUDA sources the checks read (with configure_file templates).
set(LAYERING_CXX_REGEX "\\.(cpp|hpp|h|cc|cu|cuh|inl|ipp)(\\.in)?$")
