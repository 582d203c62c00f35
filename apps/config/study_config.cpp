// The study file reader (docs/studies.md), one function per section under
// load_study_config; the sections share the key helpers of the anonymous
// namespace below.
#include "apps/config/study_config.hpp"

#include "apps/config/features_options.hpp"
#include "apps/common/input_error.hpp"
#include "apps/config/model_config.hpp"
#include "apps/config/toml_reader.hpp"
#include "kernels/common/format.hpp"
#include "kernels/irregularity/profile.hpp"
#include "kernels/signal/framing.hpp"
#include "kernels/vtbi/crossing.hpp"
#include "kernels/vtbi/crossing_framing.hpp"
#include "kernels/vtbi/system.hpp"
#include "montecarlo/engine.hpp"

#include <algorithm>
#include <cctype>
#include <iterator>
#include <cstdio>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

namespace driveby::app {

namespace mc = driveby::montecarlo;

namespace {

constexpr long kLongMax = std::numeric_limits<long>::max();

std::string line_of(const toml::value& v) { return " (line " + std::to_string(v.location().line()) + ")"; }

[[noreturn]] void key_fail(const std::string& file, const std::string& key, const toml::value* v, const std::string& what) {
  throw InputError(file + ": key '" + key + "'" + (v ? line_of(*v) : std::string()) + ": " + what);
}

/// A copy of `table` (or an empty table) from which the caller takes keys it
/// reads itself before the rest goes to a strict TableReader.
toml::value table_copy(const toml::value& root, const std::string& name) {
  const auto& t = root.as_table();
  const auto it = t.find(name);
  if (it == t.end()) return toml::value(toml::table{});
  return it->second;
}

const toml::value* take(toml::value& table, const std::string& key, std::optional<toml::value>& store) {
  auto& t = table.as_table();
  const auto it = t.find(key);
  if (it == t.end()) return nullptr;
  store = it->second;
  t.erase(it);
  return &*store;
}

/// Keys a study sets elsewhere must not appear in a model section.
void refuse(const toml::value& table, const std::string& section, const std::string& file,
            const std::vector<std::pair<std::string, std::string>>& keys) {
  if (!table.is_table()) return;
  const auto& t = table.as_table();
  for (const auto& [k, why] : keys) {
    const auto it = t.find(k);
    if (it != t.end()) key_fail(file, section + "." + k, &it->second, "not allowed in a study file: " + why);
  }
}

mc::Distribution read_distribution(const toml::value* v, const std::string& key, const std::string& file,
                                   nlohmann::json& resolved, double fixed_default, bool positive) {
  mc::Distribution d = mc::Distribution::fixed_at(fixed_default);
  // A bare number is a fixed value: the same study (and hash) as
  // { distribution = "fixed", value = x }, its checks naming KEY.value.
  toml::value bare;
  if (v && (v->is_floating() || v->is_integer())) {
    bare = toml::table{{"value", *v}};
    v = &bare;
  }
  toml::value empty(toml::table{});
  const toml::value* t = v ? v : &empty;
  if (v && !v->is_table())
    key_fail(file, key, v, "must be a number (a fixed value) or a table such as { distribution = \"normal\", mean = 1.0, "
                         "sd = 0.05 }");
  TableReader r(t, key, file, resolved);
  const std::string kind = r.choice("distribution", "fixed", {"fixed", "normal", "uniform"});
  const double lo = -1e9, hi = 1e9;
  if (kind == "fixed") {
    d.a = r.number("value", fixed_default, lo, hi);
  } else if (kind == "normal") {
    d.kind = mc::DistributionKind::normal;
    d.a = r.number("mean", fixed_default, lo, hi);
    d.b = r.number("sd", 0.0, 0.0, hi);
  } else {
    d.kind = mc::DistributionKind::uniform;
    d.a = r.number("min", fixed_default, lo, hi);
    d.b = r.number("max", fixed_default, lo, hi);
    if (d.b < d.a) r.fail("max", "must be >= " + key + ".min");
  }
  d.quantum = r.number("quantum", 0.0, 0.0, hi);
  r.finish();
  // The support a sample can draw: quantisation can round a positive draw to 0.
  if (positive && !(mc::support_low(d) > 0.0)) {
    const std::string k = d.quantum > 0.0 && d.lowest() > 0.0 ? "quantum" : (kind == "fixed" ? "value" : (kind == "normal" ? "sd" : "min"));
    r.fail(k, "the factor must stay > 0 for every draw (" + d.describe() + " reaches " + readable_number(mc::support_low(d)) +
                  (kind == "normal" ? "; a normal draw can reach mean - 8.6 sd" : "") + ")");
  }
  return d;
}

/// A damage region's value: a bare number (a fixed region, as in
/// [bridge.damage]) or a distribution table (drawn per sample; returns true).
bool read_damage_value(TableReader& g, const std::string& key, double fallback, double lo, double hi, bool open_lo,
                       double& fixed, mc::Distribution& drawn) {
  const toml::value* v = g.raw(key);
  if (v && v->is_table()) {
    drawn = read_distribution(v, g.dotted(key), g.file(), g.resolved_entry(key) = nlohmann::json::object(), fallback,
                              false);
    return true;
  }
  fixed = g.number(key, fallback, lo, hi, open_lo, /*open_hi=*/key == "severity");
  drawn = mc::Distribution::fixed_at(fixed);
  return false;
}

/// [scores]: the novelty scores beside the DI (docs/novelty.md). Absent: no
/// key in the resolved study, so the hash of a study without it is unchanged.
void read_scores(const toml::value& root, const std::string& file, mc::Study& st, nlohmann::json& res) {
  if (!root.is_table() || !root.as_table().count("scores")) return;
  toml::value t = table_copy(root, "scores");
  res["scores"] = nlohmann::json::object();
  std::optional<toml::value> store;
  std::vector<std::string> allowed{"di"};
  for (mc::ScoreKind k : mc::kScoreKinds) allowed.emplace_back(mc::to_string(k));
  // default: every per-frame score (joint, added later, is asked for by name)
  std::vector<std::string> names{"di", "mahalanobis", "pca", "regressed"};
  if (const toml::value* k = take(t, "kinds", store)) {
    const std::string list = "di, mahalanobis, pca, regressed, joint";
    if (!k->is_array() || k->as_array().empty())
      key_fail(file, "scores.kinds", k, "must be a non-empty array of score names from: " + list);
    names.clear();
    for (const auto& e : k->as_array()) {
      if (!e.is_string()) key_fail(file, "scores.kinds", k, "entries must be strings from: " + list);
      const std::string n = e.as_string();
      if (std::find(allowed.begin(), allowed.end(), n) == allowed.end())
        key_fail(file, "scores.kinds", k, "unknown score '" + n + "'; allowed: " + list);
      if (std::find(names.begin(), names.end(), n) != names.end())
        key_fail(file, "scores.kinds", k, "'" + n + "' is listed twice");
      names.push_back(n);
    }
  }
  res["scores"]["kinds"] = names;
  // samples.csv's score columns follow the kinds' fixed order, whatever the listing's.
  for (mc::ScoreKind k : mc::kScoreKinds)
    if (std::find(names.begin(), names.end(), mc::to_string(k)) != names.end()) st.scores.kinds.push_back(k);
  TableReader r(&t, "scores", file, res["scores"]);
  r.hint({"kinds", "shrinkage", "joint_order"});  // read above, or only when given
  const bool learned = !st.scores.kinds.empty();
  st.scores.training_crossings = static_cast<std::uint64_t>(r.integer(
      "training_crossings", learned ? 64 : 0, learned ? 1 : 0, static_cast<long>(mc::kMaxTrainingCrossings)));
  st.scores.pca_variance = r.number("pca_variance", 0.99, 0.0, 1.0, /*open_lo=*/true);
  st.scores.payload_error_sd = r.number("payload_error_sd", 0.0, 0.0, 1.0);
  // Read only when given: a study without them keeps its hash.
  if (r.has("shrinkage")) {
    const std::string sh = r.choice("shrinkage", "identity", {"none", "identity", "diagonal"});
    st.scores.shrinkage = sh == "none" ? mc::ShrinkageKind::none
                                       : (sh == "diagonal" ? mc::ShrinkageKind::diagonal : mc::ShrinkageKind::identity);
  }
  if (r.has("joint_order")) {
    if (!st.scores.has(mc::ScoreKind::joint)) r.fail("joint_order", "is an option of the joint score, which kinds does not list");
    st.scores.joint_order =
        static_cast<unsigned>(r.integer("joint_order", 1, 1, static_cast<long>(mc::kMaxJointOrder)));
  }
  r.finish();
  if (Problem p; !st.scores.IsValidFor(st.assessment, &p)) fail_at_key(root, file, p.under("scores"));
}

/// Study::IsValid's problem as "FILE: key 'KEY' (line N): what", N the line
/// where the file sets KEY or else the nearest key above it that it sets (a
/// region's table when its key is a default); a problem naming no single key
/// (empty, or two keys "a / b") as "FILE: KEY: what".
[[noreturn]] void fail_at_line_of(const toml::value& root, const std::string& file, const Problem& p) {
  if (!p.key.empty() && p.key.find(' ') == std::string::npos) {
    if (find_dotted(root, p.key)) fail_at_key(root, file, p);
    for (std::size_t cut = p.key.rfind('.'); cut != std::string::npos && cut > 0; cut = p.key.rfind('.', cut - 1))
      if (const toml::value* set = find_dotted(root, p.key.substr(0, cut)))
        throw InputError(file + ": key '" + p.key + "'" + line_note(*set) + ": " + p.what);
  }
  throw InputError(file + ": " + p.message());
}

/// [study]
void read_study_section(const DocumentReader& doc, StudyConfig& c) {
  mc::Study& st = c.study;
  nlohmann::json& res = c.resolved;
  TableReader r = doc.section("study", res);
  st.seed = static_cast<std::uint64_t>(r.integer("seed", 1, 0, kLongMax));
  st.samples = static_cast<std::uint64_t>(r.integer("samples", 1, 1, 1000000000L));
  c.device = r.choice("device", "cpu", {"cpu", "cuda"}) == "cuda" ? vtbi::Device::cuda : vtbi::Device::cpu;
  c.lanes = static_cast<std::size_t>(
      r.integer("lanes", 0, 0, c.device == vtbi::Device::cuda ? static_cast<long>(vtbi::cuda::kMaxLanes) : kMaxCpuLanes));
  const std::string ref = r.choice("reference", "baseline", {"baseline", "fresh"});
  st.reference = ref == "fresh" ? mc::ReferenceMode::fresh : mc::ReferenceMode::baseline;
  st.share_profile = r.choice("profile", "shared", {"shared", "independent"}) == "shared";
  st.share_conditions = r.choice("conditions", "independent", {"independent", "shared"}) == "shared";
  if (st.share_conditions && st.reference == mc::ReferenceMode::baseline)
    r.fail("conditions", "'shared' needs study.reference = 'fresh' (the baseline reference runs at nominal conditions)");
  st.newmark.dt = r.number("dt", st.newmark.dt, 0.0, 0.1, /*open_lo=*/true);
  r.finish();
}

/// [grid]: two arrays read here, the damage cases through the strict reader.
void read_grid(const toml::value& root, const std::string& file, mc::Study& st, nlohmann::json& res) {
  toml::value grid = table_copy(root, "grid");
  res["grid"] = nlohmann::json::object();
  std::optional<toml::value> s1, s2;
  const toml::value* speeds = take(grid, "speeds_kmh", s1);
  const toml::value* tracks = take(grid, "track_classes", s2);
  if (!speeds) key_fail(file, "grid.speeds_kmh", nullptr, "is required: a non-empty array of speeds in km/h");
  if (!speeds->is_array() || speeds->as_array().empty())
    key_fail(file, "grid.speeds_kmh", speeds, "must be a non-empty array of speeds in km/h (the grid is empty)");
  for (const auto& v : speeds->as_array()) {
    double x = 0;
    if (v.is_floating()) x = v.as_floating();
    else if (v.is_integer()) x = static_cast<double>(v.as_integer());
    else key_fail(file, "grid.speeds_kmh", speeds, "entries must be numbers (km/h)");
    if (!(x > 0.0 && x <= 1000.0)) key_fail(file, "grid.speeds_kmh", speeds, "entries must be in (0, 1000] km/h (got " + std::to_string(x) + ")");
    st.speeds_kmh.push_back(x);
  }
  res["grid"]["speeds_kmh"] = st.speeds_kmh;
  std::vector<std::string> names;
  if (!tracks) {
    names = {"none"};
  } else {
    if (!tracks->is_array() || tracks->as_array().empty())
      key_fail(file, "grid.track_classes", tracks, "must be a non-empty array of 'none', 'low', 'high' (the grid is empty)");
    for (const auto& v : tracks->as_array()) {
      if (!v.is_string()) key_fail(file, "grid.track_classes", tracks, "entries must be 'none', 'low' or 'high'");
      const std::string s = v.as_string().str;
      if (s != "none" && s != "low" && s != "high")
        key_fail(file, "grid.track_classes", tracks, "entries must be 'none', 'low' or 'high' (got '" + s + "')");
      names.push_back(s);
    }
  }
  for (const auto& s : names)
    st.track_classes.push_back(s == "none" ? mc::TrackClass::none : (s == "low" ? mc::TrackClass::low : mc::TrackClass::high));
  res["grid"]["track_classes"] = names;
  TableReader r(&grid, "grid", file, res["grid"]);
  r.hint({"speeds_kmh", "track_classes"});
  std::set<std::string> seen;
  for (auto d : r.tables("damage")) {
    mc::DamageCase dc;
    d.hint({"count"});  // read only when present
    dc.name = d.string("name", "");
    if (dc.name.empty()) d.fail("name", "every damage case needs a non-empty name");
    if (dc.name.find_first_of(",\"\n") != std::string::npos) d.fail("name", "must not contain commas, quotes or newlines");
    // A '\r' or '\0' in a CSV cell makes readers (pandas) split or cut the row.
    if (std::any_of(dc.name.begin(), dc.name.end(), [](unsigned char c) { return c < 0x20 || c == 0x7f; }))
      d.fail("name", "must not contain control characters (tab, carriage return, NUL, ...: it is a cell of "
                     "scenarios.csv; see docs/limits.md)");
    if (!seen.insert(dc.name).second) d.fail("name", "'" + dc.name + "' names two damage cases");
    bool random = false;
    for (auto g : damage_regions(d, "regions")) {
      vtbi::DamageRegion region;
      mc::RandomDamageRegion drawn;
      random = read_damage_value(g, "position", 0.5 * st.model.bridge.span, 0.0, 1e4, false, region.position,
                                 drawn.position) || random;
      random = read_damage_value(g, "length", region.length, 0.0, 1e4, true, region.length, drawn.length) || random;
      random = read_damage_value(g, "severity", 0.0, 0.0, 1.0, false, region.severity, drawn.severity) || random;
      g.finish();
      dc.regions.push_back(region);
      dc.random_regions.push_back(drawn);
    }
    if (d.has("count")) {
      random = true;
      dc.count = read_distribution(d.raw("count"), d.dotted("count"), file, d.resolved_entry("count"), 1.0, false);
      if (mc::support_high(*dc.count) > static_cast<double>(kMaxDamageRegions) + 0.5)
        d.fail("count", dc.count->describe() + " can draw " + std::to_string(mc::support_high(*dc.count)) +
                            " regions; at most " + std::to_string(kMaxDamageRegions) + " (see docs/limits.md)");
    }
    if (random) dc.regions.clear();
    else dc.random_regions.clear();
    d.finish();
    st.damage.push_back(dc);
  }
  if (st.damage.empty())
    throw InputError(file + ": key 'grid.damage': the grid needs at least one damage case ([[grid.damage]] with a name; "
                            "no regions = healthy)");
  r.finish();
}

/// [variability]
void read_variability(const toml::value& root, const std::string& file, mc::Study& st, nlohmann::json& res) {
  toml::value var = table_copy(root, "variability");
  res["variability"] = nlohmann::json::object();
  std::optional<toml::value> a, b, cc;
  const toml::value* sj = take(var, "speed_jitter_kmh", a);
  const toml::value* pl = take(var, "payload", b);
  const toml::value* bs = take(var, "bridge_stiffness", cc);
  res["variability"]["speed_jitter_kmh"] = nlohmann::json::object();
  res["variability"]["payload"] = nlohmann::json::object();
  res["variability"]["bridge_stiffness"] = nlohmann::json::object();
  st.speed_jitter_kmh = read_distribution(sj, "variability.speed_jitter_kmh", file, res["variability"]["speed_jitter_kmh"], 0.0, false);
  st.payload = read_distribution(pl, "variability.payload", file, res["variability"]["payload"], 1.0, true);
  st.stiffness = read_distribution(bs, "variability.bridge_stiffness", file, res["variability"]["bridge_stiffness"], 1.0, true);
  TableReader vr(&var, "variability", file, res["variability"]);
  vr.hint({"speed_jitter_kmh", "payload", "bridge_stiffness"});
  vr.finish();
}

/// Model sections: the grid sets the speed, the damage and the irregularity.
void read_model_sections(const toml::value& root, const DocumentReader& doc, const std::string& file, mc::Study& st,
                         nlohmann::json& res) {
  refuse(table_copy(root, "vehicle"), "vehicle", file,
       {{"speed_kmh", "speeds come from grid.speeds_kmh"}, {"payload", "payloads come from variability.payload"}});
  refuse(table_copy(root, "track"), "track", file,
         {{"irregularity", "track classes come from grid.track_classes"},
          {"seed", "profiles are drawn from study.seed"},
          {"profile_scenario", "profiles are drawn from study.seed"},
          {"profile_sample", "profiles are drawn from study.seed"},
          {"profile_substream", "profiles are drawn from study.seed"},
          {"profile_crossing", "profiles are drawn from study.seed"},
          {"profile", "a study synthesises its profiles"}});
  refuse(table_copy(root, "bridge"), "bridge", file,
       {{"damage", "damage cases come from [[grid.damage]]"}, {"ei_factor", "EI factors come from variability.bridge_stiffness"}});
  // The shared readers read every key simulate takes; the hints of an
  // unknown key leave out those refused above.
  TableReader vehicle = doc.section("vehicle", res), track = doc.section("track", res),
              bridge = doc.section("bridge", res);
  vehicle.hint({}, {"speed_kmh", "payload"});
  track.hint({}, {"irregularity", "seed", "profile", "profile_scenario", "profile_sample", "profile_substream",
                  "profile_crossing"});
  bridge.hint({}, {"damage", "ei_factor"});
  read_vehicle(vehicle, st.model.vehicle);
  res["vehicle"].erase("speed_kmh");
  IrregularityConfig irr;
  read_track(track, st.model.track, irr);
  for (const char* k : {"irregularity", "seed", "profile"}) res["track"].erase(k);
  st.synthesis = irr.synthesis;
  read_bridge(bridge, st.model.bridge);
  res["bridge"].erase("damage");
}

/// The model's own checks at the grid's speeds, after [grid] and
/// [variability] are read.
void check_model_sections(const toml::value& root, const std::string& file, mc::Study& st) {
  // The model's own checks, naming the key and line that set it, before
  // features are planned on it; the longest crossing is the slowest.
  mc::CrossingDraw d;
  d.speed_kmh = st.speeds_kmh.front();
  check_model(mc::crossing_model(st, d), root, file);
  for (std::size_t i = 0; i < st.damage.size(); ++i) {
    if (Problem p; st.damage[i].random() && !st.damage[i].IsValidFor(st.model.bridge, &p))
      fail_at_key(root, file, p.under("grid.damage[" + std::to_string(i + 1) + "]"));
  }
  // The slowest crossing, before features are planned on it (a window of
  // a crawling crossing overflows the FFT bound first): the lowest grid
  // speed, then with the jitter's lowest draw, each blamed on its own key.
  const double slowest_grid = *std::min_element(st.speeds_kmh.begin(), st.speeds_kmh.end());
  const double jitter_low = mc::support_low(st.speed_jitter_kmh);
  vtbi::CrossingOptions o;
  o.newmark = st.newmark;
  d.speed_kmh = slowest_grid;
  const SlowestSpeed grid_key{"grid.speeds_kmh"}, jitter_key{"variability.speed_jitter_kmh", slowest_grid};
  check_crossing_steps(vtbi::System(mc::crossing_model(st, d)), o, root, file, "study.dt", &grid_key);
  if (jitter_low < 0.0) {
    d.speed_kmh = slowest_grid + jitter_low;
    if (!(d.speed_kmh > 0.0))
      fail_at_key(root, file, "variability.speed_jitter_kmh",
                  "the lowest grid speed, " + readable_number(slowest_grid) + " km/h, plus the jitter can reach " +
                      readable_number(d.speed_kmh) + " km/h; speeds must stay > 0 (the jitter's lowest draw, " +
                      "quantisation included, must be above -" + readable_number(slowest_grid) + " km/h)");
    check_crossing_steps(vtbi::System(mc::crossing_model(st, d)), o, root, file, "study.dt", &jitter_key);
  }
}

/// [features] (one variant, 'default') or [[features]] (named variants):
/// like simulate's, without what a study derives itself.
void read_feature_variants(const toml::value& root, const std::string& file, mc::Study& st, nlohmann::json& res) {
  const auto& top = root.as_table();
  const auto it = top.find("features");
  const bool array = it != top.end() && it->second.is_array();
  if (it != top.end() && !array && !it->second.is_table())
    key_fail(file, "features", &it->second, "must be a table ([features]) or an array of tables ([[features]])");
  std::vector<toml::value> tables;
  if (array) {
    for (const auto& v : it->second.as_array()) {
      if (!v.is_table()) key_fail(file, "features", &it->second, "[[features]] entries must be tables");
      tables.push_back(v);
    }
    if (tables.empty()) key_fail(file, "features", &it->second, "needs at least one feature variant");
  } else {
    tables.push_back(table_copy(root, "features"));
  }
  res["features"] = array ? nlohmann::json::array() : nlohmann::json::object();
  std::set<std::string> names;
  for (std::size_t i = 0; i < tables.size(); ++i) {
    toml::value& ft = tables[i];
    const std::string path = array ? "features[" + std::to_string(i + 1) + "]" : "features";
    nlohmann::json out = nlohmann::json::object();
    mc::FeatureVariant v;
    std::optional<toml::value> name_store, pairing_store;
    const toml::value* name = take(ft, "name", name_store);
    const toml::value* pairing = take(ft, "noise_pairing", pairing_store);
    if (array) {
      if (!name) key_fail(file, path + ".name", nullptr, "every [[features]] variant needs a name");
      if (!name->is_string()) key_fail(file, path + ".name", name, "must be a string");
      v.name = name->as_string().str;
      if (v.name.empty() || v.name.size() > 64 ||
          v.name.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-") !=
              std::string::npos)
        key_fail(file, path + ".name", name,
                 "'" + v.name + "': 1 to 64 letters, digits, '_' or '-' (it is a column value of samples.csv)");
      if (!names.insert(v.name).second)
        key_fail(file, path + ".name", name, "'" + v.name + "' names two feature variants");
      out["name"] = v.name;
    } else if (name) {
      key_fail(file, "features.name", name, "only [[features]] variants have names (a single [features] is 'default')");
    }
    if (pairing) {
      if (!pairing->is_string() ||
          (pairing->as_string().str != "independent" && pairing->as_string().str != "identical"))
        key_fail(file, path + ".noise_pairing", pairing, "must be 'independent' or 'identical'");
      if (pairing->as_string().str == "identical") v.noise_pairing = mc::NoisePairing::identical;
      out["noise_pairing"] = pairing->as_string().str;
    }
    static const std::vector<std::pair<std::string, std::string>> derived = {
        {"enabled", "a study always computes features"},
        {"reference", "the healthy reference is set by study.reference"},
        {"noise_seed", "noise streams are drawn from study.seed"},
        {"noise_substream", "noise streams are drawn from study.seed"},
        {"noise_scenario", "noise streams are drawn from study.seed"},
        {"noise_sample", "noise streams are drawn from study.seed"},
        {"noise_crossing", "noise streams are drawn from study.seed"},
        {"framing", "a study uses bridge-aligned framing"},
        {"window", "a study uses bridge-aligned framing"},
        {"hop", "a study uses bridge-aligned framing"},
        {"start", "a study uses bridge-aligned framing"}};
    refuse(ft, path, file, derived);
    FeaturesConfig f;
    std::vector<std::string> refused;
    for (const auto& kv : derived) refused.push_back(kv.first);
    read_features(&ft, file, out, f, path, array ? std::vector<std::string>{"name", "noise_pairing"} : std::vector<std::string>{"noise_pairing"},
                  refused);
    for (const auto& kv : derived) out.erase(kv.first);
    v.options = f.options;
    check_feature_car(ft, path, file, v.options, st.model.vehicle);
    // The options checked against the nominal record (first grid speed).
    mc::CrossingDraw d;
    d.speed_kmh = st.speeds_kmh.front();
    const double fs = 1.0 / st.newmark.dt;
    std::size_t window = 0;
    try {
      const vtbi::System sys(mc::crossing_model(st, d));
      vtbi::CrossingOptions o;
      o.newmark = st.newmark;
      const auto bf = vtbi::crossing_framing(sys, fs, static_cast<std::size_t>(vtbi::crossing_steps(sys, o) + 1),
                                             v.options.bridge_framing(), v.options.car);
      window = bf.framing.window;
    } catch (const std::invalid_argument& e) {
      throw InputError(file + ": key '" + path + ".frames': at " + std::to_string(st.speeds_kmh.front()) +
                       " km/h: " + e.what());
    }
    if (Problem p; !v.options.IsValidFor(fs, window,
                                         "the simulated record at " + std::to_string(st.speeds_kmh.front()) + " km/h",
                                         &p)) {
      nlohmann::json scratch;
      TableReader(&ft, path, file, scratch).fail(p);
    }
    if (i > 0 && v.options.frames != st.variants.front().options.frames) {
      nlohmann::json scratch;
      TableReader(&ft, path, file, scratch)
          .fail("frames", std::to_string(v.options.frames) + ": every variant needs the same number of frames (" +
                              std::to_string(st.variants.front().options.frames) +
                              " in features[1]): samples.csv has one row per frame");
    }
    if (array) res["features"].push_back(out);
    else res["features"] = out;
    st.variants.push_back(v);
  }
  st.features = st.variants.front().options;
}

/// [assessment]: crossings combined per assessment and per reference.
void read_assessment(const toml::value& root, const std::string& file, mc::Study& st, nlohmann::json& res) {
  toml::value at = table_copy(root, "assessment");
  res["assessment"] = nlohmann::json::object();
  std::optional<toml::value> store;
  if (const toml::value* n = take(at, "crossings", store)) {
    const std::string range = "[1, " + std::to_string(mc::kMaxAssessmentCrossings) + "]";
    if (!n->is_array() || n->as_array().empty())
      key_fail(file, "assessment.crossings", n,
               "must be a non-empty array of crossings per assessment, e.g. [1, 4, 16, 64]");
    st.assessment.crossings.clear();
    for (const auto& e : n->as_array()) {
      if (!e.is_integer()) key_fail(file, "assessment.crossings", n, "entries must be integers in " + range);
      const auto x = e.as_integer();
      if (x < 1 || x > static_cast<long>(mc::kMaxAssessmentCrossings))
        key_fail(file, "assessment.crossings", n,
                 "entries must be in " + range + " (got " + std::to_string(x) + ")");
      if (!st.assessment.crossings.empty() && static_cast<std::uint64_t>(x) <= st.assessment.crossings.back())
        key_fail(file, "assessment.crossings", n,
                 "must be strictly ascending (" + std::to_string(x) + " after " +
                     std::to_string(st.assessment.crossings.back()) + ")");
      st.assessment.crossings.push_back(static_cast<std::uint64_t>(x));
    }
  }
  res["assessment"]["crossings"] = st.assessment.crossings;
  TableReader r(&at, "assessment", file, res["assessment"]);
  r.hint({"crossings", "speed_window_kmh", "payload_window"});  // read above, or only when given
  st.assessment.reference_crossings = static_cast<std::uint64_t>(
      r.integer("reference_crossings", 1, 1, static_cast<long>(mc::kMaxAssessmentCrossings)));
  st.assessment.average =
      r.choice("average", "mfcc", {"mfcc", "energy"}) == "energy" ? mc::AverageKind::energy : mc::AverageKind::mfcc;
  // The gates are read only when given, so a study without them keeps its hash.
  if (r.has("speed_window_kmh"))
    st.assessment.speed_window_kmh = r.number("speed_window_kmh", 0.0, 0.0, 1000.0, /*open_lo=*/true);
  if (r.has("payload_window")) st.assessment.payload_window = r.number("payload_window", 0.0, 0.0, 1.0, true);
  r.finish();
}

/// [output]: samples.csv or samples.h5, and the features; a resume may
/// change it, so it stays out of the study's hash.
void read_output(const DocumentReader& doc, StudyConfig& c) {
  nlohmann::json holder;
  TableReader r = doc.section("output", holder);
  c.output.format = *mc::samples_format_named(r.choice("format", "csv", {"csv", "hdf5"}));
  if (const toml::value* v = r.raw("features")) {
    if (!v->is_boolean()) r.fail("features", "must be true or false");
    c.output.features = v->as_boolean();
    c.output_features_line = v->location().line();
  }
  c.output.chunk_rows = static_cast<std::size_t>(
      r.integer("chunk_rows", 4096, 1, static_cast<long>(mc::kMaxChunkRows)));
  r.finish();
  c.output_resolved = holder["output"];
}

}  // namespace

StudyConfig load_study_config(const std::filesystem::path& path) {
  return load_study_config(parse_toml_file(path), path);
}

StudyConfig load_study_config(const toml::value& root, const std::filesystem::path& path) {
  const std::string file = path.string();
  StudyConfig c;
  c.source = path;
  mc::Study& st = c.study;
  nlohmann::json& res = c.resolved;
  // [[features]] (an array of tables) is read below; the document reader
  // takes sections that are tables only.
  toml::value sections = root;
  sections.as_table().erase("features");
  const DocumentReader doc(sections, file,
                           {"study", "grid", "variability", "features", "assessment", "vehicle", "track", "bridge", "scores",
                            "output"});
  // The order of the sections matters: the model before [grid], whose
  // damage regions default to the middle of the study's span; the model
  // checked at the grid's speeds and jitter; the features on the model; the
  // scores on the assessment.
  read_study_section(doc, c);
  read_model_sections(root, doc, file, st, res);
  read_grid(root, file, st, res);
  read_variability(root, file, st, res);
  check_model_sections(root, file, st);
  read_feature_variants(root, file, st, res);
  read_assessment(root, file, st, res);
  read_scores(root, file, st, res);
  read_output(doc, c);

  if (Problem p; !st.IsValid(&p)) fail_at_line_of(root, file, p);
  nlohmann::json hashed = res;
  hashed["study"].erase("lanes");
  hashed["study"].erase("device");
  c.hash = fnv1a_hex(hashed.dump());
  return c;
}

}  // namespace driveby::app
