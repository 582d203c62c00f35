#pragma once
// The `[features]` settings of a configuration file and the checks every
// front end of the feature pipeline (kernels/signal/feature_pipeline.hpp)
// shares: the `[features]` section of `simulate` and of a study, and the
// `mfcc` / `di` command-line options.
//
// The pipeline's options validate themselves (FeatureOptions::IsValid) and
// name a bad option by its bare key ("fmax", "window", ...) with a `what`
// that starts with the offending value; a front end spells the key its own
// way ("--fmax" on the command line, "key 'features.fmax' (line 7)" in a file)
// and throws InputError. The OptionFail callbacks below do that spelling.
#include "apps/config/toml_reader.hpp"
#include "kernels/random/streams.hpp"
#include "kernels/signal/feature_pipeline.hpp"
#include "kernels/vtbi/parameters.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

namespace driveby::app {

/// Must throw (InputError); called with the option's bare key and a message.
using OptionFail = std::function<void(const std::string& key, const std::string& what)>;

/// Shortest readable text of a number for messages (ostream default, 6 digits).
std::string option_number(double v);

/// Runs `body`; a signal::OptionError it throws (FeaturePipeline's
/// constructor, FeatureOptions::validate_for) goes to `fail` with its key.
void with_option_names(const OptionFail& fail, const std::function<void()>& body);

/// [features] of a simulate or study file (keys: docs/configuration.md).
struct FeaturesConfig {
  bool enabled = false;
  signal::FeatureOptions options;      ///< the pipeline: channel, noise, framing, MFCC
  std::uint64_t noise_seed = 1;
  std::uint32_t noise_substream = 0;
  /// The rest of the noise stream's id, so that a study's crossing (its
  /// crossings.csv noise_* columns) can be re-run alone.
  std::uint64_t noise_scenario = 0;
  std::uint64_t noise_sample = 0;
  std::uint32_t noise_crossing = 0;
  std::filesystem::path reference;     ///< resolved against the config file's folder; empty = none
  std::string reference_text;          ///< as written in the file, for messages

  random::StreamId noise_stream() const {
    return random::StreamId{noise_seed,   random::Purpose::measurement_noise, noise_scenario,
                            noise_sample, noise_substream,                    noise_crossing};
  }
};

/// Reads the [features] table (`table` may be null: section absent). The
/// boolean `enabled` is read here, the rest through TableReader, with the
/// resolved values stored in `resolved`; the options' own checks
/// (FeatureOptions::IsValid) fail naming `<path>.<key>` (a study's variant: `features[2]`).
void read_features(const toml::value* table, const std::string& file, nlohmann::json& resolved,
                   FeaturesConfig& features, const std::string& path = "features",
                   const std::vector<std::string>& hint_add = {}, const std::vector<std::string>& hint_remove = {});

/// features.car / .channel of `table` (at `path`) against the train:
/// a car it has, a vehicle channel, no car spelt into the channel name.
/// Throws InputError naming the key.
void check_feature_car(const toml::value& table, const std::string& path, const std::string& file,
                       const signal::FeatureOptions& options, const vtbi::VehicleParams& vehicle);

/// Explicit framing of a record of n samples from options.window / hop /
/// start / frames (frames 0 = all that fit): frame j covers samples start +
/// j*hop .. start + j*hop + window - 1. A missing window or hop is derived
/// from the other by window = round(hop * window_over_hop). `what` names the
/// record in messages.
signal::Framing make_explicit_framing(std::size_t n, const signal::FeatureOptions& options, const std::string& what,
                                      const OptionFail& fail);

}  // namespace driveby::app
