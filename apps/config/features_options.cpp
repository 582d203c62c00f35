#include "apps/config/features_options.hpp"

#include "apps/common/input_error.hpp"

#include <algorithm>
#include <cctype>
#include <iterator>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>

namespace driveby::app {

namespace sig = driveby::signal;

namespace {

constexpr long kLongMax = std::numeric_limits<long>::max();

std::string type_of(const toml::value& v) {
  std::ostringstream s;
  s << v.type();
  return s.str();
}

}  // namespace

std::string option_number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void with_option_names(const OptionFail& fail, const std::function<void()>& body) {
  try {
    body();
  } catch (const sig::OptionError& e) {
    fail(e.key(), e.what());
    throw;  // fail() throws; this only keeps the compiler sure of it
  }
}

void read_features(const toml::value* table, const std::string& file, nlohmann::json& resolved,
                   FeaturesConfig& f, const std::string& path, const std::vector<std::string>& hint_add,
                   const std::vector<std::string>& hint_remove) {
  // `enabled` is the one boolean key; read it here and hand the rest of the
  // table to the strict reader.
  std::optional<toml::value> rest;
  const toml::value* t = table;
  if (table && table->is_table()) {
    const auto& tab = table->as_table();
    const auto it = tab.find("enabled");
    if (it != tab.end()) {
      if (!it->second.is_boolean())
        throw InputError(file + ": key '" + path + ".enabled'" + line_note(it->second) +
                         ": must be true or false (got " + type_of(it->second) + ")");
      f.enabled = it->second.as_boolean();
      rest = *table;
      rest->as_table().erase("enabled");
      t = &*rest;
    }
  }
  resolved["enabled"] = f.enabled;
  sig::FeatureOptions& o = f.options;
  TableReader r(t, path, file, resolved);
  // The keys read only when given, less those the caller refuses.
  std::vector<std::string> add = hint_add;
  for (const char* k : {"enabled", "car", "noise_scenario", "noise_sample", "noise_crossing", "window", "hop", "start",
                        "fixed_window"})
    if (std::find(hint_remove.begin(), hint_remove.end(), k) == hint_remove.end()) add.emplace_back(k);
  r.hint(add, hint_remove);
  o.channel = r.string("channel", o.channel);
  // Recorded only when given, so that a file without it resolves as before.
  if (r.has("car")) o.car = static_cast<int>(r.integer("car", 1, 1, 64));
  o.noise = r.number("noise", o.noise, 0.0, sig::kMaxNoise);
  f.noise_seed = static_cast<std::uint64_t>(r.integer("noise_seed", static_cast<long>(f.noise_seed), 0, kLongMax));
  f.noise_substream = static_cast<std::uint32_t>(r.integer("noise_substream", f.noise_substream, 0, 4294967295L));
  // Recorded only when given, so that a file without them resolves as before.
  if (r.has("noise_scenario")) f.noise_scenario = r.id64("noise_scenario");
  if (r.has("noise_sample")) f.noise_sample = r.id64("noise_sample");
  if (r.has("noise_crossing"))
    f.noise_crossing = static_cast<std::uint32_t>(r.integer("noise_crossing", 0, 0, 4294967295L));
  const bool explicit_keys = r.has("window") || r.has("hop") || r.has("start");
  const bool is_explicit = r.choice("framing", explicit_keys ? "explicit" : "bridge", {"bridge", "explicit"}) == "explicit";
  o.framing = is_explicit ? sig::FramingKind::explicit_ : sig::FramingKind::bridge;
  const bool frames_given = r.has("frames");
  o.frames = static_cast<std::size_t>(r.integer("frames", static_cast<long>(o.frames), 1, static_cast<long>(sig::kMaxFrames)));
  if (!is_explicit && o.frames < 2) r.fail("frames", "must be at least 2 for framing = 'bridge' (got 1)");
  if (is_explicit && !frames_given) {
    o.frames = 0;  // all that fit
    resolved["frames"] = nullptr;
  }
  o.overlap = r.number("overlap", o.overlap, 0.0, 1.0, false, /*open_hi=*/true);
  for (const char* key : {"window", "hop", "start"}) {
    if (!r.has(key)) {
      resolved[key] = nullptr;
      continue;
    }
    if (!is_explicit) r.fail(key, "only applies with features.framing = 'explicit'");
    const std::string k = key;
    const long hi = k == "start" ? 1000000000L : static_cast<long>(sig::kMaxFftLength);
    const long v = r.integer(key, 0, k == "start" ? 0 : (k == "window" ? 2 : 1), hi);
    if (k == "window") o.window = static_cast<std::size_t>(v);
    else if (k == "hop") o.hop = static_cast<std::size_t>(v);
    else o.start = static_cast<std::size_t>(v);
  }
  if (r.has("fixed_window")) {
    if (is_explicit) r.fail("fixed_window", "only applies with features.framing = 'bridge' (use window)");
    o.fixed_window =
        static_cast<std::size_t>(r.integer("fixed_window", 0, 2, static_cast<long>(sig::kMaxFftLength)));
  }
  if (is_explicit && !o.window && !o.hop)
    r.fail("framing", "'explicit' needs features.window or features.hop (samples)");
  o.mfcc.n_fft = static_cast<std::size_t>(r.integer("nfft", 0, 0, static_cast<long>(sig::kMaxFftLength)));
  o.mfcc.n_points = static_cast<std::size_t>(
      r.integer("filters", static_cast<long>(o.mfcc.n_points), 3, static_cast<long>(sig::kMaxFilterPoints)));
  o.mfcc.f_max = r.number("fmax", o.mfcc.f_max, 0.0, 1e9, /*open_lo=*/true);
  o.mfcc.mel = r.choice("mel", sig::to_string(o.mfcc.mel), {"adapted", "standard"}) == "adapted"
                   ? sig::MelScale::adapted
                   : sig::MelScale::standard;
  o.mfcc.dct = r.choice("dct", sig::to_string(o.mfcc.dct), {"paper", "ortho"}) == "paper" ? sig::DctType::paper
                                                                                            : sig::DctType::ortho;
  // Recorded only when given, so that a file without it resolves as before.
  if (const toml::value* z = r.raw("drop_zero_coefficient")) {
    if (!z->is_boolean()) r.fail("drop_zero_coefficient", "must be true or false (got " + type_of(*z) + ")");
    o.mfcc.drop_zero = z->as_boolean();
    r.resolved_entry("drop_zero_coefficient") = o.mfcc.drop_zero;
  }
  f.reference_text = r.string("reference", "");
  f.reference = f.reference_text;
  r.finish();
  if (Problem p; !o.IsValid(&p)) r.fail(p);
}

/// A variant's car: one the train has, a vehicle channel, and no car
/// spelt into the channel name (its frames would follow the wrong car).
void check_feature_car(const toml::value& table, const std::string& path, const std::string& file,
                       const sig::FeatureOptions& o, const vtbi::VehicleParams& vehicle) {
  nlohmann::json scratch;
  const TableReader r(&table, path, file, scratch);
  if (o.channel.size() > 4 && o.channel.compare(0, 3, "car") == 0 &&
      std::isdigit(static_cast<unsigned char>(o.channel[3])))
    r.fail("channel", "'" + o.channel + "': name the car with " + path + ".car and the channel without it (e.g. "
                          "channel = 'body_acc', car = 3)");
  if (o.car == 0) return;
  const int cars = vehicle.model == vtbi::VehicleModel::car10 ? vehicle.cars : 1;
  if (vehicle.model != vtbi::VehicleModel::car10)
    r.fail("car", std::to_string(o.car) + ": cars are recorded one by one only with vehicle.model = 'car10'");
  if (o.car > cars)
    r.fail("car", std::to_string(o.car) + ": must be in [1, " + std::to_string(cars) + "] (vehicle.cars = " +
                      std::to_string(cars) + ")");
  static const char* const vehicle_channels[] = {"body_acc", "body_pitch_acc", "front_bogie_acc", "rear_bogie_acc"};
  if (std::find(std::begin(vehicle_channels), std::end(vehicle_channels), o.channel) == std::end(vehicle_channels))
    r.fail("channel", "'" + o.channel + "' is not a channel of a car (with " + path +
                          ".car: body_acc, body_pitch_acc, front_bogie_acc, rear_bogie_acc)");
}

sig::Framing make_explicit_framing(std::size_t n, const sig::FeatureOptions& o, const std::string& what,
                                   const OptionFail& fail) {
  if (Problem p; !o.IsValid(&p)) fail(p.key, p.what);
  if (o.start >= n)
    fail("start", std::to_string(o.start) + " is past the last sample of " + what + " (" + std::to_string(n) +
                      " samples)");
  const double r = o.window_over_hop();
  const std::size_t W =
      o.window ? *o.window : static_cast<std::size_t>(std::llround(static_cast<double>(*o.hop) * r));
  if (W < 2) fail("window", std::to_string(W) + ": a frame needs at least 2 samples");
  const std::size_t H =
      o.hop ? *o.hop : static_cast<std::size_t>(std::max<long long>(1, std::llround(static_cast<double>(W) / r)));
  if (o.start + W > n)
    fail("window", std::to_string(W) + ": " + what + " has " + std::to_string(n) +
                       " samples, fewer than one window of " + std::to_string(W) + " samples starting at sample " +
                       std::to_string(o.start));
  const std::size_t fit = (n - o.start - W) / H + 1;
  const std::size_t F = o.frames != 0 ? o.frames : fit;
  const std::size_t end = o.start + (F - 1) * H + W;
  if (end > n)
    fail("frames", std::to_string(F) + ": frame " + std::to_string(F - 1) + " would end at sample " +
                       std::to_string(end - 1) + ", past the last sample " + std::to_string(n - 1) + " of " + what +
                       "; at most " + std::to_string(fit) + " frames fit");
  return sig::explicit_framing(o.start, W, H, F, n);
}

}  // namespace driveby::app
