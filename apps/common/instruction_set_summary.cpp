#include "apps/common/instruction_set_summary.hpp"

#include "kernels/simd/instruction_set.hpp"

namespace driveby::app {

std::string instruction_set_summary() {
  const simd::InstructionSet isa = simd::active();
  return std::string(simd::name(isa)) + " (" + std::to_string(simd::lane_width(isa)) + " lanes per pack, " +
         (simd::fused_multiply_add(isa) ? "fused multiply-add" : "no fused multiply-add") + ")";
}

}  // namespace driveby::app
