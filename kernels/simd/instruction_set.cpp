#include "kernels/simd/instruction_set.hpp"

#include <cstdlib>
#include <stdexcept>

namespace driveby::simd {

std::string_view name(InstructionSet isa) {
  switch (isa) {
    case InstructionSet::sse2: return "sse2";
    case InstructionSet::avx2: return "avx2";
    case InstructionSet::avx512: return "avx512";
  }
  return "?";
}

std::optional<InstructionSet> parse(std::string_view n) {
  for (InstructionSet isa : {InstructionSet::sse2, InstructionSet::avx2, InstructionSet::avx512})
    if (n == name(isa)) return isa;
  return std::nullopt;
}

bool supported(InstructionSet isa) {
#if DRIVEBY_SIMD_DISPATCH
  // The compiler's CPU model (it also asks the OS whether the wide registers
  // are saved); each kernel needs what its -march (x86-64-v3 / -v4) assumes.
  __builtin_cpu_init();
  switch (isa) {
    case InstructionSet::sse2: return true;
    case InstructionSet::avx2:
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi2");
    case InstructionSet::avx512:
      return supported(InstructionSet::avx2) && __builtin_cpu_supports("avx512f") &&
             __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512cd") &&
             __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
  }
  return false;
#else
  // A build without the x86-64 kernels carries one, portable, under "sse2".
  return isa == InstructionSet::sse2;
#endif
}

InstructionSet widest_supported() {
  for (InstructionSet isa : {InstructionSet::avx512, InstructionSet::avx2})
    if (supported(isa)) return isa;
  return InstructionSet::sse2;
}

int lane_width(InstructionSet isa) {
  switch (isa) {
    case InstructionSet::sse2: return 2;
    case InstructionSet::avx2: return 4;
    case InstructionSet::avx512: return 8;
  }
  return 1;
}

bool fused_multiply_add(InstructionSet isa) { return isa != InstructionSet::sse2; }

namespace {

struct Choice {
  std::optional<InstructionSet> isa;
  std::string error;
};

Choice choose() {
  const char* env = std::getenv("DRIVEBY_SIMD");
  if (env == nullptr || *env == '\0') return {widest_supported(), {}};
  const std::optional<InstructionSet> isa = parse(env);
  if (!isa)
    return {std::nullopt, std::string("DRIVEBY_SIMD=") + env + ": unknown instruction set (allowed: sse2, avx2, avx512)"};
  if (!supported(*isa))
    return {std::nullopt, std::string("DRIVEBY_SIMD=") + env + ": this CPU lacks it (widest here: " +
                              std::string(name(widest_supported())) + ")"};
  return {isa, {}};
}

}  // namespace

InstructionSet active() {
  const Choice c = choose();
  if (!c.isa) throw std::invalid_argument(c.error);
  return *c.isa;
}

std::string active_error() { return choose().error; }

}  // namespace driveby::simd
