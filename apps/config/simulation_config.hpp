#pragma once
// The `simulate` / `modes` configuration file (TOML), documented key by key
// in docs/configuration.md. Reading it type-checks every key, refuses unknown
// ones and records the fully resolved configuration (defaults filled in).
#include "apps/config/features_options.hpp"
#include "apps/config/model_config.hpp"
#include "kernels/cuda/crossing_batch.hpp"
#include "kernels/irregularity/profile.hpp"
#include "kernels/vtbi/crossing.hpp"
#include "kernels/vtbi/parameters.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

namespace driveby::app {

struct SimulationConfig {
  std::filesystem::path source;
  vtbi::ModelParams model;
  vtbi::CrossingOptions crossing;
  std::string solver = "fast";  // the default; "reference" is the oracle
  vtbi::Device device = vtbi::Device::cpu;  ///< [simulation] device: the fast solver's time loop on the CPU or the GPU
  IrregularityConfig irregularity;
  FeaturesConfig features;  ///< [features]: MFCC / DI of a recorded channel (apps/config/features_options.hpp)
  nlohmann::json resolved;  ///< every key with its value, defaults included
  /// The parsed file, kept so that later checks (apps/simulate/features.cpp) can name
  /// a key's line.
  std::shared_ptr<const toml::value> document;
};

/// simulation.solver as the kernel's enum.
vtbi::SolverKind solver_kind(const SimulationConfig& config);

/// Reads and checks a configuration file; throws InputError.
SimulationConfig load_simulation_config(const std::filesystem::path& path);

/// The same from a document already in memory (the Python module's dict):
/// messages name `file`; relative paths in it are taken from `base_dir`.
SimulationConfig load_simulation_config(std::shared_ptr<const toml::value> document, const std::string& file,
                                        const std::filesystem::path& base_dir);

/// The assembled system; parameter errors become InputError naming the file.
vtbi::System build_system(const SimulationConfig& config);

/// The track profile for this run (synthesised from the seed or read from CSV),
/// covering every position a wheel reaches.
irregularity::Profile build_profile(const SimulationConfig& config, const vtbi::System& system);

}  // namespace driveby::app
