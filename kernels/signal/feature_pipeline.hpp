#pragma once
// The one feature pipeline of driveby (paper Sec. 2.3 and 3.2):
//
//   recorded channel --noise--> noisy record --framing--> frames
//     --MFCC--> F x K coefficients;   (reference, test) --Eq. 9--> DI per frame
//
// `simulate` ([features]), `mfcc`, `di` and the Monte Carlo engine all run
// it through FeaturePipeline, configured by one FeatureOptions. The options
// validate themselves (IsValid, record-independent; IsValidFor, against a
// record's fs and window: kernels/common/problem.hpp) and name the offending
// option by its bare key ("filters", "nfft", "window", ...), which each front
// end spells its own way ("features.filters" in a TOML file, "--filters" on
// the command line).
//
// What is computed and in which order is the same as building an
// MfccExtractor and calling add_measurement_noise by hand, so outputs do not
// depend on the front end. Bounds: docs/signal-processing.md, "Limits".
#include "kernels/common/problem.hpp"
#include "kernels/random/streams.hpp"
#include "kernels/signal/framing.hpp"
#include "kernels/signal/mfcc.hpp"

#include <Eigen/Core>

#include <cstddef>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace driveby::signal {

// ---------------------------------------------------------------- limits
// Beyond these the work or memory explodes (std::bad_alloc, an FFTW plan
// that cannot be made) or double arithmetic overflows into NaN.

// kMaxFilterPoints and kMaxFftLength: mfcc.hpp.
/// Most frames per record.
inline constexpr std::size_t kMaxFrames = 1000000;
/// Largest noise level e (noise std = e * std of the clean channel).
inline constexpr double kMaxNoise = 100.0;
/// Largest |sample|: squares of up to kMaxFftLength windowed samples summed
/// by the FFT and the filter bank stay far below the double range (1e308).
inline constexpr double kMaxAbsSample = 1e100;

/// What FeaturePipeline throws for a bad option: the Problem of
/// FeatureOptions::IsValid (or of fs); what() is the problem's `what`.
class OptionError : public std::invalid_argument {
 public:
  explicit OptionError(Problem problem) : std::invalid_argument(problem.what), problem_(std::move(problem)) {}
  const Problem& problem() const { return problem_; }
  const std::string& key() const { return problem_.key; }

 private:
  Problem problem_;
};

enum class FramingKind {
  bridge,     ///< frames centred on the body centre's passage of x_j = j L/(F-1) (vtbi::crossing_framing)
  explicit_,  ///< window / hop / start in samples
  covering,   ///< F frames spread evenly over the record (covering_framing)
};

const char* to_string(FramingKind kind);
const char* to_string(MelScale scale);
const char* to_string(DctType type);
const char* to_string(HannKind kind);

struct FeatureOptions {
  std::string channel = "body_acc";   ///< recorded channel the features are taken from
  /// Car whose channel it is (1-based; 0 = the model's instrumented car):
  /// frames are centred on that car's body centre (vtbi::car_channel names
  /// the record column). Vehicle channels only.
  int car = 0;
  double noise = 0.05;                ///< e in [0, kMaxNoise]: noise std = e * std(clean channel); 0 = none
  FramingKind framing = FramingKind::bridge;
  /// F: bridge >= 2, covering >= 1; explicit: 0 = all frames that fit.
  std::size_t frames = 22;
  double overlap = 34.0 / 64.0;       ///< of consecutive windows, [0, 1): window/hop = 1/(1 - overlap)
  std::optional<std::size_t> window;  ///< explicit: samples per frame (>= 2); unset = from hop
  /// bridge: > 0 fixes every frame's length in samples whatever the speed
  /// (BridgeFramingOptions::window); 0 = the paper's, from the hop.
  std::size_t fixed_window = 0;
  std::optional<std::size_t> hop;     ///< explicit: samples between frame starts (>= 1); unset = from window
  std::size_t start = 0;              ///< explicit: first sample of frame 0
  MfccOptions mfcc;                   ///< n_fft 0 = automatic per window length

  double window_over_hop() const { return 1.0 / (1.0 - overlap); }
  BridgeFramingOptions bridge_framing() const { return {frames, window_over_hop(), fixed_window}; }

  /// Record-independent checks (ranges and limits): the problem's key is the
  /// option's bare name, its `what` starts with the offending value.
  bool IsValid(Problem* problem = nullptr) const;
  /// IsValid plus the checks against a record sampled at fs cut into frames
  /// of `window` samples (Nyquist, n_fft >= window, an FFT length exists);
  /// `source` names the record in messages.
  bool IsValidFor(double fs, std::size_t window, const std::string& source, Problem* problem = nullptr) const;
  /// IsValidFor, throwing OptionError.
  void validate_for(double fs, std::size_t window, const std::string& source) const;
};

/// Reusable scratch memory of one thread: the noisy copy of the channel and
/// the MFCC buffers. Create it once and pass it to every compute().
class FeatureWorkspace {
 public:
  FeatureWorkspace();
  ~FeatureWorkspace();
  FeatureWorkspace(FeatureWorkspace&&) noexcept;
  FeatureWorkspace& operator=(FeatureWorkspace&&) noexcept;

  /// The record the last compute() framed (the channel plus its noise).
  std::span<const double> record() const { return {record_.data(), record_.size()}; }
  double channel_std() const { return channel_std_; }  ///< population std of the last clean channel
  double noise_std() const { return noise_std_; }      ///< noise std added to it (0 without noise)
  /// Filter energies floored over every compute() with this workspace.
  std::size_t floored_count() const { return floored_; }
  /// Set to keep LogX_n of every frame: log_energies() is then F x (N_f - 2)
  /// after compute() (the mel-energy stage, before the cepstral transform).
  bool keep_log_energies = false;
  const Eigen::MatrixXd& log_energies() const { return log_energies_; }

 private:
  friend class FeaturePipeline;
  MfccWorkspace& mfcc_for(const MfccExtractor& ex);
  std::vector<double> record_;
  std::vector<double> row_;
  std::unique_ptr<MfccWorkspace> mfcc_;
  double channel_std_ = 0.0, noise_std_ = 0.0;
  std::size_t floored_ = 0;
  Eigen::MatrixXd log_energies_;
};

class FeaturePipeline {
 public:
  /// Validates the options once (OptionError) for records sampled at fs.
  FeaturePipeline(double fs, const FeatureOptions& options);
  ~FeaturePipeline();
  FeaturePipeline(FeaturePipeline&&) noexcept;
  FeaturePipeline& operator=(FeaturePipeline&&) noexcept;

  double fs() const { return fs_; }
  const FeatureOptions& options() const { return options_; }

  /// The extractor for frames of `window` samples, built on first use and
  /// kept (window lengths of one FFT length share one plan and bank). Thread-safe; throws
  /// std::invalid_argument (MfccExtractor's "mfcc: ...") if the options do not fit this window
  /// (e.g. n_fft < window): IsValidFor names the key of such a problem beforehand.
  const MfccExtractor& extractor(std::size_t window) const;

  /// noise -> framing -> MFCC: copies `channel` into the workspace, adds
  /// e * std * N(0, 1) from stream `noise` (when e > 0), and writes the F x K
  /// coefficients of `framing` into `coefficients` (resized if needed).
  /// Throws std::invalid_argument for a sample beyond kMaxAbsSample or a
  /// frame outside the record, std::domain_error if a coefficient is not
  /// finite. Allocates nothing per frame.
  void compute(std::span<const double> channel, const Framing& framing, const random::StreamId& noise,
               FeatureWorkspace& ws, Eigen::MatrixXd& coefficients) const;

  /// As compute(), but stops before the log: writes the F x (N_f - 2) mel
  /// filter energies (floored) into `energies`, the stage at which records
  /// are averaged for an energy mean.
  void compute_energies(std::span<const double> channel, const Framing& framing, const random::StreamId& noise,
                        FeatureWorkspace& ws, Eigen::MatrixXd& energies) const;
  /// log and Eq. 7 of F x (N_f - 2) energies (compute_energies or a mean of
  /// them) for frames of `window` samples: compute() of one record equals
  /// cepstrum() of its compute_energies() bit for bit.
  void cepstrum(std::size_t window, const Eigen::MatrixXd& energies, FeatureWorkspace& ws,
                Eigen::MatrixXd& coefficients) const;

  /// Eq. 9 per frame of two coefficient sets of the same shape (F x K).
  /// +inf where the reference frame is all zero and the test is not; throws
  /// std::domain_error if a DI comes out NaN.
  static Eigen::VectorXd damage_index(const Eigen::MatrixXd& reference, const Eigen::MatrixXd& test);

 private:
  /// The channel plus its noise into ws.record_.
  void noisy_record(std::span<const double> channel, const random::StreamId& noise, FeatureWorkspace& ws) const;
  struct Cache;
  double fs_;
  FeatureOptions options_;
  std::unique_ptr<Cache> cache_;
};

/// Throws std::invalid_argument naming sample i (0-based) unless every
/// |x_i| <= kMaxAbsSample (NaN and infinities included).
void check_samples(std::span<const double> record);

}  // namespace driveby::signal
