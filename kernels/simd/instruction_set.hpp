#pragma once
// The instruction sets the lane kernels are compiled for, and which one a
// run uses. One build carries every kernel (SSE2, AVX2+FMA, AVX-512); the
// widest the CPU has is taken unless DRIVEBY_SIMD names a narrower one (for
// comparisons and tests). Results are bit-identical between AVX2 and AVX-512
// (both fuse the same multiply-adds, pack widths never mix lanes); SSE2 does
// not fuse and differs from them by rounding (docs/performance.md).
#include <optional>
#include <string>
#include <string_view>

namespace driveby::simd {

enum class InstructionSet { sse2, avx2, avx512 };

/// "sse2", "avx2", "avx512".
std::string_view name(InstructionSet isa);
/// The set a name stands for; empty for an unknown name.
std::optional<InstructionSet> parse(std::string_view name);
/// Whether the CPU running this process can execute the set's kernel (and
/// this build carries it).
bool supported(InstructionSet isa);
/// The widest supported set.
InstructionSet widest_supported();
/// Doubles per pack of the set's kernel.
int lane_width(InstructionSet isa);
/// Whether the set's kernel fuses multiply-adds.
bool fused_multiply_add(InstructionSet isa);

/// The set this process uses: DRIVEBY_SIMD if set, else widest_supported().
/// Throws std::invalid_argument, naming the variable, for an unknown name or
/// one the CPU lacks (so that no kernel runs into an illegal instruction).
InstructionSet active();
/// active() without throwing: the message of what it would throw, else empty.
std::string active_error();

}  // namespace driveby::simd
