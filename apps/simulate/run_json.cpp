#include "apps/simulate/run_json.hpp"

#include "montecarlo/json_record.hpp"

#include <concepts>
#include <type_traits>

namespace driveby::app {

template <class S, class F>
  requires std::same_as<std::remove_const_t<S>, RayleighRecord>
void visit_fields(S& r, F&& f) {
  f("alpha", r.alpha);
  f("beta", r.beta);
}

template <class S, class F>
  requires std::same_as<std::remove_const_t<S>, RunRecord>
void visit_fields(S& r, F&& f) {
  f("channels", r.channels);
  f("config", r.config);
  f("config_file", r.config_file);
  f("crossing_end_time_s", r.crossing_end_time_s);
  f("device", r.device);
  f("dofs", r.dofs);
  f("driveby_version", r.driveby_version);
  f("features", r.features);
  f("instruction_set", r.instruction_set);
  f("outputs", r.outputs);
  f("rayleigh", r.rayleigh);
  f("solver", r.solver);
  f("steps", r.steps);
  f("units", r.units);
  f("wall_seconds", r.wall_seconds);
}

nlohmann::json to_json(const RunRecord& record) { return montecarlo::json_record::write_value(record); }

bool read_run_record(const nlohmann::json& document, RunRecord* out, Problem* problem) {
  RunRecord r;
  if (!montecarlo::json_record::read_value(document, "", r, problem)) return false;
  if (out) *out = std::move(r);
  return true;
}

}  // namespace driveby::app
