// driveby command line: one subcommand per job, each registered by its own file.
#include "apps/cli/commands.hpp"
#include "montecarlo/cluster/study_mpi.hpp"

#include <CLI/CLI.hpp>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <csignal>
#include <cstdio>
#include <exception>
#include <string>

namespace {

/// The version, and which lane kernel this process would use.
std::string version() {
  namespace simd = driveby::simd;
  std::string v = std::string("driveby ") + DRIVEBY_VERSION + "\nlane kernels built: sse2";
#if defined(__x86_64__)
  v += ", avx2, avx512";
#endif
  v += "\nwidest this CPU runs: " + std::string(simd::name(simd::widest_supported()));
  const std::string error = simd::active_error();
  v += "\nin use: " + (error.empty() ? driveby::app::instruction_set_summary() : "none: " + error);
  return v;
}

}  // namespace

int main(int argc, char** argv) {
#if defined(__GLIBC__)
  // Keep freed memory for the next crossing rather than handing it back to
  // the kernel. Each crossing's set-up (its model, the sparse LU of its static
  // and mass matrices, its records) allocates and frees megabytes; by default
  // glibc unmaps them and the next crossing faults them in again page by
  // page: 57k page faults in the quickstart, 25k with these two settings,
  // and 7 % of its CPU time (docs/performance.md). The peak is unchanged:
  // what is kept is what the next crossing takes again.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
#endif
  // A file-size limit (ulimit -f) then fails the write with EFBIG, reported
  // with the file's name like a full disk, instead of killing the process.
  std::signal(SIGXFSZ, SIG_IGN);
  // Before anything else, as MPI asks; ends after every command has run.
  const driveby::montecarlo::cluster::Session mpi(&argc, &argv);
  CLI::App app{"driveby: probabilistic drive-by damage detection of railway bridges"};
  app.set_version_flag("--version", version());
  app.require_subcommand(1);
  driveby::app::register_all_commands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 uses exit code 0 for --help; every usage error becomes 2.
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  return driveby::app::last_exit_code();
}
