// `driveby study STUDY.toml --out DIR [--threads N] [--resume] [--lanes L] [--format csv|hdf5] [--device cpu|cuda]`:
// the command-line front of apps/study_run (what it writes: docs/studies.md).
#include "apps/cli/commands.hpp"
#include "apps/study/study_run.hpp"

#include <memory>

namespace driveby::app {

void register_study_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("study", "Monte Carlo study: samples.csv (DI per sample and frame), scenarios.csv, study.json");
  auto a = std::make_shared<StudyRunRequest>();
  cmd->add_option("study", a->config, "Study file (TOML, see docs/studies.md)")->required();
  cmd->add_option("--out", a->out, "Output directory (must be empty unless --resume)")->required();
  cmd->add_option("--threads", a->threads, "Worker threads (default: all cores)")->check(CLI::Range(1, 1024));
  cmd->add_option("--lanes", a->lanes,
                  "Crossings per batch (default: [study] lanes, else the SIMD width; at most 64 on the CPU, 65536 on the GPU)")
      ->check(CLI::Range(1, 65536));
  cmd->add_option("--device", a->device, "Where crossings are integrated: cpu or cuda (default: [study] device)")
      ->check(CLI::IsMember({"cpu", "cuda"}));
  cmd->add_option("--format", a->format, "samples.csv (csv) or samples.h5 (hdf5); overrides [output] format")
      ->check(CLI::IsMember({"csv", "hdf5"}));
  cmd->add_flag("--resume", a->resume, "Continue the study in --out (checked to be the same study)");
  cmd->add_flag("--quiet", a->quiet, "No progress on stderr");
  cmd->callback([a] { run_guarded("study", [&] { return run_study_directory(*a).exit_code; }); });
}

}  // namespace driveby::app
