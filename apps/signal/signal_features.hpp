#pragma once
// `driveby mfcc` / `driveby di` on records already in memory: the options as
// the command line names them (--window, --fmax, ...; an unset std::optional
// is a flag left out), the checks and the computation, shared by the command
// line (apps/cli/cmd_mfcc.cpp, which reads the CSV) and the Python module.
// Messages name the options by their command-line flags.
#include "kernels/signal/feature_pipeline.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace driveby::app {

struct SignalFeatureArgs {
  std::string column;  ///< --column: the channel's name
  std::optional<double> fs;
  std::optional<std::size_t> window, hop, frames, nfft;
  std::size_t start = 0, filters = 50;
  double fmax = 60.0;
  std::string mel = "adapted", dct = "paper";
  std::optional<double> noise;
  std::optional<std::uint64_t> seed;
};

/// One signal: `file` names it in messages; fs > 0.
struct SignalRecord {
  std::string file;
  std::vector<double> a;
  double fs = 0.0;
  double t_first = 0.0;  ///< time of sample 0, for the frame centres
};

struct SignalMfcc {
  signal::Framing framing;
  Eigen::MatrixXd coefficients;            ///< frames x K
  std::vector<std::string> names;          ///< k1..kK (or k0.. with --dct ortho)
  std::vector<std::string> warnings;
};
/// `driveby mfcc`: throws InputError.
SignalMfcc signal_mfcc(const SignalRecord& record, const SignalFeatureArgs& args);

struct SignalDi {
  signal::Framing framing;
  Eigen::VectorXd di;                      ///< per frame
  std::vector<std::string> warnings;
};
/// `driveby di`: both records framed over the shorter one's length.
SignalDi signal_di(const SignalRecord& healthy, const SignalRecord& damaged, const SignalFeatureArgs& args);

/// A sample beyond signal::kMaxAbsSample (or not finite) in `record.a`:
/// `where(i)` names sample i in the message.
void check_signal_samples(const std::vector<double>& a, const std::function<std::string(std::size_t)>& where);

}  // namespace driveby::app
