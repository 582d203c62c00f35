#include "apps/simulate/simulation_run.hpp"

#include "apps/common/instruction_set_summary.hpp"
#include "apps/common/input_error.hpp"
#include "kernels/cuda/crossing_runner.hpp"
#include "kernels/vtbi/fast_solver.hpp"

#include <chrono>
#include <stdexcept>

namespace driveby::app {

namespace {

/// The crossing: the fast solver's time loop where the configuration puts it
/// (the engine's choice of CPU kernel or GPU: CrossingRunner), or the
/// reference solver.
vtbi::CrossingResult simulate_one(const SimulationConfig& config, const vtbi::System& system,
                                  const irregularity::Profile& profile, const vtbi::CrossingOptions& options) {
  if (solver_kind(config) != vtbi::SolverKind::fast) return vtbi::simulate(system, profile, options, solver_kind(config));
  const vtbi::FastCrossingBatch batch(system, options.newmark);
  const vtbi::System* s = &system;
  const irregularity::Profile* p = &profile;
  return std::move(vtbi::CrossingRunner(config.device, batch).run({&s, 1}, {&p, 1}, options).front());
}

}  // namespace

PreparedSimulation prepare_simulation(const SimulationConfig& config) {
  PreparedSimulation p{build_system(config), {}, std::nullopt, {}};
  const std::string file = config.source.string();
  std::string why;
  if (config.device == vtbi::Device::cuda && !vtbi::cuda::available(&why))
    throw InputError(file + ": simulation.device = \"cuda\": " + why + "; use device = \"cpu\" (nothing was written)");
  check_crossing_steps(p.system, config.crossing, *config.document, file, "simulation.dt");
  p.profile = build_profile(config, p.system);
  if (config.features.enabled) {
    p.plan = plan_features(config, p.system);
    p.warnings = p.plan->warnings;
  } else if (!config.features.reference.empty()) {
    p.warnings.push_back(file + ": features.reference is ignored because features.enabled = false");
  }
  return p;
}

SimulationOutput run_simulation(const SimulationConfig& config, const PreparedSimulation& prepared,
                                std::function<void(long, long)> progress) {
  const vtbi::System& system = prepared.system;
  vtbi::CrossingOptions options = config.crossing;
  options.progress = std::move(progress);
  SimulationOutput o;
  o.result = simulate_one(config, system, prepared.profile, options);
  if (!o.result.status.ok) throw std::runtime_error(o.result.status.message);

  RunRecord run;
  run.driveby_version = DRIVEBY_VERSION;
  run.config_file = config.source.string();
  run.config = config.resolved;
  run.solver = config.solver;
  if (config.solver == "fast") run.instruction_set = instruction_set_summary();
  run.device = config.device == vtbi::Device::cuda ? vtbi::cuda::device_name() : "cpu";
  run.steps = o.result.steps;
  run.dofs = system.size();
  run.wall_seconds = o.result.wall_seconds;
  run.crossing_end_time_s = system.crossing_end_time();
  run.rayleigh = RayleighRecord{system.rayleigh_alpha(), system.rayleigh_beta()};
  run.channels = o.result.record.names;
  run.units = "SI; displacements positive up; see docs/outputs.md";
  std::vector<std::string> outputs{"response.csv"};
  if (prepared.plan) {
    const auto t0 = std::chrono::steady_clock::now();
    o.features = compute_features(*prepared.plan, o.result.record);
    o.features->meta["wall_seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    run.features = o.features->meta;
    outputs.push_back("mfcc.csv");
    if (prepared.plan->has_reference) outputs.push_back("di.csv");
  }
  outputs.push_back("run.json");
  run.outputs = outputs;
  o.run = to_json(run);
  return o;
}

std::vector<vtbi::Mode> simulation_modes(const SimulationConfig& config, int count) {
  const vtbi::System system = build_system(config);
  std::vector<vtbi::Mode> modes = vtbi::bare_bridge_modes(config.model.bridge, count);
  if (config.model.vehicle.model == vtbi::VehicleModel::car10) {
    const auto car = vtbi::car_modes_wheels_fixed(config.model.vehicle.car);
    modes.insert(modes.end(), car.begin(), car.end());
  }
  const auto coupled = vtbi::coupled_modes_at_rest(system, count);
  modes.insert(modes.end(), coupled.begin(), coupled.end());
  return modes;
}

}  // namespace driveby::app
