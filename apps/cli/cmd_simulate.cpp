// `driveby simulate CONFIG --out DIR` and `driveby modes CONFIG`.
#include "apps/cli/commands.hpp"
#include "apps/common/csv_table.hpp"
#include "apps/simulate/features.hpp"
#include "apps/config/simulation_config.hpp"
#include "apps/simulate/simulation_run.hpp"
#include "kernels/vtbi/crossing.hpp"
#include "kernels/vtbi/modes.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <unistd.h>

namespace driveby::app {

namespace fs = std::filesystem;

namespace {

/// Progress on stderr: a rewritten line on a terminal, a line per 10 % otherwise.
std::function<void(long, long)> progress_printer(const std::string& what) {
  const bool tty = isatty(STDERR_FILENO);
  auto start = std::make_shared<std::chrono::steady_clock::time_point>(std::chrono::steady_clock::now());
  auto last_decile = std::make_shared<long>(-1);
  return [=](long done, long total) {
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - *start).count();
    const double eta = done > 0 ? el * double(total - done) / double(done) : 0.0;
    const long decile = 10 * done / std::max(total, 1L);
    if (!tty && decile == *last_decile) return;
    *last_decile = decile;
    std::fprintf(stderr, "%s%s: %ld/%ld steps (%3.0f%%), %.1f s elapsed, ETA %.1f s%s", tty ? "\r" : "",
                 what.c_str(), done, total, 100.0 * double(done) / double(std::max(total, 1L)), el, eta,
                 tty ? (done == total ? "\n" : "") : "\n");
  };
}

std::string resolved_dir(const fs::path& out) {
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw InputError(out.string() + ": cannot create the output directory: " + ec.message());
  return out.string();
}

void run_simulate(const fs::path& config_path, const fs::path& out_dir, bool quiet) {
  const SimulationConfig config = load_simulation_config(config_path);
  // Features are planned (channel, framing, MFCC options, healthy reference)
  // before anything is integrated, so that a bad [features] section or a
  // mismatched reference fails at once.
  const PreparedSimulation prepared = prepare_simulation(config);
  for (const auto& w : prepared.warnings) std::fprintf(stderr, "driveby simulate: warning: %s\n", w.c_str());
  resolved_dir(out_dir);
  // Stale results of an earlier run must not sit beside a run that fails.
  for (const char* f : {"response.csv", "mfcc.csv", "di.csv", "run.json"}) fs::remove(out_dir / f);

  const SimulationOutput output =
      run_simulation(config, prepared, quiet ? std::function<void(long, long)>() : progress_printer("simulate"));
  const auto& result = output.result;
  const auto& features = output.features;
  const auto& plan = prepared.plan;
  const vtbi::System& system = prepared.system;

  CsvWriter csv(result.record.names);
  for (std::size_t r = 0; r < result.record.rows(); ++r)
    csv.add_row(std::span<const double>(result.record.data.data() + r * result.record.columns(), result.record.columns()));

  const std::vector<std::string> outputs = output.run["outputs"];
  // Data files first, run.json last: run.json present means the run finished.
  write_text_atomically(out_dir / "response.csv", csv.text());
  if (features) {
    write_text_atomically(out_dir / "mfcc.csv", features->mfcc_csv);
    if (plan->has_reference) write_text_atomically(out_dir / "di.csv", features->di_csv);
  }
  write_text_atomically(out_dir / "run.json", output.run.dump(2) + "\n");
  if (!quiet) {
    std::string files;
    for (const auto& f : outputs) files += (files.empty() ? "" : ", ") + f;
    std::fprintf(stderr, "simulate: %ld steps, %d DOFs, %.2f s; wrote %s in %s\n", result.steps, system.size(),
                 result.wall_seconds, files.c_str(), out_dir.c_str());
    if (features && plan->has_reference && features->di.size() > 0) {
      Eigen::Index j = 0;
      const double peak = features->di.maxCoeff(&j);
      std::fprintf(stderr, "simulate: DI max %.4g at frame %ld (position %.2f m)\n", peak, static_cast<long>(j),
                   plan->position[static_cast<std::size_t>(j)]);
    }
  }
}

void run_modes(const fs::path& config_path, const fs::path& out_dir, int count) {
  const SimulationConfig config = load_simulation_config(config_path);
  const std::vector<vtbi::Mode> modes = simulation_modes(config, count);

  std::ostringstream csv;
  csv << "subsystem,mode,frequency_hz,description\n";
  std::printf("%-8s %4s %12s  %s\n", "subsystem", "mode", "freq [Hz]", "description");
  for (const auto& m : modes) {
    csv << m.subsystem << ',' << m.index << ',' << format_number(m.frequency_hz) << ",\"" << m.description << "\"\n";
    std::printf("%-9s %4d %12.4f  %s\n", m.subsystem.c_str(), m.index, m.frequency_hz, m.description.c_str());
  }
  resolved_dir(out_dir);
  write_text_atomically(out_dir / "modes.csv", csv.str());
}

}  // namespace

void register_simulate_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("simulate", "Simulate one train crossing; writes response.csv (+ mfcc.csv, di.csv with [features]) and run.json");
  auto config = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto quiet = std::make_shared<bool>(false);
  cmd->add_option("config", *config, "Configuration file (TOML, see docs/configuration.md)")->required();
  cmd->add_option("--out", *out, "Output directory")->required();
  cmd->add_flag("--quiet", *quiet, "No progress on stderr");
  cmd->callback([=] { run_guarded("simulate", [&] { run_simulate(*config, *out, *quiet); }); });
}

void register_modes_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("modes", "Natural frequencies: bare bridge, car (wheelsets fixed), coupled system at rest");
  auto config = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>(".");
  auto count = std::make_shared<int>(8);
  cmd->add_option("config", *config, "Configuration file (TOML)")->required();
  cmd->add_option("--out", *out, "Directory for modes.csv (default: current directory)");
  cmd->add_option("--count", *count, "Modes per subsystem")->check(CLI::Range(1, 200));
  cmd->callback([=] { run_guarded("modes", [&] { run_modes(*config, *out, *count); }); });
}

}  // namespace driveby::app
