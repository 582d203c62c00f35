#pragma once
// The `[features]` section of the simulate configuration: MFCC features of a
// recorded channel of the crossing (mfcc.csv) and, against a named healthy
// reference run, the damage index per frame (di.csv), in the same call.
// Keys, defaults and ranges: docs/configuration.md; outputs: docs/outputs.md.
//
// Flow in `driveby simulate`:
//   read_features()      while the TOML file is read (apps/config/features_options.hpp)
//   plan_features()      before integrating: channel, framing, MFCC options,
//                        and the healthy reference (loaded and checked to
//                        share fs, channel, framing and MFCC options)
//   compute_features()   after integrating: noise, MFCC, DI, CSV text and the
//                        run.json block
#include "apps/config/simulation_config.hpp"
#include "kernels/random/streams.hpp"
#include "kernels/signal/feature_pipeline.hpp"
#include "kernels/vtbi/crossing.hpp"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace driveby::app {

/// Everything fixed before the crossing is integrated.
struct FeaturePlan {
  std::string channel;
  double noise = 0.0;
  random::StreamId noise_stream;
  double fs = 0.0;
  std::size_t samples = 0;                 ///< rows of the record (steps + 1)
  signal::Framing framing;
  std::vector<double> t_center;            ///< realised frame centres, s
  std::vector<double> position;            ///< body-centre position on the bridge at each centre, m
  std::unique_ptr<signal::FeaturePipeline> pipeline;
  const signal::MfccExtractor* extractor = nullptr;  ///< the pipeline's, for this framing's window
  std::vector<std::string> coefficient_names;
  nlohmann::json meta;                     ///< the run.json "features" block (reference added later)
  // The healthy reference, when configured.
  bool has_reference = false;
  std::filesystem::path reference_mfcc;    ///< its mfcc.csv
  Eigen::MatrixXd reference_coefficients;  ///< F x K
  std::vector<std::string> warnings;       ///< printed by the command, stored in run.json
};

/// Checks the features against the assembled system and loads the healthy
/// reference. Throws InputError naming the configuration file and the key
/// (and the reference file and what differs for a mismatched reference).
FeaturePlan plan_features(const SimulationConfig& config, const vtbi::System& system);

struct FeatureOutput {
  std::string mfcc_csv;           ///< frame, t_center, position, k1..kK
  std::string di_csv;             ///< frame, t_center, position, di (empty without a reference)
  Eigen::MatrixXd coefficients;   ///< F x K
  Eigen::VectorXd di;             ///< F (empty without a reference)
  nlohmann::json meta;            ///< the run.json "features" block
};

/// Noise on the channel (the response itself stays clean), MFCC per frame,
/// DI against the reference.
FeatureOutput compute_features(const FeaturePlan& plan, const vtbi::CrossingRecord& record);

}  // namespace driveby::app
