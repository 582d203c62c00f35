#include "apps/simulate/features.hpp"

#include "apps/simulate/run_json.hpp"

#include "apps/common/csv_table.hpp"
#include "apps/config/features_options.hpp"
#include "apps/config/toml_reader.hpp"
#include "kernels/vtbi/crossing_framing.hpp"

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace driveby::app {

namespace fs = std::filesystem;
namespace sig = driveby::signal;

namespace {

/// An error about key `features.<key>` of the configuration file, with the
/// key's line when the file gives it.
[[noreturn]] void key_error(const SimulationConfig& c, const std::string& key, const std::string& what) {
  if (c.document && c.document->is_table()) {
    const auto& root = c.document->as_table();
    const auto it = root.find("features");
    if (it != root.end() && it->second.is_table()) {
      nlohmann::json scratch;
      TableReader(&it->second, "features", c.source.string(), scratch).fail(key, what);
    }
  }
  throw InputError(c.source.string() + ": key 'features." + key + "': " + what);
}

std::string json_text(const nlohmann::json& j) { return j.is_string() ? j.get<std::string>() : j.dump(); }

nlohmann::json stream_json(const random::StreamId& id) {
  nlohmann::json j = {{"seed", id.seed},     {"purpose", "measurement_noise"}, {"scenario", id.scenario},
                      {"sample", id.sample}, {"substream", id.substream}};
  if (id.crossing != 0) j["crossing"] = id.crossing;  // absent = 0, as run.json had it before
  return j;
}

/// Value at a '/'-separated path of a JSON object, or null.
nlohmann::json at_path(const nlohmann::json& j, const std::string& path) {
  const nlohmann::json* p = &j;
  std::size_t pos = 0;
  while (pos <= path.size()) {
    const std::size_t next = path.find('/', pos);
    const std::string part = path.substr(pos, next == std::string::npos ? std::string::npos : next - pos);
    if (!p->is_object() || !p->contains(part)) return nullptr;
    p = &(*p)[part];
    if (next == std::string::npos) break;
    pos = next + 1;
  }
  return *p;
}

bool same_value(const nlohmann::json& a, const nlohmann::json& b) {
  if (a.is_number() && b.is_number()) {
    const double x = a.get<double>(), y = b.get<double>();
    return x == y || std::abs(x - y) <= 1e-12 * std::max(std::abs(x), std::abs(y));
  }
  return a == b;
}

std::string short_array(const nlohmann::json& j) {
  if (!j.is_array() || j.size() <= 4) return json_text(j);
  std::string s(1, '[');  // appends: GCC 12 -Wrestrict misfires on "[" + std::string&&
  s += json_text(j[0]);
  s += ", ";
  s += json_text(j[1]);
  s += ", ..., ";
  s += json_text(j[j.size() - 1]);
  s += "] (";
  s += std::to_string(j.size());
  s += " entries)";
  return s;
}

/// Loads and checks the healthy reference; fills plan.reference_*.
void load_reference(const SimulationConfig& c, FeaturePlan& plan) {
  const FeaturesConfig& f = c.features;
  const std::string named = "'" + f.reference_text + "' (" + f.reference.string() + ")";
  fs::path dir, mfcc;
  std::error_code ec;
  if (fs::is_directory(f.reference, ec)) {
    dir = f.reference;
    mfcc = dir / "mfcc.csv";
  } else if (fs::exists(f.reference, ec)) {
    mfcc = f.reference;
    dir = mfcc.parent_path();
  } else {
    key_error(c, "reference", named + ": no such file or directory; name the output directory (or its mfcc.csv) of "
                              "a finished healthy run with [features] enabled = true");
  }
  const fs::path run_json = dir / "run.json";
  if (!fs::exists(run_json, ec))
    key_error(c, "reference", named + ": no run.json in " + dir.string() +
                                  " (an unfinished run?); run.json is written last, when a run has finished");
  RunRecord ref;
  try {
    std::ifstream in(run_json);
    const nlohmann::json document = nlohmann::json::parse(in);
    Problem problem;
    if (document.is_object() && !read_run_record(document, &ref, &problem))
      key_error(c, "reference", run_json.string() + ": not a driveby run.json (field '" + problem.key + "' " +
                                    problem.what + ")");
  } catch (const nlohmann::json::exception& e) {
    key_error(c, "reference", run_json.string() + ": not a driveby run.json (" + e.what() + ")");
  }
  if (!ref.features || !ref.features->is_object())
    key_error(c, "reference", run_json.string() +
                                  ": the reference run computed no features; rerun it with [features] enabled = true");
  if (!fs::exists(mfcc, ec))
    key_error(c, "reference", named + ": " + mfcc.string() + " is missing although " + run_json.string() + " exists");
  const nlohmann::json& theirs = *ref.features;
  const nlohmann::json& mine = plan.meta;

  // What a DI needs to be the same on both sides: the same signal, sampled
  // alike, cut into the same frames and turned into coefficients the same way.
  static const char* const must_match[] = {
      "channel",        "fs",           "framing/frames", "framing/window",      "framing/starts",
      "mfcc/filters",   "mfcc/fmin",    "mfcc/fmax",      "mfcc/mel",            "mfcc/dct",
      "mfcc/n_fft",     "mfcc/hann",    "mfcc/subtract_mean", "mfcc/coefficients"};
  std::vector<std::string> diffs;
  for (const char* key : must_match) {
    const nlohmann::json a = at_path(mine, key), b = at_path(theirs, key);
    if (!same_value(a, b)) {
      std::string k = key;
      for (auto& ch : k)
        if (ch == '/') ch = '.';
      diffs.push_back(k + " = " + short_array(a) + " here, " + (b.is_null() ? "absent" : short_array(b)) +
                      " in the reference");
    }
  }
  if (!diffs.empty()) {
    std::string msg = "the healthy reference " + run_json.string() +
                      " does not match this run, so no DI can be formed (both must share the channel, fs, framing "
                      "and MFCC options): ";
    for (std::size_t i = 0; i < diffs.size(); ++i) msg += (i ? "; " : "") + diffs[i];
    // Say which configuration values make the framing differ.
    static const char* const causes[] = {"simulation/dt",         "vehicle/speed_kmh",      "vehicle/model",
                                         "vehicle/instrumented_car", "vehicle/bogie_spacing", "vehicle/axle_spacing",
                                         "vehicle/adjacent_bogie_spacing", "track/approach", "bridge/span",
                                         "simulation/duration"};
    std::string why;
    for (const char* key : causes) {
      const nlohmann::json a = at_path(c.resolved, key), b = at_path(ref.config.value_or(nlohmann::json()), key);
      if (!b.is_null() && !same_value(a, b)) {
        std::string k = key;
        for (auto& ch : k)
          if (ch == '/') ch = '.';
        why += (why.empty() ? "" : ", ") + k + " = " + json_text(a) + " here vs " + json_text(b);
      }
    }
    if (!why.empty()) msg += " (configurations differ in " + why + ")";
    key_error(c, "reference", msg);
  }

  const CsvTable table = CsvTable::read(mfcc);
  std::vector<std::string> expect{"frame", "t_center", "position"};
  for (const auto& n : plan.coefficient_names) expect.push_back(n);
  if (table.names() != expect)
    key_error(c, "reference", mfcc.string() + ": columns are not frame, t_center, position, " +
                                  plan.coefficient_names.front() + ".." + plan.coefficient_names.back());
  if (table.rows() != plan.framing.count)
    key_error(c, "reference", mfcc.string() + ": " + std::to_string(table.rows()) + " frames, this run has " +
                                  std::to_string(plan.framing.count));
  const auto& tc = table.column("t_center");
  for (std::size_t j = 0; j < tc.size(); ++j)
    if (std::abs(tc[j] - plan.t_center[j]) > 1e-9)
      key_error(c, "reference", mfcc.string() + ": line " + std::to_string(table.line_of_row(j)) + ": frame " +
                                    std::to_string(j) + " is centred at t = " + option_number(tc[j]) +
                                    " s, this run's at " + option_number(plan.t_center[j]) + " s");
  const Eigen::Index F = static_cast<Eigen::Index>(plan.framing.count);
  const Eigen::Index K = static_cast<Eigen::Index>(plan.coefficient_names.size());
  plan.reference_coefficients.resize(F, K);
  for (Eigen::Index k = 0; k < K; ++k) {
    const auto& col = table.column(plan.coefficient_names[static_cast<std::size_t>(k)]);
    for (Eigen::Index j = 0; j < F; ++j) plan.reference_coefficients(j, k) = col[static_cast<std::size_t>(j)];
  }
  plan.has_reference = true;
  plan.reference_mfcc = mfcc;

  // Allowed, but worth saying: these change what the DI measures.
  const nlohmann::json their_cfg = ref.config.value_or(nlohmann::json::object());
  const nlohmann::json damage = at_path(their_cfg, "bridge/damage");
  bool damaged = false;
  if (damage.is_array())
    for (const auto& d : damage) damaged = damaged || d.value("severity", 0.0) > 0.0;
  if (damaged)
    plan.warnings.push_back("the reference " + run_json.string() +
                            " has bridge damage (severity > 0): the DI then compares two damage states");
  const nlohmann::json their_noise = at_path(theirs, "noise");
  if (plan.noise > 0.0 && same_value(at_path(theirs, "noise/stream"), stream_json(plan.noise_stream)))
    plan.warnings.push_back("this run and its reference " + run_json.string() +
                            " draw their measurement noise from the same stream (features.noise_seed = " +
                            std::to_string(plan.noise_stream.seed) + ", noise_substream = " +
                            std::to_string(plan.noise_stream.substream) +
                            "); give each crossing its own noise_seed for independent noise");
  if (!same_value(at_path(theirs, "noise/e"), at_path(mine, "noise/e")))
    plan.warnings.push_back("features.noise = " + json_text(at_path(mine, "noise/e")) + " here but " +
                            json_text(at_path(theirs, "noise/e")) + " in the reference " + run_json.string());

  nlohmann::json r;
  r["mfcc_csv"] = mfcc.string();
  r["run_json"] = run_json.string();
  r["config_file"] = ref.config_file.value_or("");
  r["noise"] = their_noise;
  r["track"] = at_path(their_cfg, "track/irregularity").is_null()
                   ? nlohmann::json(nullptr)
                   : nlohmann::json{{"irregularity", at_path(their_cfg, "track/irregularity")},
                                    {"seed", at_path(their_cfg, "track/seed")}};
  r["same_track_profile"] = same_value(at_path(their_cfg, "track/irregularity"),
                                       at_path(c.resolved, "track/irregularity")) &&
                            same_value(at_path(their_cfg, "track/seed"), at_path(c.resolved, "track/seed"));
  for (const char* k : {"track/profile_scenario", "track/profile_sample", "track/profile_substream",
                        "track/profile_crossing"})
    r["same_track_profile"] = r["same_track_profile"].get<bool>() &&
                              same_value(at_path(their_cfg, k), at_path(c.resolved, k));
  r["damage"] = damage;
  plan.meta["reference"] = r;
}

}  // namespace

FeaturePlan plan_features(const SimulationConfig& c, const vtbi::System& system) {
  const FeaturesConfig& f = c.features;
  const sig::FeatureOptions& o = f.options;
  const OptionFail fail = [&c](const std::string& key, const std::string& what) { key_error(c, key, what); };
  FeaturePlan plan;

  // The channel must be one of the recorded probes.
  const std::string column = vtbi::car_channel(o.channel, o.car, system.params().vehicle.instrumented_car);
  std::vector<std::string> channels;
  for (const auto& p : system.probes()) channels.push_back(p.name);
  bool known = false;
  for (const auto& n : channels) known = known || n == column;
  if (!known) {
    std::string list;
    for (const auto& n : channels) list += (list.empty() ? "" : ", ") + n;
    fail(o.car > 0 ? "car" : "channel", "'" + column + "' is not a recorded channel of this model (channels: " + list + ")");
  }
  plan.channel = column;
  plan.noise = o.noise;
  plan.noise_stream = f.noise_stream();
  plan.fs = 1.0 / c.crossing.newmark.dt;
  plan.samples = static_cast<std::size_t>(vtbi::crossing_steps(system, c.crossing) + 1);
  const double t0 = system.body_centre_time(system.bridge_start(), o.car);
  const double t1 = system.body_centre_time(system.bridge_end(), o.car);
  const double v = system.speed();
  const std::string record = "the simulated record (" + std::to_string(plan.samples) + " samples at fs = " +
                             option_number(plan.fs) + " Hz, simulation.dt = " +
                             option_number(c.crossing.newmark.dt) + " s)";
  if (o.framing == sig::FramingKind::bridge) {
    sig::BridgeFraming bf;
    try {
      bf = vtbi::crossing_framing(system, plan.fs, plan.samples, o.bridge_framing(), o.car);
    } catch (const std::invalid_argument& e) {
      std::string hint;
      if (c.crossing.duration > 0.0)
        hint = " (simulation.duration = " + option_number(c.crossing.duration) +
               " s; the body centre of the instrumented car leaves the bridge at t = " + option_number(t1) + " s)";
      fail("frames", std::string(e.what()) + hint);
    }
    plan.framing = bf.framing;
    plan.t_center = bf.t_center;
    plan.position = bf.position;
  } else {
    plan.framing = make_explicit_framing(plan.samples, o, record, fail);
    for (std::size_t j = 0; j < plan.framing.count; ++j) {
      plan.t_center.push_back(plan.framing.center_time(j, plan.fs));
      plan.position.push_back(v * (plan.t_center.back() - t0));
    }
  }

  with_option_names(fail, [&] {
    o.validate_for(plan.fs, plan.framing.window, record);
    plan.pipeline = std::make_unique<sig::FeaturePipeline>(plan.fs, o);
  });
  try {
    plan.extractor = &plan.pipeline->extractor(plan.framing.window);
  } catch (const std::invalid_argument& e) {
    fail("filters", e.what());
  }
  plan.coefficient_names = sig::coefficient_names(*plan.extractor);
  for (const auto& w : plan.extractor->warnings()) plan.warnings.push_back(w);

  const auto& ex = *plan.extractor;
  const sig::MfccOptions& mo = o.mfcc;
  nlohmann::json& m = plan.meta;
  m["channel"] = plan.channel;
  m["fs"] = plan.fs;
  m["samples"] = plan.samples;
  m["noise"] = {{"e", o.noise}, {"stream", stream_json(plan.noise_stream)}};
  nlohmann::json starts = nlohmann::json::array();
  for (std::size_t j = 0; j < plan.framing.count; ++j) starts.push_back(plan.framing.first_sample(j));
  m["framing"] = {{"kind", sig::to_string(o.framing)},
                  {"frames", plan.framing.count},
                  {"overlap", o.overlap},
                  {"window", plan.framing.window},
                  {"hop", plan.framing.hop},
                  {"starts", starts},
                  {"t_center", plan.t_center},
                  {"position", plan.position},
                  {"bridge_entry_time_s", t0},
                  {"bridge_exit_time_s", t1}};
  m["mfcc"] = {{"filters", mo.n_points},
               {"fmin", mo.f_min},
               {"fmax", mo.f_max},
               {"mel", sig::to_string(mo.mel)},
               {"dct", sig::to_string(mo.dct)},
               {"n_fft", ex.n_fft()},
               {"hann", sig::to_string(mo.hann)},
               {"subtract_mean", mo.subtract_mean},
               {"coefficients", ex.coefficients()},
               {"first_coefficient", ex.first_coefficient_index()}};

  if (!f.reference.empty()) load_reference(c, plan);
  return plan;
}

FeatureOutput compute_features(const FeaturePlan& plan, const vtbi::CrossingRecord& record) {
  if (record.rows() != plan.samples)
    throw std::logic_error("features: the record has " + std::to_string(record.rows()) + " rows, the plan expected " +
                           std::to_string(plan.samples));
  const std::size_t col = static_cast<std::size_t>(record.index(plan.channel));
  std::vector<double> a(record.rows());
  for (std::size_t r = 0; r < a.size(); ++r) a[r] = record.at(r, col);
  FeatureOutput out;
  out.meta = plan.meta;
  sig::FeatureWorkspace ws;
  plan.pipeline->compute(a, plan.framing, plan.noise_stream, ws, out.coefficients);
  out.meta["noise"]["channel_std"] = ws.channel_std();
  out.meta["noise"]["std"] = ws.noise_std();
  std::vector<std::string> warnings = plan.warnings;
  if (ws.floored_count() > 0)
    warnings.push_back(std::to_string(ws.floored_count()) + " filter energies were zero and floored");
  out.meta["warnings"] = warnings;

  std::vector<std::string> names{"frame", "t_center", "position"};
  for (const auto& n : plan.coefficient_names) names.push_back(n);
  CsvWriter w(names);
  std::vector<double> row(names.size());
  for (std::size_t j = 0; j < plan.framing.count; ++j) {
    row[0] = static_cast<double>(j);
    row[1] = plan.t_center[j];
    row[2] = plan.position[j];
    for (Eigen::Index k = 0; k < out.coefficients.cols(); ++k)
      row[3 + static_cast<std::size_t>(k)] = out.coefficients(static_cast<Eigen::Index>(j), k);
    w.add_row(row);
  }
  out.mfcc_csv = w.text();

  if (plan.has_reference) {
    out.di = sig::FeaturePipeline::damage_index(plan.reference_coefficients, out.coefficients);
    CsvWriter d({"frame", "t_center", "position", "di"});
    for (std::size_t j = 0; j < plan.framing.count; ++j) {
      const double r4[4] = {static_cast<double>(j), plan.t_center[j], plan.position[j],
                            out.di[static_cast<Eigen::Index>(j)]};
      d.add_row(r4);
    }
    out.di_csv = d.text();
  }
  return out;
}

}  // namespace driveby::app
