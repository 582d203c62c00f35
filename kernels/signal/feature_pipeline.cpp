#include "kernels/signal/feature_pipeline.hpp"

#include "kernels/signal/damage_index.hpp"
#include "kernels/signal/noise.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <sstream>

namespace driveby::signal {

namespace {

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

Problem problem(std::string key, std::string what) { return {std::move(key), std::move(what)}; }

/// The first problem of the record-independent checks, or nothing.
std::optional<Problem> first_problem(const FeatureOptions& o) {
  const MfccOptions& m = o.mfcc;
  if (!(o.noise >= 0.0) || !(o.noise <= kMaxNoise))
    return problem("noise", num(o.noise) + ": must be in [0, " + num(kMaxNoise) + "] (a fraction of the channel's std)");
  if (o.framing == FramingKind::bridge && o.frames < 2)
    return problem("frames", std::to_string(o.frames) + ": must be at least 2 for framing = 'bridge'");
  if (o.framing == FramingKind::covering && o.frames < 1)
    return problem("frames", "must be at least 1");
  if (o.frames > kMaxFrames)
    return problem("frames", std::to_string(o.frames) + ": at most " + std::to_string(kMaxFrames) + " frames");
  if (!(o.overlap >= 0.0) || !(o.overlap < 1.0))
    return problem("overlap", num(o.overlap) + ": must be in [0, 1)");
  if (o.window && *o.window < 2)
    return problem("window", std::to_string(*o.window) + ": a frame needs at least 2 samples");
  if (o.window && *o.window > kMaxFftLength)
    return problem("window", std::to_string(*o.window) + ": at most " + std::to_string(kMaxFftLength) +
                                     " samples (the longest FFT)");
  if (o.fixed_window == 1 || o.fixed_window > kMaxFftLength)
    return problem("fixed_window", std::to_string(o.fixed_window) + ": must be in [2, " +
                                           std::to_string(kMaxFftLength) + "] samples");
  if (o.car < 0) return problem("car", std::to_string(o.car) + ": cars are numbered from 1");
  if (o.hop && *o.hop < 1) return problem("hop", std::to_string(*o.hop) + ": must be at least 1 sample");
  if (o.framing == FramingKind::explicit_ && !o.window && !o.hop)
    return problem("window", "is needed (or hop) for an explicit framing");
  if (m.n_points < 3)
    return problem("filters", std::to_string(m.n_points) +
                                      ": the filter bank needs at least 3 points (N_f >= 3 gives N_f - 2 >= 1 triangles)");
  if (m.drop_zero && m.dct != DctType::paper)
    return problem("drop_zero_coefficient", "only applies with dct = 'paper' (the orthonormal DCT has no zero row)");
  if (m.drop_zero && m.n_points < 4)
    return problem("drop_zero_coefficient", std::to_string(m.n_points) +
                                                    " filter points leave no coefficient once k = N_f - 2 is dropped");
  if (m.n_points > kMaxFilterPoints)
    return problem("filters", std::to_string(m.n_points) + ": the filter bank takes at most " +
                                      std::to_string(kMaxFilterPoints) + " points (N_f - 2 = " +
                                      std::to_string(kMaxFilterPoints - 2) + " triangles)");
  if (!(m.f_max > 0.0) || !std::isfinite(m.f_max)) return problem("fmax", num(m.f_max) + ": must be positive");
  if (!(m.f_min >= 0.0) || !(m.f_min < m.f_max))
    return problem("fmin", num(m.f_min) + ": need 0 <= fmin < fmax = " + num(m.f_max));
  if (m.n_fft > kMaxFftLength)
    return problem("nfft", std::to_string(m.n_fft) + ": at most " + std::to_string(kMaxFftLength) +
                                   " (2^22) points");
  if (!(m.energy_floor > 0.0) || !std::isfinite(m.energy_floor))
    return problem("energy_floor", num(m.energy_floor) + ": must be positive and finite");
  return std::nullopt;
}

std::optional<Problem> first_problem_for(const FeatureOptions& o, double fs, std::size_t window,
                                             const std::string& source) {
  if (auto e = first_problem(o)) return e;
  if (!(fs > 0.0) || !std::isfinite(fs)) return problem("fs", num(fs) + ": must be positive");
  const MfccOptions& m = o.mfcc;
  if (m.f_max > 0.5 * fs)
    return problem("fmax", num(m.f_max) + " Hz is above the Nyquist frequency " + num(0.5 * fs) + " Hz of " +
                                   source + " (fs = " + num(fs) + " Hz)");
  if (window < 2) return problem("window", std::to_string(window) + ": a frame needs at least 2 samples");
  if (window > kMaxFftLength)
    return problem("window", std::to_string(window) + " samples: at most " + std::to_string(kMaxFftLength) +
                                     " samples (the longest FFT)");
  if (m.n_fft != 0 && m.n_fft < window)
    return problem("nfft", std::to_string(m.n_fft) + " is shorter than the window (" + std::to_string(window) +
                                   " samples)");
  if (m.n_fft == 0) {
    try {
      (void)default_n_fft(fs, window, m);
    } catch (const std::invalid_argument& e) {
      return problem("filters", std::to_string(m.n_points) + ": " + e.what());
    }
  }
  return std::nullopt;
}

bool report(std::optional<Problem> e, Problem* out) {
  if (!e) return true;
  if (out) *out = std::move(*e);
  return false;
}

}  // namespace

const char* to_string(FramingKind k) {
  switch (k) {
    case FramingKind::bridge: return "bridge";
    case FramingKind::explicit_: return "explicit";
    case FramingKind::covering: return "covering";
  }
  return "?";
}
const char* to_string(MelScale s) { return s == MelScale::adapted ? "adapted" : "standard"; }
const char* to_string(DctType t) { return t == DctType::paper ? "paper" : "ortho"; }
const char* to_string(HannKind k) { return k == HannKind::symmetric ? "symmetric" : "periodic"; }

bool FeatureOptions::IsValid(Problem* problem) const { return report(first_problem(*this), problem); }

bool FeatureOptions::IsValidFor(double fs, std::size_t window, const std::string& source, Problem* problem) const {
  return report(first_problem_for(*this, fs, window, source), problem);
}

void FeatureOptions::validate_for(double fs, std::size_t window, const std::string& source) const {
  if (auto e = first_problem_for(*this, fs, window, source)) throw OptionError(std::move(*e));
}

void check_samples(std::span<const double> a) {
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!(std::abs(a[i]) <= kMaxAbsSample))
      throw std::invalid_argument("sample " + std::to_string(i) + " = " + num(a[i]) + " is outside [-" +
                                  num(kMaxAbsSample) + ", " + num(kMaxAbsSample) + "]");
}

// ---------------------------------------------------------------- workspace

FeatureWorkspace::FeatureWorkspace() = default;
FeatureWorkspace::~FeatureWorkspace() = default;
FeatureWorkspace::FeatureWorkspace(FeatureWorkspace&&) noexcept = default;
FeatureWorkspace& FeatureWorkspace::operator=(FeatureWorkspace&&) noexcept = default;

// ---------------------------------------------------------------- pipeline

/// Extractors by window length: node-based, so references stay valid.
struct FeaturePipeline::Cache {
  std::mutex mu;
  std::map<std::size_t, std::unique_ptr<MfccExtractor>> extractors;
};

FeaturePipeline::FeaturePipeline(double fs, const FeatureOptions& options)
    : fs_(fs), options_(options), cache_(std::make_unique<Cache>()) {
  if (Problem p; !options_.IsValid(&p)) throw OptionError(std::move(p));
  if (!(fs > 0.0) || !std::isfinite(fs)) throw OptionError({"fs", num(fs) + ": must be positive"});
}

FeaturePipeline::~FeaturePipeline() = default;
FeaturePipeline::FeaturePipeline(FeaturePipeline&&) noexcept = default;
FeaturePipeline& FeaturePipeline::operator=(FeaturePipeline&&) noexcept = default;

const MfccExtractor& FeaturePipeline::extractor(std::size_t window) const {
  std::lock_guard lock(cache_->mu);
  auto& extractors = cache_->extractors;
  if (const auto it = extractors.find(window); it != extractors.end()) return *it->second;
  // Another window's extractor lends its plan, bank and transform when the
  // FFT length is the same (for_window decides), so the cache grows by a
  // Hann window per window length, not by a plan and a bank.
  const MfccOptions& o = options_.mfcc;
  const std::size_t n_fft = fft_length(fs_, window, o);
  const auto same_fft = std::find_if(extractors.begin(), extractors.end(),
                                     [&](const auto& kv) { return kv.second->n_fft() == n_fft; });
  auto e = same_fft == extractors.end() ? std::make_unique<MfccExtractor>(fs_, window, o)
                                        : std::make_unique<MfccExtractor>(same_fft->second->for_window(window));
  return *extractors.emplace(window, std::move(e)).first->second;
}

void FeaturePipeline::compute(std::span<const double> channel, const Framing& framing,
                              const random::StreamId& noise, FeatureWorkspace& ws,
                              Eigen::MatrixXd& coefficients) const {
  noisy_record(channel, noise, ws);

  const MfccExtractor& ex = extractor(framing.window);
  MfccWorkspace& mw = ws.mfcc_for(ex);
  const std::size_t floored_before = mw.floored_count();
  const std::span<const double> rec(ws.record_.data(), ws.record_.size());
  if (!ws.keep_log_energies) {
    ex.compute(rec, framing, mw, coefficients);
  } else {
    // Frame by frame, so that each frame's LogX_n can be kept as well.
    if (framing.window != ex.window())
      throw std::invalid_argument("features: framing window differs from the extractor's");
    check_framing(framing, rec.size());
    const auto F = static_cast<Eigen::Index>(framing.count);
    const auto K = static_cast<Eigen::Index>(ex.coefficients());
    const auto M = static_cast<Eigen::Index>(ex.filter_bank().filters());
    coefficients.resize(F, K);
    ws.log_energies_.resize(F, M);
    ws.row_.resize(ex.coefficients());
    for (Eigen::Index j = 0; j < F; ++j) {
      ex.compute(rec.subspan(framing.first_sample(static_cast<std::size_t>(j)), framing.window), mw, ws.row_);
      const auto log = mw.log_energies();
      for (Eigen::Index k = 0; k < K; ++k) coefficients(j, k) = ws.row_[static_cast<std::size_t>(k)];
      for (Eigen::Index n = 0; n < M; ++n) ws.log_energies_(j, n) = log[static_cast<std::size_t>(n)];
    }
  }
  ws.floored_ += mw.floored_count() - floored_before;
  for (Eigen::Index j = 0; j < coefficients.rows(); ++j)
    for (Eigen::Index k = 0; k < coefficients.cols(); ++k)
      if (!std::isfinite(coefficients(j, k)))
        throw std::domain_error("features: coefficient " + std::to_string(k) + " of frame " + std::to_string(j) +
                                " is not finite");
}

void FeaturePipeline::noisy_record(std::span<const double> channel, const random::StreamId& noise,
                                   FeatureWorkspace& ws) const {
  check_samples(channel);
  ws.record_.assign(channel.begin(), channel.end());
  ws.channel_std_ = population_std(ws.record_);
  ws.noise_std_ = options_.noise > 0.0 ? add_measurement_noise(ws.record_, options_.noise, noise) : 0.0;
}

MfccWorkspace& FeatureWorkspace::mfcc_for(const MfccExtractor& ex) {
  if (!mfcc_ || !ex.accepts(*mfcc_)) mfcc_ = std::make_unique<MfccWorkspace>(ex.make_workspace());
  return *mfcc_;
}

void FeaturePipeline::compute_energies(std::span<const double> channel, const Framing& framing,
                                       const random::StreamId& noise, FeatureWorkspace& ws,
                                       Eigen::MatrixXd& energies) const {
  noisy_record(channel, noise, ws);
  const MfccExtractor& ex = extractor(framing.window);
  MfccWorkspace& mw = ws.mfcc_for(ex);
  const std::size_t floored_before = mw.floored_count();
  const std::span<const double> rec(ws.record_.data(), ws.record_.size());
  check_framing(framing, rec.size());
  const auto F = static_cast<Eigen::Index>(framing.count);
  const auto M = static_cast<Eigen::Index>(ex.filter_bank().filters());
  energies.resize(F, M);
  ws.row_.resize(static_cast<std::size_t>(M));
  for (Eigen::Index j = 0; j < F; ++j) {
    ex.energies(rec.subspan(framing.first_sample(static_cast<std::size_t>(j)), framing.window), mw, ws.row_);
    for (Eigen::Index n = 0; n < M; ++n) energies(j, n) = ws.row_[static_cast<std::size_t>(n)];
  }
  ws.floored_ += mw.floored_count() - floored_before;
}

void FeaturePipeline::cepstrum(std::size_t window, const Eigen::MatrixXd& energies, FeatureWorkspace& ws,
                               Eigen::MatrixXd& coefficients) const {
  const MfccExtractor& ex = extractor(window);
  MfccWorkspace& mw = ws.mfcc_for(ex);
  const auto M = static_cast<Eigen::Index>(ex.filter_bank().filters());
  const auto K = static_cast<Eigen::Index>(ex.coefficients());
  if (energies.cols() != M)
    throw std::invalid_argument("features: " + std::to_string(energies.cols()) + " filter energies per frame, the bank has " +
                                std::to_string(M));
  coefficients.resize(energies.rows(), K);
  std::vector<double>& in = ws.row_;
  std::vector<double> out(static_cast<std::size_t>(K));
  in.resize(static_cast<std::size_t>(M));
  for (Eigen::Index j = 0; j < energies.rows(); ++j) {
    for (Eigen::Index n = 0; n < M; ++n) in[static_cast<std::size_t>(n)] = energies(j, n);
    ex.cepstrum(in, mw, out);
    for (Eigen::Index k = 0; k < K; ++k) coefficients(j, k) = out[static_cast<std::size_t>(k)];
  }
  for (Eigen::Index j = 0; j < coefficients.rows(); ++j)
    for (Eigen::Index k = 0; k < coefficients.cols(); ++k)
      if (!std::isfinite(coefficients(j, k)))
        throw std::domain_error("features: coefficient " + std::to_string(k) + " of frame " + std::to_string(j) +
                                " is not finite");
}

Eigen::VectorXd FeaturePipeline::damage_index(const Eigen::MatrixXd& reference, const Eigen::MatrixXd& test) {
  Eigen::VectorXd di = signal::damage_index(reference, test);
  for (Eigen::Index j = 0; j < di.size(); ++j)
    if (std::isnan(di[j])) throw std::domain_error("features: the damage index of frame " + std::to_string(j) + " is NaN");
  return di;
}

}  // namespace driveby::signal
