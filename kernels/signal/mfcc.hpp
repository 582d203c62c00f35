#pragma once
// MFCC feature extraction (paper Sec. 2.3, Eqs. 4-8; docs/signal-processing.md).
//
// Per frame of `window` samples:
//   1. (optional) subtract the frame mean;
//   2. multiply by a Hann window (symmetric by default, MATLAB hann(N));
//   3. zero-pad to n_fft and take the real FFT (FFTW r2c, FFTW_ESTIMATE);
//   4. one-sided power P_k = |X_k|^2, k = 0 .. n_fft/2 (no 1/N, no doubling);
//   5. filter bank (filterbank.hpp): E_n = sum_k TF_n(k fs/n_fft) P_k;
//   6. natural log: LogX_n = ln(max(E_n, energy_floor));
//   7. cepstral transform (dct.hpp): Eq. 7 (default) or orthonormal DCT-II.
//
// Build one MfccExtractor per configuration (it owns the FFTW plan, Hann
// window, filter bank and DCT matrix) and one MfccWorkspace per thread;
// compute() is const, allocates nothing and is safe to call concurrently
// with distinct workspaces.
#include "kernels/signal/dct.hpp"
#include "kernels/signal/filterbank.hpp"
#include "kernels/signal/framing.hpp"

#include <Eigen/Core>

#include <cstddef>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace driveby::signal {

/// Most points N_f of the mel bank (N_f - 2 filters and coefficients).
inline constexpr std::size_t kMaxFilterPoints = 1024;
/// Longest FFT, and so the longest frame: 2^22 = 4,194,304 points, 64 MiB of
/// FFTW buffers per workspace. The automatic n_fft searches up to it.
inline constexpr std::size_t kMaxFftLength = std::size_t{1} << 22;

enum class HannKind {
  symmetric,  ///< w_i = 0.5 (1 - cos(2 pi i / (N-1))), zero at both ends (MATLAB hann(N))
  periodic,   ///< w_i = 0.5 (1 - cos(2 pi i / N)) (librosa/scipy 'hann', fftbins=True)
};

struct MfccOptions {
  std::size_t n_points = 50;             ///< N_f, points of the bank (N_f - 2 filters), 3 .. kMaxFilterPoints
  double f_min = 0.0;                    ///< Hz, lowest point f_1
  double f_max = 60.0;                   ///< Hz, highest point f_{N_f}; <= fs/2
  MelScale mel = MelScale::adapted;      ///< Eq. 5 (default) or Eq. 4
  DctType dct = DctType::paper;          ///< Eq. 7 (default) or orthonormal DCT-II
  /// Paper DCT only: leave out k = N_f - 2, zero in exact arithmetic (K = N_f - 3).
  bool drop_zero = false;
  HannKind hann = HannKind::symmetric;
  bool subtract_mean = false;            ///< remove each frame's mean before windowing
  /// FFT length; 0 = automatic: the smallest power of two >= max(2048,
  /// window) for which every filter holds an FFT bin of positive weight.
  /// A user value must be >= window; if filters stay empty a warning is
  /// recorded and their energies are floored.
  std::size_t n_fft = 0;
  /// Energies below this are replaced by it before the log (never -inf).
  /// Default: the smallest normal double (ln = -708.4), below any real energy.
  double energy_floor = std::numeric_limits<double>::min();
};

/// K, the coefficients per frame these options give (N_f - 2, or N_f - 3
/// for the paper's DCT with drop_zero).
inline std::size_t coefficient_count(const MfccOptions& o) {
  return o.n_points - 2 - (o.drop_zero && o.dct == DctType::paper ? 1 : 0);
}

/// The automatic n_fft for this configuration (throws std::invalid_argument
/// if no power of two up to kMaxFftLength works).
std::size_t default_n_fft(double fs, std::size_t window, const MfccOptions& options);
/// The FFT length of an extractor for this window: options.n_fft when set,
/// else default_n_fft.
std::size_t fft_length(double fs, std::size_t window, const MfccOptions& options);

class MfccExtractor;

/// Per-thread scratch memory (FFTW-aligned buffers). Create it with
/// MfccExtractor::make_workspace(); use one per thread.
class MfccWorkspace {
 public:
  MfccWorkspace(MfccWorkspace&&) noexcept;
  MfccWorkspace& operator=(MfccWorkspace&&) noexcept;
  MfccWorkspace(const MfccWorkspace&) = delete;
  MfccWorkspace& operator=(const MfccWorkspace&) = delete;
  ~MfccWorkspace();

  /// LogX_n (n = 2..N_f-1, index n - 2) of the last frame computed.
  std::span<const double> log_energies() const { return {log_.data(), log_.size()}; }
  /// One-sided power spectrum of the last frame, bins 0 .. bins_used()-1
  /// (higher bins are not computed).
  std::span<const double> power() const { return {power_.data(), power_.size()}; }
  /// Filter energies floored since creation (an empty filter or a silent frame).
  std::size_t floored_count() const { return floored_; }

 private:
  friend class MfccExtractor;
  MfccWorkspace(std::size_t n_fft, std::size_t n_bins_used, std::size_t n_filters);
  std::size_t n_fft_ = 0;
  double* in_ = nullptr;
  void* out_ = nullptr;  // fftw_complex[n_fft/2 + 1]
  std::vector<double> power_;
  std::vector<double> log_;
  std::vector<double> coef_;
  std::size_t floored_ = 0;
};

class MfccExtractor {
 public:
  /// Throws std::invalid_argument for fs <= 0, window < 2 or beyond
  /// kMaxFftLength, N_f outside 3 .. kMaxFilterPoints, f_max > fs/2,
  /// f_min >= f_max, n_fft < window or beyond kMaxFftLength, or a
  /// non-positive floor.
  MfccExtractor(double fs, std::size_t window, const MfccOptions& options = {});
  ~MfccExtractor();
  MfccExtractor(const MfccExtractor&);
  MfccExtractor& operator=(const MfccExtractor&);
  MfccExtractor(MfccExtractor&&) noexcept;
  MfccExtractor& operator=(MfccExtractor&&) noexcept;

  /// The extractor for frames of `window` samples with this one's fs and
  /// options (the same checks as the constructor). When its FFT length is
  /// this one's it shares the FFT plan, the filter bank and the transform
  /// (immutable), so one extractor per window length costs its Hann window
  /// only: the speed jitter of a study gives a few hundred window lengths.
  /// Its coefficients equal a freshly built extractor's bit for bit.
  MfccExtractor for_window(std::size_t window) const;

  MfccWorkspace make_workspace() const;
  /// Whether `ws` has this extractor's FFT length and sizes (any extractor
  /// of the same n_fft and options made it).
  bool accepts(const MfccWorkspace& ws) const;

  /// Coefficients of one frame (frame.size() == window(), out.size() ==
  /// coefficients()). Thread-safe with distinct workspaces; no allocation.
  void compute(std::span<const double> frame, MfccWorkspace& ws, std::span<double> out) const;
  /// The mel filter energies X_n of one frame (floored at energy_floor,
  /// before the log): compute() is energies() then cepstrum(). out.size() ==
  /// coefficients(). Averaging energies over crossings happens between the two.
  void energies(std::span<const double> frame, MfccWorkspace& ws, std::span<double> out) const;
  /// log and Eq. 7 of filter energies (from energies(), or a mean of them).
  void cepstrum(std::span<const double> energies, MfccWorkspace& ws, std::span<double> out) const;
  /// All frames of `record`: out is F x K (resized if needed). Throws
  /// std::invalid_argument if the framing's window differs from window() or
  /// a frame runs outside the record.
  void compute(std::span<const double> record, const Framing& framing, MfccWorkspace& ws,
               Eigen::MatrixXd& out) const;

  double fs() const { return fs_; }
  std::size_t window() const { return window_; }
  std::size_t n_fft() const { return n_fft_; }
  std::size_t coefficients() const { return spectrum_->dct.size(); }  ///< K = N_f - 2 (N_f - 3 with drop_zero)
  int first_coefficient_index() const { return spectrum_->dct.first_index(); }  ///< 1 (paper) or 0 (ortho)
  const MfccOptions& options() const { return options_; }
  const FilterBank& filter_bank() const { return spectrum_->bank; }
  const CepstralTransform& transform() const { return spectrum_->dct; }
  const std::vector<double>& hann() const { return hann_; }
  /// Configuration warnings (at most one: the n_fft one), made once at
  /// construction; the kernel never prints.
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  double fs_;
  std::size_t window_;
  std::size_t n_fft_;
  MfccOptions options_;
  std::vector<double> hann_;
  /// What depends on n_fft and the options but not on the window.
  struct Spectrum {
    FilterBank bank;
    CepstralTransform dct;
    void* plan = nullptr;  // fftw_plan, destroyed under the planner lock
    Spectrum() = default;
    Spectrum(const Spectrum&) = delete;
    Spectrum& operator=(const Spectrum&) = delete;
    ~Spectrum();
  };
  std::shared_ptr<const Spectrum> spectrum_;
  std::vector<std::string> warnings_;

  MfccExtractor(const MfccExtractor& same_spectrum, std::size_t window);
  void make_hann_and_warnings();
};

/// Coefficient column names: "k1".."kK" (paper) or "k0".."k{K-1}" (ortho).
std::vector<std::string> coefficient_names(const MfccExtractor& extractor);

struct MfccFeatures {
  Eigen::MatrixXd coefficients;        ///< F x K, row j = frame j
  int first_coefficient_index = 1;     ///< k of column 0
  std::size_t n_fft = 0;
  std::vector<std::string> warnings;   ///< from the extractor
  std::size_t floored_energies = 0;    ///< filter energies floored over the record
};

/// One-call convenience: builds an extractor for (fs, framing.window,
/// options), computes every frame. For many records with one configuration
/// build an MfccExtractor once instead (the plan costs more than a frame).
MfccFeatures extract_mfcc(std::span<const double> record, double fs, const Framing& framing,
                          const MfccOptions& options = {});

}  // namespace driveby::signal
