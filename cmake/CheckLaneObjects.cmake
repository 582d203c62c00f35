# The lane kernels' object files (one per instruction set, each built with
# its own -march) must define no symbol that another object could also
# define: a weak (inline, template) symbol present in two of them is one
# symbol with two bodies, and the linker may keep the AVX-512 body for a
# caller on a CPU without AVX-512. Everything but each kernel's own
# namespace must be internal (kernels/simd/lanes.hpp).
#   cmake -DNM=<nm> -DOBJECTS=<obj;obj;...> -P CheckLaneObjects.cmake
set(bad "")
foreach(obj IN LISTS OBJECTS)
  execute_process(COMMAND ${NM} -C --defined-only ${obj} OUTPUT_VARIABLE out RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${NM} failed on ${obj}")
  endif()
  string(REPLACE "\n" ";" lines "${out}")
  foreach(line IN LISTS lines)
    # global or weak symbols: T (text), W/V (weak), u (unique), D/B/R (data)
    if(line MATCHES "^[0-9a-f]+ ([TWVuDBR]) (.*)$")
      set(name "${CMAKE_MATCH_2}")
      if(NOT name MATCHES "driveby::vtbi::lanes::(sse2|avx2|avx512)::" AND NOT name MATCHES "^DW\\.ref\\.")
        list(APPEND bad "${obj}: ${line}")
      endif()
    endif()
  endforeach()
endforeach()
list(LENGTH OBJECTS n)
if(n EQUAL 0)
  message(FATAL_ERROR "no lane kernel objects given")
endif()
if(bad)
  string(REPLACE ";" "\n" bad "${bad}")
  message(FATAL_ERROR "lane kernel objects share symbols that must be internal:\n${bad}")
endif()
message(STATUS "${n} lane kernel objects: no shared symbols")
