#pragma once
// Readers of the model sections shared by every configuration file that
// describes a vehicle-track-bridge model: [vehicle], [track], [bridge]
// (keys, defaults and ranges: docs/configuration.md). Used by the simulate /
// modes configuration (apps/config/simulation_config.cpp) and the study file
// (apps/config/study_config.cpp).
#include "apps/config/toml_reader.hpp"
#include "kernels/irregularity/profile.hpp"
#include "kernels/vtbi/crossing.hpp"
#include "kernels/vtbi/parameters.hpp"
#include "kernels/vtbi/system.hpp"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace driveby::app {

/// The irregularity keys of [track].
struct IrregularityConfig {
  std::string kind = "none";  ///< none | low | high | csv
  std::uint64_t seed = 1;
  /// The rest of the phase stream's id, so that a study's crossing (its
  /// crossings.csv profile_* columns) can be re-run alone.
  std::uint64_t profile_scenario = 0;
  std::uint64_t profile_sample = 0;
  std::uint32_t profile_substream = 0;
  std::uint32_t profile_crossing = 0;
  std::filesystem::path profile;  ///< csv: columns x [m], r [m]
  irregularity::SynthesisOptions synthesis;
};

/// [vehicle]: every key of VehicleParams; finishes the table (unknown keys refused).
void read_vehicle(TableReader r, vtbi::VehicleParams& v);
/// [track]: the track layers and the irregularity keys; finishes the table.
void read_track(TableReader r, vtbi::TrackParams& t, IrregularityConfig& irr);
/// [bridge] with its [[bridge.damage]] regions; finishes the table.
void read_bridge(TableReader r, vtbi::BridgeParams& b);

/// Size bounds of a model and a crossing (docs/limits.md), checked before
/// anything of that size is allocated.
/// The bare bridge's modes (its Rayleigh damping) come from dense matrices of
/// about 2 x elements rows: 1000 elements are 2 x 32 MB and a few seconds.
inline constexpr int kMaxBridgeElements = 1000;
/// Rail, sleeper, ballast and bridge DOFs together (banded matrices).
inline constexpr long kMaxStructureDofs = 200000;
/// Time steps of one crossing: every step is a row of the recorded channels.
inline constexpr long kMaxCrossingSteps = 2000000;
/// Steps x channels of one crossing's record (the solvers keep every channel
/// of every step): 256 MB of doubles; simulate's response.csv text is about
/// twice that, and a study holds lanes x threads records at once.
inline constexpr double kMaxRecordValues = 3.2e7;
/// Upper bound of [vehicle] payload and [bridge] ei_factor: factors of a
/// study's draws (a few tenths around 1); beyond this it is another model.
inline constexpr double kMaxModelFactor = 100.0;
/// Damage regions of one model or damage case (each adds recorded channels).
inline constexpr std::size_t kMaxDamageRegions = 100;

/// The damage regions (array of tables `key`) of `r`, at most kMaxDamageRegions.
std::vector<TableReader> damage_regions(TableReader& r, const std::string& key);

/// The checks that need the whole model, before it is assembled: the
/// kernel's own (vtbi::System::validate) with the key it names pointed at its
/// line in `document`, then the size bounds above. Throws InputError.
void check_model(const vtbi::ModelParams& model, const toml::value& document, const std::string& file);

/// The key that sets a study's slowest crossing: grid.speeds_kmh (grid_kmh =
/// 0), or the speed jitter that takes the lowest grid speed grid_kmh lower.
struct SlowestSpeed {
  std::string key;
  double grid_kmh = 0.0;
};

/// Refuses a crossing of more than kMaxCrossingSteps time steps or more than
/// kMaxRecordValues recorded values, naming `dt_key` (where `document` sets
/// the time step); with `slowest`, a crossing whose length follows its speed
/// is blamed on that key instead, with the lowest speed allowed at this dt.
void check_crossing_steps(const vtbi::System& system, const vtbi::CrossingOptions& options,
                          const toml::value& document, const std::string& file, const std::string& dt_key,
                          const SlowestSpeed* slowest = nullptr);

}  // namespace driveby::app
