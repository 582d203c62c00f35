#include "apps/config/model_config.hpp"

#include "kernels/common/format.hpp"

#include <cmath>
#include <limits>

namespace driveby::app {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

void read_vehicle(TableReader r, vtbi::VehicleParams& v) {
  const std::string model = r.choice("model", "car10", {"moving_force", "sprung_mass", "car10"});
  v.model = model == "car10" ? vtbi::VehicleModel::car10
                             : (model == "sprung_mass" ? vtbi::VehicleModel::sprung_mass : vtbi::VehicleModel::moving_force);
  v.speed = r.number("speed_kmh", v.speed * 3.6, 0.0, 1000.0, /*open_lo=*/true) / 3.6;
  v.cars = static_cast<int>(r.integer("cars", v.cars, 1, 64));
  v.instrumented_car = static_cast<int>(r.integer("instrumented_car", v.instrumented_car, 1, 64));
  v.force = r.number("force", v.force, -1e9, 1e9);
  v.mass = r.number("mass", v.mass, 0.0, kInf, true);
  v.stiffness = r.number("stiffness", v.stiffness, 0.0, kInf, true);
  v.damping = r.number("damping", v.damping, 0.0, kInf);
  v.unsprung_mass = r.number("unsprung_mass", v.unsprung_mass, 0.0, kInf);
  v.gravity = r.number("gravity", v.gravity, 0.0, 100.0, true);
  auto& car = v.car;
  car.body_mass = r.number("body_mass", car.body_mass, 0.0, kInf, true);
  car.body_inertia = r.number("body_inertia", car.body_inertia, 0.0, kInf, true);
  car.bogie_mass = r.number("bogie_mass", car.bogie_mass, 0.0, kInf, true);
  car.bogie_inertia = r.number("bogie_inertia", car.bogie_inertia, 0.0, kInf, true);
  car.wheelset_mass = r.number("wheelset_mass", car.wheelset_mass, 0.0, kInf);
  car.primary_stiffness = r.number("primary_stiffness", car.primary_stiffness, 0.0, kInf, true);
  car.primary_damping = r.number("primary_damping", car.primary_damping, 0.0, kInf);
  car.secondary_stiffness = r.number("secondary_stiffness", car.secondary_stiffness, 0.0, kInf, true);
  car.secondary_damping = r.number("secondary_damping", car.secondary_damping, 0.0, kInf);
  car.bogie_spacing = r.number("bogie_spacing", car.bogie_spacing, 0.0, 1000.0, true);
  car.axle_spacing = r.number("axle_spacing", car.axle_spacing, 0.0, 100.0, true);
  car.adjacent_bogie_spacing = r.number("adjacent_bogie_spacing", car.adjacent_bogie_spacing, 0.0, 1000.0, true);
  // The study's payload factor, multiplied in as montecarlo::crossing_model
  // does so that a re-run crossing has the very same doubles. Recorded only
  // when given: a file without it resolves as before.
  if (r.has("payload")) {
    const double payload = r.number("payload", 1.0, 0.0, kMaxModelFactor, true);
    car.body_mass *= payload;
    car.body_inertia *= payload;
  }
  r.finish();
}

void read_track(TableReader r, vtbi::TrackParams& t, IrregularityConfig& irr) {
  t.model = r.choice("model", "ballasted", {"none", "ballasted"}) == "none" ? vtbi::TrackModel::none
                                                                             : vtbi::TrackModel::ballasted;
  irr.kind = r.choice("irregularity", irr.kind, {"none", "low", "high", "csv"});
  irr.seed = static_cast<std::uint64_t>(r.integer("seed", static_cast<long>(irr.seed), 0, std::numeric_limits<long>::max()));
  // Recorded only when given, so that a file without them resolves as before.
  const auto id = [&r](const char* key, long hi) {
    return r.has(key) ? r.integer(key, 0, 0, hi) : 0L;
  };
  if (r.has("profile_scenario")) irr.profile_scenario = r.id64("profile_scenario");
  if (r.has("profile_sample")) irr.profile_sample = r.id64("profile_sample");
  irr.profile_substream = static_cast<std::uint32_t>(id("profile_substream", 4294967295L));
  irr.profile_crossing = static_cast<std::uint32_t>(id("profile_crossing", 4294967295L));
  if (irr.kind == "csv" || r.has("profile")) irr.profile = r.string("profile", "");
  if (irr.kind == "csv" && irr.profile.empty()) r.fail("profile", "is required when track.irregularity = 'csv'");
  auto& s = irr.synthesis;
  s.harmonics = static_cast<int>(r.integer("harmonics", s.harmonics, 1, 1000000));
  s.wavelength_min = r.number("wavelength_min", s.wavelength_min, 0.0, kInf, true);
  s.wavelength_max = r.number("wavelength_max", s.wavelength_max, 0.0, kInf, true);
  if (!(s.wavelength_max > s.wavelength_min)) r.fail("wavelength_max", "must exceed track.wavelength_min");
  s.taper_length = r.number("taper_length", s.taper_length, 0.0, 1000.0);
  t.approach = r.number("approach", t.approach, 0.0, 10000.0);
  t.exit = r.number("exit", t.exit, 0.0, 10000.0);
  t.rail_E = r.number("rail_E", t.rail_E, 0.0, kInf, true);
  t.rail_I = r.number("rail_I", t.rail_I, 0.0, kInf, true);
  t.rail_mass_per_length = r.number("rail_mass_per_length", t.rail_mass_per_length, 0.0, kInf, true);
  t.rail_mesh = r.number("rail_mesh", t.rail_mesh, 0.0, 10.0, true);
  t.pad_stiffness = r.number("pad_stiffness", t.pad_stiffness, 0.0, kInf, true);
  t.pad_damping = r.number("pad_damping", t.pad_damping, 0.0, kInf);
  t.sleeper_mass = r.number("sleeper_mass", t.sleeper_mass, 0.0, kInf, true);
  t.sleeper_spacing = r.number("sleeper_spacing", t.sleeper_spacing, 0.0, 10.0, true);
  t.ballast_stiffness = r.number("ballast_stiffness", t.ballast_stiffness, 0.0, kInf, true);
  t.ballast_damping = r.number("ballast_damping", t.ballast_damping, 0.0, kInf);
  t.ballast_mass = r.number("ballast_mass", t.ballast_mass, 0.0, kInf, true);
  t.ballast_density = r.number("ballast_density", t.ballast_density, 0.0, kInf, true);
  t.ballast_area = r.number("ballast_area", t.ballast_area, 0.0, kInf, true);
  t.subballast_stiffness = r.number("subballast_stiffness", t.subballast_stiffness, 0.0, kInf, true);
  t.subballast_damping = r.number("subballast_damping", t.subballast_damping, 0.0, kInf);
  r.finish();
}

void read_bridge(TableReader r, vtbi::BridgeParams& b) {
  b.span = r.number("span", b.span, 0.0, 10000.0, true);
  b.EI = r.number("EI", b.EI, 0.0, kInf, true);
  b.mass_per_length = r.number("mass_per_length", b.mass_per_length, 0.0, kInf, true);
  b.mesh = r.number("mesh", b.mesh, 0.0, b.span, true);
  b.damping_ratio = r.number("damping_ratio", b.damping_ratio, 0.0, 1.0, false, true);
  const auto modes = r.integers("damping_modes", {b.damping_mode_a, b.damping_mode_b}, 2, 1, 1000);
  b.damping_mode_a = static_cast<int>(modes[0]);
  b.damping_mode_b = static_cast<int>(modes[1]);
  // The study's EI factor, multiplied in as montecarlo::crossing_model does.
  if (r.has("ei_factor")) b.EI *= r.number("ei_factor", 1.0, 0.0, kMaxModelFactor, true);
  b.damage.clear();
  for (auto d : damage_regions(r, "damage")) {
    vtbi::DamageRegion region;
    region.position = d.number("position", 0.5 * b.span, 0.0, b.span);
    region.length = d.number("length", region.length, 0.0, b.span, true);
    region.severity = d.number("severity", 0.0, 0.0, 1.0, false, /*open_hi=*/true);
    d.finish();
    b.damage.push_back(region);
  }
  r.finish();
}

std::vector<TableReader> damage_regions(TableReader& r, const std::string& key) {
  auto regions = r.tables(key);
  if (regions.size() > kMaxDamageRegions)
    r.fail(key, "holds " + std::to_string(regions.size()) + " regions; at most " + std::to_string(kMaxDamageRegions) +
                    " (see docs/limits.md)");
  return regions;
}

void check_model(const vtbi::ModelParams& model, const toml::value& document, const std::string& file) {
  if (Problem p; !model.IsValid(&p)) fail_at_key(document, file, p);
  const auto& b = model.bridge;
  const auto& t = model.track;
  const long bridge_elements = vtbi::whole_elements(b.span, b.mesh);
  if (bridge_elements > kMaxBridgeElements)
    fail_at_key(document, file, "bridge.mesh",
                "gives " + std::to_string(bridge_elements) + " elements over the span; at most " +
                    std::to_string(kMaxBridgeElements) + " (the bridge's modes are computed on dense matrices; " +
                    "see docs/limits.md)");
  double dofs = 2.0 * (static_cast<double>(bridge_elements) + 1.0);
  if (t.model == vtbi::TrackModel::ballasted) {
    const double length = t.approach + b.span + t.exit;
    const double rail = 2.0 * (std::ceil(length / t.rail_mesh) + 1.0);
    const double layers = 2.0 * (std::floor(length / t.sleeper_spacing) + 1.0);
    dofs += rail + layers;
    if (dofs > static_cast<double>(kMaxStructureDofs))
      fail_at_key(document, file, rail >= layers ? "track.rail_mesh" : "track.sleeper_spacing",
                  "gives about " + readable_number(dofs) + " structural DOFs over the " + readable_number(length) +
                      " m track (rail, sleepers, ballast, bridge); at most " + std::to_string(kMaxStructureDofs) +
                      " (see docs/limits.md)");
  }
}

void check_crossing_steps(const vtbi::System& system, const vtbi::CrossingOptions& options,
                          const toml::value& document, const std::string& file, const std::string& dt_key,
                          const SlowestSpeed* slowest) {
  const double T = options.duration > 0.0 ? options.duration : system.crossing_end_time();
  const double steps = std::ceil(T / options.newmark.dt);
  const double channels = static_cast<double>(system.probes().size()) + 2.0;  // + t, x_front
  const bool too_many_steps = !(steps <= static_cast<double>(kMaxCrossingSteps));
  const bool too_many_values = (steps + 1.0) * channels > kMaxRecordValues;
  if (!too_many_steps && !too_many_values) return;
  const std::string dt_text = readable_number(options.newmark.dt);
  const std::string what =
      too_many_steps ? "a crossing of " + readable_number(T) + " s at " + readable_number(system.speed() * 3.6) +
                           " km/h takes " + readable_number(steps) + " steps of " + dt_text + " s; at most " +
                           std::to_string(kMaxCrossingSteps)
                     : readable_number(steps) + " steps of " + readable_number(channels) + " recorded channels are " +
                           readable_number((steps + 1.0) * channels) + " values; at most " +
                           readable_number(kMaxRecordValues) + " (256 MB)";
  // A time step below the default that alone makes the crossing too long is
  // the time step's fault; otherwise the speed's (or the jitter's).
  const double default_dt = vtbi::NewmarkOptions{}.dt;
  const double default_steps = std::ceil(T / default_dt);
  const bool fits_at_default = default_steps <= static_cast<double>(kMaxCrossingSteps) &&
                               (default_steps + 1.0) * channels <= kMaxRecordValues;
  if (slowest && options.duration <= 0.0 && !(options.newmark.dt < default_dt && fits_at_default)) {
    // The crossing lasts distance / speed: the slowest speed both bounds allow
    // at this time step, rounded up to 4 significant digits.
    const double most_steps = std::min(static_cast<double>(kMaxCrossingSteps), kMaxRecordValues / channels - 1.0);
    double v_min = system.speed() * 3.6 * T / (most_steps * options.newmark.dt);
    const double unit = std::pow(10.0, std::floor(std::log10(v_min)) - 3.0);
    v_min = std::ceil(v_min / unit) * unit;
    const std::string range =
        slowest->grid_kmh > 0.0
            ? "the jitter's lowest draw (quantisation included) must be at least " +
                  readable_number(v_min - slowest->grid_kmh) + " km/h with the lowest grid speed " +
                  readable_number(slowest->grid_kmh) + " km/h"
            : "every speed must be at least " + readable_number(v_min) + " km/h";
    fail_at_key(document, file, slowest->key,
                what + ": " + range + " at " + dt_key + " = " + dt_text + " s (a larger " + dt_key +
                    " allows slower crossings; see docs/limits.md)");
  }
  fail_at_key(document, file, dt_key,
              what + (too_many_steps ? std::string(" (see docs/limits.md)")
                                     : " (a larger time step, a shorter crossing or fewer damage regions; see "
                                       "docs/limits.md)"));
}

}  // namespace driveby::app
