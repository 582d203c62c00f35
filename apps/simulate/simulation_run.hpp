#pragma once
// One crossing of a `simulate` configuration, from the checked configuration
// to the record, the features and run.json: what `driveby simulate` writes
// and what the Python module returns, computed by the same code.
#include "apps/simulate/features.hpp"
#include "apps/simulate/run_json.hpp"
#include "apps/config/simulation_config.hpp"
#include "kernels/irregularity/profile.hpp"
#include "kernels/vtbi/crossing.hpp"
#include "kernels/vtbi/modes.hpp"

#include <nlohmann/json.hpp>

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace driveby::app {

/// Everything fixed before the crossing is integrated; building it checks
/// the step count and the [features] section (so a bad file fails before
/// any long computation).
struct PreparedSimulation {
  vtbi::System system;
  irregularity::Profile profile;
  std::optional<FeaturePlan> plan;
  std::vector<std::string> warnings;  ///< for "driveby simulate: warning: ..."
};
PreparedSimulation prepare_simulation(const SimulationConfig& config);

struct SimulationOutput {
  vtbi::CrossingResult result;          ///< the record: response.csv's columns
  std::optional<FeatureOutput> features;
  nlohmann::json run;                   ///< run.json: to_json(RunRecord) (run_json.hpp)
};

/// Integrates the crossing (throws std::runtime_error if the solver fails)
/// and computes the features. `progress` may be empty.
SimulationOutput run_simulation(const SimulationConfig& config, const PreparedSimulation& prepared,
                                std::function<void(long, long)> progress);

/// What `driveby modes` lists: the bare bridge, the car with its wheelsets
/// fixed (car10 only), the coupled system at rest; `count` per subsystem.
std::vector<vtbi::Mode> simulation_modes(const SimulationConfig& config, int count);

}  // namespace driveby::app
