#include "apps/simulation_config.hpp"

#include "apps/csv_table.hpp"
#include "apps/model_config.hpp"
#include "apps/toml_reader.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace driveby::app {

namespace {

void read_simulation(TableReader r, SimulationConfig& c) {
  auto& nm = c.crossing.newmark;
  nm.dt = r.number("dt", nm.dt, 0.0, 0.1, /*open_lo=*/true);
  nm.gamma = r.number("gamma", nm.gamma, 0.5, 1.0);
  nm.beta = r.number("beta", nm.beta, 0.0, 0.5, /*open_lo=*/true);
  c.crossing.duration = r.number("duration", 0.0, 0.0, 3600.0);
  c.solver = r.choice("solver", c.solver, {"reference", "fast"});
  c.device = r.choice("device", "cpu", {"cpu", "cuda"}) == "cuda" ? vtbi::Device::cuda : vtbi::Device::cpu;
  if (c.device == vtbi::Device::cuda && c.solver != "fast")
    r.fail("device", "'cuda' runs the fast solver: needs simulation.solver = \"fast\"");
  r.finish();
}

}  // namespace

SimulationConfig load_simulation_config(const std::filesystem::path& path) {
  return load_simulation_config(std::make_shared<const toml::value>(parse_toml_file(path)), path.string(),
                                path.parent_path());
}

SimulationConfig load_simulation_config(std::shared_ptr<const toml::value> document, const std::string& file,
                                        const std::filesystem::path& base_dir) {
  const toml::value& root = *document;
  SimulationConfig c;
  c.source = file;
  c.document = document;
  const DocumentReader doc(root, file, {"simulation", "vehicle", "track", "bridge", "features"});
  read_simulation(doc.section("simulation", c.resolved), c);
  read_vehicle(doc.section("vehicle", c.resolved), c.model.vehicle);
  read_track(doc.section("track", c.resolved), c.model.track, c.irregularity);
  read_bridge(doc.section("bridge", c.resolved), c.model.bridge);
  {
    const auto& t = root.as_table();
    const auto it = t.find("features");
    c.resolved["features"] = nlohmann::json::object();
    read_features(it == t.end() ? nullptr : &it->second, file, c.resolved["features"], c.features);
  }
  {
    const auto& t = root.as_table();
    const auto it = t.find("features");
    if (it != t.end() && it->second.is_table()) check_feature_car(it->second, "features", file, c.features.options, c.model.vehicle);
  }
  if (c.features.options.car > 0 && c.features.options.car != c.model.vehicle.instrumented_car)
    c.model.vehicle.recorded_cars.push_back(c.features.options.car);
  if (!c.features.reference.empty() && c.features.reference.is_relative())
    c.features.reference = base_dir / c.features.reference;
  if (!c.irregularity.profile.empty() && c.irregularity.profile.is_relative())
    c.irregularity.profile = base_dir / c.irregularity.profile;
  // Checks that need the whole model (mesh divides the span, damage covers an
  // element, ...) are the kernels' own; run them now, with the sizes, so that
  // a bad file fails before anything is allocated, computed or written.
  check_model(c.model, root, file);
  return c;
}

vtbi::SolverKind solver_kind(const SimulationConfig& config) {
  return config.solver == "fast" ? vtbi::SolverKind::fast : vtbi::SolverKind::reference;
}

vtbi::System build_system(const SimulationConfig& config) {
  try {
    return vtbi::System(config.model);
  } catch (const std::invalid_argument& e) {
    throw InputError(config.source.string() + ": " + e.what());
  }
}

irregularity::Profile build_profile(const SimulationConfig& config, const vtbi::System& system) {
  const auto& irr = config.irregularity;
  const double t_end = config.crossing.duration > 0 ? config.crossing.duration : system.crossing_end_time();
  // Without a duration the profile spans what a study's crossing spans
  // (montecarlo::profile_end, the same sum): the synthesised grid depends on
  // the extent, so this is what lets a study's crossing be re-run bit for bit.
  const double x_end = config.crossing.duration > 0 ? system.front_position(t_end) + 1.0
                                                    : system.crossing_end_position() + 1.0;
  if (irr.kind == "none") return irregularity::Profile{};
  if (irr.kind == "csv") {
    const CsvTable table = CsvTable::read(irr.profile);
    const auto& x = table.column("x");
    const auto& r = table.column("r");
    try {
      return irregularity::Profile::from_samples(x, r, irr.synthesis.taper_length);
    } catch (const std::invalid_argument& e) {
      throw InputError(irr.profile.string() + ": " + e.what());
    }
  }
  const auto psd = irr.kind == "low" ? irregularity::GermanPsd::low_disturbance()
                                     : irregularity::GermanPsd::high_disturbance();
  const random::Stream phases(random::StreamId{irr.seed, random::Purpose::irregularity_phase, irr.profile_scenario,
                                               irr.profile_sample, irr.profile_substream, irr.profile_crossing});
  return irregularity::Profile::from_psd(psd, phases, 0.0, x_end, irr.synthesis);
}

}  // namespace driveby::app
