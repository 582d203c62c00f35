#pragma once
// Skyline (variable-band, "envelope") Cholesky factorisation A = L L^T of a
// symmetric positive definite matrix, kept as A = L' D L'^T (L' unit lower,
// D = diag(L)^2) for the sweeps (kernels/linalg/skyline_sweep.hpp), which
// solve many right-hand sides stored lane-contiguous (entry (i, lane) at
// x[i * lanes + lane]) vectorised over the lanes.
//
// Row i of L is stored from its first non-zero column f_i to the diagonal;
// Cholesky creates no fill outside that envelope. The track-bridge matrix,
// numbered along x, has envelopes of ~5 off the bridge and ~13 on it, so a
// solve costs 4 sum_i (i - f_i) flops per lane instead of 4 n b_max.
#include "kernels/linalg/skyline_view.hpp"

#include <Eigen/SparseCore>

#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace driveby::linalg {

class SkylineCholesky {
 public:
  /// Factorises the symmetric matrix A (its lower triangle is read). Returns
  /// false, with a message, if A is not positive definite.
  bool factorize(const Eigen::SparseMatrix<double>& A);

  int size() const { return n_; }
  /// Largest row envelope (i - f_i) and the total stored below the diagonal.
  int max_envelope() const { return max_env_; }
  std::size_t stored_off_diagonal() const { return unit_.size() - static_cast<std::size_t>(n_); }
  const std::string& message() const { return message_; }

  /// The L' D L'^T arrays, for the sweeps.
  SkylineView view() const;

  /// x <- A^{-1} x for `lanes` right-hand sides (any lane count), with this
  /// build's portable code (no fused multiply-add).
  void solve_in_place(double* x, std::size_t lanes) const;

  /// One right-hand side.
  void solve_in_place(std::span<double> x) const { solve_in_place(x.data(), 1); }

 private:
  int n_ = 0, max_env_ = 0;
  std::vector<int> first_;           // f_i
  std::vector<std::size_t> start_;   // offset of row i (column f_i) in unit_
  std::vector<double> unit_;         // L' = L diag(L)^{-1}: unit diagonal, stored as 1
  std::vector<int> last_;            // last row of column i's envelope
  std::vector<std::size_t> ustart_;  // offset of column i (row i + 1) in upper_
  std::vector<double> upper_;        // L'^T by rows (column i of L' from row i + 1 to last_[i])
  std::vector<double> inv_d_;        // 1 / D_ii = 1 / L_ii^2
  struct Windowed {                  // WindowedRows' arrays
    std::vector<int> far_start, far_col;
    std::vector<double> far_value, near;
    WindowedRows view() const { return {far_start.data(), far_col.data(), far_value.data(), near.data()}; }
  };
  Windowed forward_, backward_;
  std::string message_;
};

}  // namespace driveby::linalg
