#pragma once
// Cepstral transforms of the M = N_f - 2 log filter energies.
//
// paper (Eq. 7, default): mfcc_k = sum_{n=2}^{N_f-1} LogX_n cos(pi/(N_f-2) (n - 3/2) k),
//   k = 1 .. N_f - 2, unnormalised. With i = n - 2 = 0..M-1 this is the DCT-II
//   without its k = 0 (mean) term. Every row sums to zero, so a constant
//   added to all LogX_n (a gain on the signal) leaves every coefficient
//   unchanged; row k = M is cos(pi (i + 1/2)) = 0, so mfcc_{N_f-2} is zero up
//   to rounding (kept for the paper's K = N_f - 2 columns).
// ortho: c_k = s_k sum_i LogX_i cos(pi/M (i + 1/2) k), k = 0 .. M-1,
//   s_0 = sqrt(1/M), s_k = sqrt(2/M): scipy/librosa dct(type=2, norm='ortho'),
//   as Kaldi and librosa use. c_0 carries the mean log energy, so it is not
//   gain invariant.
#include <cstddef>
#include <vector>

namespace driveby::signal {

enum class DctType {
  paper,  ///< Eq. 7: k = 1..M, unnormalised
  ortho,  ///< orthonormal DCT-II: k = 0..M-1
};

/// Row-major K x M matrix of the transform: K = M, or M - 1 for the paper's
/// with drop_zero (its last row, k = M, is cos(pi (i + 1/2)) = 0 in exact
/// arithmetic: a coefficient that is rounding residue, ~1e-14, whose
/// variance a standardised score divides by).
class CepstralTransform {
 public:
  CepstralTransform() = default;
  CepstralTransform(std::size_t m, DctType type, bool drop_zero = false);

  std::size_t size() const { return rows_; }  ///< K, the coefficients
  std::size_t inputs() const { return m_; }   ///< M, the log energies
  DctType type() const { return type_; }
  /// Index of the first coefficient: 1 for paper, 0 for ortho.
  int first_index() const { return type_ == DctType::paper ? 1 : 0; }
  double operator()(std::size_t row, std::size_t col) const { return c_[row * m_ + col]; }
  /// out[r] = sum_i C(r, i) in[i], r = 0..K-1 (row r is coefficient k = r + first_index()).
  void apply(const double* in, double* out) const;

 private:
  std::size_t m_ = 0, rows_ = 0;
  DctType type_ = DctType::paper;
  std::vector<double> c_;
};

}  // namespace driveby::signal
