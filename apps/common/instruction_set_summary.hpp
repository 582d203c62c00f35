#pragma once
// The lane kernel in use, as one line for run.json, study.json, progress
// lines and --version (shared by the command line, the study runner and
// simulate, so it lives below all of them).
#include <string>

namespace driveby::app {

/// "avx512 (8 lanes per pack, fused multiply-add)".
std::string instruction_set_summary();

}  // namespace driveby::app
