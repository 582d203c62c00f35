#include "kernels/signal/mfcc.hpp"

#include "kernels/fft/planner_lock.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace driveby::signal {

namespace {

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("mfcc: " + what); }

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void validate(double fs, std::size_t window, const MfccOptions& o) {
  if (!(fs > 0.0) || !std::isfinite(fs)) fail("sampling frequency fs must be positive (got " + fmt(fs) + ")");
  if (window < 2) fail("window must be at least 2 samples (got " + std::to_string(window) + ")");
  if (window > kMaxFftLength)
    fail("window of " + std::to_string(window) + " samples is longer than the longest FFT, " +
         std::to_string(kMaxFftLength) + " points");
  if (o.n_points < 3)
    fail("the filter bank needs N_f >= 3 points (got " + std::to_string(o.n_points) + ")");
  if (o.n_points > kMaxFilterPoints)
    fail("the filter bank takes at most N_f = " + std::to_string(kMaxFilterPoints) + " points (got " +
         std::to_string(o.n_points) + ")");
  if (!(o.f_max > 0.0) || !std::isfinite(o.f_max)) fail("f_max must be positive (got " + fmt(o.f_max) + ")");
  if (o.f_max > 0.5 * fs)
    fail("f_max = " + fmt(o.f_max) + " Hz is above the Nyquist frequency fs/2 = " + fmt(0.5 * fs) + " Hz");
  if (!(o.f_min >= 0.0) || !(o.f_min < o.f_max))
    fail("need 0 <= f_min < f_max (got f_min = " + fmt(o.f_min) + ")");
  if (o.n_fft != 0 && o.n_fft < window)
    fail("n_fft = " + std::to_string(o.n_fft) + " is shorter than the window (" + std::to_string(window) +
         " samples)");
  if (o.n_fft > kMaxFftLength)
    fail("n_fft = " + std::to_string(o.n_fft) + " is above the longest FFT, " + std::to_string(kMaxFftLength) +
         " points");
  if (!(o.energy_floor > 0.0) || !std::isfinite(o.energy_floor)) fail("energy_floor must be positive");
}

}  // namespace

std::size_t default_n_fft(double fs, std::size_t window, const MfccOptions& o) {
  validate(fs, window, o);
  std::size_t n = 2048;
  while (n < window) n *= 2;
  for (; n <= kMaxFftLength; n *= 2)
    if (every_filter_has_bin(o.n_points, o.f_min, o.f_max, o.mel, fs, n)) return n;
  fail("no FFT length up to 2^22 = " + std::to_string(kMaxFftLength) +
       " puts an FFT bin in every filter; lower N_f or raise f_max");
}

std::size_t fft_length(double fs, std::size_t window, const MfccOptions& o) {
  return o.n_fft != 0 ? o.n_fft : default_n_fft(fs, window, o);
}

// ---------------------------------------------------------------- workspace

MfccWorkspace::MfccWorkspace(std::size_t n_fft, std::size_t bins_used, std::size_t n_filters)
    : n_fft_(n_fft), power_(bins_used), log_(n_filters), coef_(n_filters) {
  in_ = fftw_alloc_real(n_fft);
  out_ = fftw_alloc_complex(n_fft / 2 + 1);
  if (!in_ || !out_) {
    fftw_free(in_);
    fftw_free(out_);
    throw std::bad_alloc();
  }
  std::fill(in_, in_ + n_fft, 0.0);
}

MfccWorkspace::MfccWorkspace(MfccWorkspace&& o) noexcept
    : n_fft_(o.n_fft_), in_(std::exchange(o.in_, nullptr)), out_(std::exchange(o.out_, nullptr)),
      power_(std::move(o.power_)), log_(std::move(o.log_)), coef_(std::move(o.coef_)), floored_(o.floored_) {}

MfccWorkspace& MfccWorkspace::operator=(MfccWorkspace&& o) noexcept {
  if (this != &o) {
    fftw_free(in_);
    fftw_free(out_);
    n_fft_ = o.n_fft_;
    in_ = std::exchange(o.in_, nullptr);
    out_ = std::exchange(o.out_, nullptr);
    power_ = std::move(o.power_);
    log_ = std::move(o.log_);
    coef_ = std::move(o.coef_);
    floored_ = o.floored_;
  }
  return *this;
}

MfccWorkspace::~MfccWorkspace() {
  fftw_free(in_);
  fftw_free(out_);
}

// ---------------------------------------------------------------- extractor

MfccExtractor::Spectrum::~Spectrum() {
  if (plan) {
    std::lock_guard lock(fft::planner_mutex());
    fftw_destroy_plan(static_cast<fftw_plan>(plan));
  }
}

MfccExtractor::MfccExtractor(double fs, std::size_t window, const MfccOptions& o)
    : fs_(fs), window_(window), n_fft_(0), options_(o) {
  validate(fs, window, o);
  n_fft_ = fft_length(fs, window, o);
  auto spectrum = std::make_shared<Spectrum>();
  spectrum->bank = FilterBank(o.n_points, o.f_min, o.f_max, o.mel, fs, n_fft_);
  spectrum->dct = CepstralTransform(o.n_points - 2, o.dct, o.drop_zero);

  // Plan on scratch arrays with FFTW's own alignment; every workspace uses
  // fftw_alloc too, so fftw_execute_dft_r2c's alignment condition holds.
  double* in = fftw_alloc_real(n_fft_);
  fftw_complex* out = fftw_alloc_complex(n_fft_ / 2 + 1);
  {
    std::lock_guard lock(fft::planner_mutex());
    spectrum->plan = fftw_plan_dft_r2c_1d(static_cast<int>(n_fft_), in, out, FFTW_ESTIMATE);
  }
  fftw_free(in);
  fftw_free(out);
  if (!spectrum->plan)
    throw std::runtime_error("mfcc: FFTW could not make a plan of length " + std::to_string(n_fft_));
  spectrum_ = std::move(spectrum);
  make_hann_and_warnings();
}

MfccExtractor::MfccExtractor(const MfccExtractor& same, std::size_t window)
    : fs_(same.fs_), window_(window), n_fft_(same.n_fft_), options_(same.options_), spectrum_(same.spectrum_) {
  make_hann_and_warnings();
}

MfccExtractor MfccExtractor::for_window(std::size_t window) const {
  validate(fs_, window, options_);
  if (fft_length(fs_, window, options_) != n_fft_) return MfccExtractor(fs_, window, options_);
  return MfccExtractor(*this, window);
}

void MfccExtractor::make_hann_and_warnings() {
  const MfccOptions& o = options_;
  hann_.resize(window_);
  const double denom = static_cast<double>(o.hann == HannKind::symmetric ? window_ - 1 : window_);
  for (std::size_t i = 0; i < window_; ++i)
    hann_[i] = 0.5 * (1.0 - std::cos(2.0 * std::numbers::pi * static_cast<double>(i) / denom));

  const FilterBank& bank = spectrum_->bank;
  const auto empty = bank.empty_filters();
  if (!empty.empty()) {
    std::ostringstream w;
    w << "n_fft = " << n_fft_ << " (bin spacing " << fs_ / static_cast<double>(n_fft_) << " Hz) leaves "
      << empty.size() << " of " << bank.filters() << " filters without an FFT bin of positive weight (n =";
    for (std::size_t k = 0; k < empty.size() && k < 8; ++k) w << ' ' << empty[k] + 2;
    if (empty.size() > 8) w << " ...";
    w << "); their energies are floored at " << o.energy_floor << " (log " << std::log(o.energy_floor)
      << "). The default n_fft for this bank would be " << default_n_fft(fs_, window_, o) << ".";
    warnings_.push_back(w.str());
  }
}

MfccExtractor::~MfccExtractor() = default;
MfccExtractor::MfccExtractor(const MfccExtractor&) = default;
MfccExtractor& MfccExtractor::operator=(const MfccExtractor&) = default;
MfccExtractor::MfccExtractor(MfccExtractor&&) noexcept = default;
MfccExtractor& MfccExtractor::operator=(MfccExtractor&&) noexcept = default;

MfccWorkspace MfccExtractor::make_workspace() const {
  return MfccWorkspace(n_fft_, spectrum_->bank.bins_used(), spectrum_->bank.filters());
}

bool MfccExtractor::accepts(const MfccWorkspace& ws) const {
  const FilterBank& bank = spectrum_->bank;
  return ws.n_fft_ == n_fft_ && ws.log_.size() == bank.filters() && ws.power_.size() == bank.bins_used();
}

void MfccExtractor::energies(std::span<const double> frame, MfccWorkspace& ws, std::span<double> out) const {
  const FilterBank& bank = spectrum_->bank;
  if (frame.size() != window_)
    fail("frame has " + std::to_string(frame.size()) + " samples, the extractor was built for " +
         std::to_string(window_));
  if (out.size() != bank.filters())
    fail("output has room for " + std::to_string(out.size()) + " values, need " +
         std::to_string(bank.filters()));
  if (!accepts(ws)) fail("workspace was made by an extractor with another configuration");

  double mean = 0.0;
  if (options_.subtract_mean) {
    for (double v : frame) mean += v;
    mean /= static_cast<double>(window_);
  }
  double* in = ws.in_;
  for (std::size_t i = 0; i < window_; ++i) in[i] = (frame[i] - mean) * hann_[i];
  std::fill(in + window_, in + n_fft_, 0.0);

  auto* X = static_cast<fftw_complex*>(ws.out_);
  fftw_execute_dft_r2c(static_cast<fftw_plan>(spectrum_->plan), in, X);

  const std::size_t nb = bank.bins_used();
  double* P = ws.power_.data();
  for (std::size_t k = 0; k < nb; ++k) P[k] = X[k][0] * X[k][0] + X[k][1] * X[k][1];

  double* L = out.data();
  bank.apply(P, L);
  const double floor = options_.energy_floor;
  for (std::size_t n = 0; n < bank.filters(); ++n) {
    // `!(e >= floor)` also catches a NaN from a non-finite input sample.
    if (!(L[n] >= floor)) {
      if (!std::isnan(L[n])) {
        L[n] = floor;
        ++ws.floored_;
      }
    }
  }
}

void MfccExtractor::cepstrum(std::span<const double> energies, MfccWorkspace& ws, std::span<double> out) const {
  const FilterBank& bank = spectrum_->bank;
  if (energies.size() != bank.filters() || out.size() != coefficients() || ws.log_.size() != bank.filters())
    fail("cepstrum: " + std::to_string(energies.size()) + " energies, room for " + std::to_string(out.size()) +
         " coefficients; the bank has " + std::to_string(bank.filters()) + " filters");
  double* L = ws.log_.data();
  for (std::size_t n = 0; n < bank.filters(); ++n) L[n] = std::log(energies[n]);
  spectrum_->dct.apply(L, out.data());
}

void MfccExtractor::compute(std::span<const double> frame, MfccWorkspace& ws, std::span<double> out) const {
  if (out.size() != coefficients())
    fail("output has room for " + std::to_string(out.size()) + " coefficients, need " +
         std::to_string(coefficients()));
  const std::span<double> energy(ws.log_.data(), ws.log_.size());
  energies(frame, ws, energy);
  cepstrum(energy, ws, out);
}

void MfccExtractor::compute(std::span<const double> record, const Framing& framing, MfccWorkspace& ws,
                            Eigen::MatrixXd& out) const {
  if (framing.window != window_)
    fail("framing window is " + std::to_string(framing.window) + " samples, the extractor was built for " +
         std::to_string(window_));
  check_framing(framing, record.size());
  const auto F = static_cast<Eigen::Index>(framing.count);
  const auto K = static_cast<Eigen::Index>(coefficients());
  if (out.rows() != F || out.cols() != K) out.resize(F, K);
  std::span<double> row(ws.coef_.data(), coefficients());  // coef_ holds one per filter, K <= that
  for (std::size_t j = 0; j < framing.count; ++j) {
    compute(record.subspan(framing.first_sample(j), window_), ws, row);
    for (Eigen::Index k = 0; k < K; ++k) out(static_cast<Eigen::Index>(j), k) = row[static_cast<std::size_t>(k)];
  }
}

std::vector<std::string> coefficient_names(const MfccExtractor& e) {
  std::vector<std::string> names;
  for (std::size_t r = 0; r < e.coefficients(); ++r)
    names.push_back("k" + std::to_string(static_cast<int>(r) + e.first_coefficient_index()));
  return names;
}

MfccFeatures extract_mfcc(std::span<const double> record, double fs, const Framing& framing,
                          const MfccOptions& options) {
  const MfccExtractor ex(fs, framing.window, options);
  auto ws = ex.make_workspace();
  MfccFeatures f;
  ex.compute(record, framing, ws, f.coefficients);
  f.first_coefficient_index = ex.first_coefficient_index();
  f.n_fft = ex.n_fft();
  f.warnings = ex.warnings();
  f.floored_energies = ws.floored_count();
  return f;
}

}  // namespace driveby::signal
