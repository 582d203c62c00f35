# Physics and signal kernels: no I/O, no configuration parsing, no threads;
# no other driveby layer.
file(GLOB_RECURSE DRIVEBY_KERNEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# The lane kernel is compiled once per instruction set, below.
list(FILTER DRIVEBY_KERNEL_SOURCES EXCLUDE REGEX "/vtbi/fast_solver_lanes\\.cpp$")
driveby_add_layer(kernels SOURCES ${DRIVEBY_KERNEL_SOURCES})
target_link_libraries(driveby_kernels PUBLIC Eigen3::Eigen driveby::xsimd driveby::random123 PkgConfig::FFTW3)
# No contraction into fused multiply-add anywhere: where a kernel fuses, it
# says so (kernels/simd/lanes.hpp madd), the same expression for every pack
# width and the scalar path, so results do not depend on the lane width.
# Public, as are the target flags: the lane templates of the headers are
# compiled in every consumer and must agree with the library's.
target_compile_options(driveby_kernels PUBLIC -ffp-contract=off $<$<BOOL:${DRIVEBY_NATIVE}>:-march=native>)

# Runtime dispatch: the fast solver's time loop for SSE2 (any x86-64), AVX2+FMA
# (x86-64-v3) and AVX-512 (x86-64-v4), each an object library of its own
# flags and namespace; kernels/simd/instruction_set.cpp picks one at run time.
# Elsewhere one portable kernel stands under the name sse2.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(DRIVEBY_LANE_KERNELS "sse2=" "avx2=-march=x86-64-v3" "avx512=-march=x86-64-v4")
  target_compile_definitions(driveby_kernels PRIVATE DRIVEBY_SIMD_DISPATCH=1)
else()
  set(DRIVEBY_LANE_KERNELS "sse2=")
  target_compile_definitions(driveby_kernels PRIVATE DRIVEBY_SIMD_DISPATCH=0)
endif()
set(DRIVEBY_LANE_OBJECT_LIBRARIES "")
foreach(kernel IN LISTS DRIVEBY_LANE_KERNELS)
  string(FIND "${kernel}" "=" eq)
  string(SUBSTRING "${kernel}" 0 ${eq} isa)
  math(EXPR eq "${eq} + 1")
  string(SUBSTRING "${kernel}" ${eq} -1 flags)
  set(lib driveby_lanes_${isa})
  add_library(${lib} OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/vtbi/fast_solver_lanes.cpp)
  target_compile_definitions(${lib} PRIVATE DRIVEBY_LANE_ISA=${isa})
  target_compile_options(${lib} PRIVATE -ffp-contract=off ${flags})
  target_include_directories(${lib} PRIVATE ${PROJECT_BINARY_DIR}/include/kernels)
  target_link_libraries(${lib} PRIVATE driveby::xsimd driveby::random123 driveby_warnings)
  set_target_properties(${lib} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_sources(driveby_kernels PRIVATE $<TARGET_OBJECTS:${lib}>)
  list(APPEND DRIVEBY_LANE_OBJECT_LIBRARIES ${lib})
endforeach()
set(DRIVEBY_LANE_OBJECT_LIBRARIES ${DRIVEBY_LANE_OBJECT_LIBRARIES} PARENT_SCOPE)

# The GPU backend (docs/gpu.md): the shared lane step's kernels in an object
# library of their own, compiled by nvcc without contraction (--fmad=false:
# the step's fma are its only fused operations, as on the CPU).
# kernels/cuda/crossing_batch.cpp is built either way and says when the
# backend is missing.
if(DRIVEBY_CUDA)
  add_library(driveby_cuda_kernel OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/cuda/lane_kernel.cu)
  target_include_directories(driveby_cuda_kernel PRIVATE ${PROJECT_BINARY_DIR}/include/kernels)
  target_compile_options(driveby_cuda_kernel PRIVATE --fmad=false --expt-relaxed-constexpr -Xcompiler=-ffp-contract=off)
  set_target_properties(driveby_cuda_kernel PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_sources(driveby_kernels PRIVATE $<TARGET_OBJECTS:driveby_cuda_kernel>)
  # The runtime library alone: no C++ source includes a CUDA header, and the
  # other sources' command lines (and so their ccache entries) stay the same.
  target_link_libraries(driveby_kernels PUBLIC $<LINK_ONLY:CUDA::cudart>)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/cuda/crossing_batch.cpp PROPERTIES COMPILE_DEFINITIONS DRIVEBY_CUDA=1)
else()
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/cuda/crossing_batch.cpp PROPERTIES COMPILE_DEFINITIONS DRIVEBY_CUDA=0)
endif()
