#include "kernels/linalg/skyline_cholesky.hpp"

#include "kernels/linalg/skyline_sweep.hpp"

#include <xsimd/xsimd.hpp>

#include <algorithm>
#include <cmath>

namespace driveby::linalg {

bool SkylineCholesky::factorize(const Eigen::SparseMatrix<double>& A) {
  n_ = static_cast<int>(A.rows());
  first_.resize(n_);
  for (int i = 0; i < n_; ++i) first_[i] = i;
  for (int k = 0; k < A.outerSize(); ++k)
    for (Eigen::SparseMatrix<double>::InnerIterator it(A, k); it; ++it) {
      const int i = static_cast<int>(it.row()), j = static_cast<int>(it.col());
      if (j < i && it.value() != 0.0) first_[i] = std::min(first_[i], j);
    }
  start_.assign(n_ + 1, 0);
  max_env_ = 0;
  for (int i = 0; i < n_; ++i) {
    start_[i + 1] = start_[i] + static_cast<std::size_t>(i - first_[i] + 1);
    max_env_ = std::max(max_env_, i - first_[i]);
  }
  std::vector<double> chol(start_[n_], 0.0), inv_l(n_, 0.0);
  auto at = [&](int i, int j) -> double& { return chol[start_[i] + static_cast<std::size_t>(j - first_[i])]; };
  for (int k = 0; k < A.outerSize(); ++k)
    for (Eigen::SparseMatrix<double>::InnerIterator it(A, k); it; ++it) {
      const int i = static_cast<int>(it.row()), j = static_cast<int>(it.col());
      if (j <= i) at(i, j) = it.value();
    }
  for (int i = 0; i < n_; ++i) {
    for (int j = first_[i]; j <= i; ++j) {
      double s = at(i, j);
      for (int k = std::max(first_[i], first_[j]); k < j; ++k) s -= at(i, k) * at(j, k);
      if (j < i) {
        at(i, j) = s * inv_l[j];
      } else if (s > 0.0) {
        at(i, i) = std::sqrt(s);
        inv_l[i] = 1.0 / at(i, i);
      } else {
        message_ = "matrix not positive definite at row " + std::to_string(i);
        return false;
      }
    }
  }
  // L' = L diag(L)^{-1}, D = diag(L)^2.
  unit_.resize(chol.size());
  inv_d_.resize(n_);
  for (int i = 0; i < n_; ++i) {
    for (int j = first_[i]; j < i; ++j) unit_[start_[i] + (j - first_[i])] = at(i, j) * inv_l[j];
    unit_[start_[i + 1] - 1] = 1.0;
    inv_d_[i] = inv_l[i] * inv_l[i];
  }
  // L'^T by rows: column i of L' over the rows whose envelope reaches i.
  last_.assign(n_, 0);
  for (int i = 0; i < n_; ++i) last_[i] = i;
  for (int k = 0; k < n_; ++k)
    for (int j = first_[k]; j < k; ++j) last_[j] = std::max(last_[j], k);
  ustart_.assign(n_ + 1, 0);
  for (int i = 0; i < n_; ++i) ustart_[i + 1] = ustart_[i] + static_cast<std::size_t>(last_[i] - i);
  upper_.assign(ustart_[n_], 0.0);
  for (int k = 0; k < n_; ++k)
    for (int j = first_[k]; j < k; ++j) upper_[ustart_[j] + (k - j - 1)] = unit_[start_[k] + (j - first_[k])];
  // The rows for the register window (WindowedRows), in the order of
  // summation of the sweeps before it, so that the window changes no bit:
  // oldest first (skyline_sweep.hpp): forward row i: far columns ascending,
  // then the near ones i-K .. i-1; backward row i (swept from n-1 down): far
  // columns descending, then the near ones i+K .. i+1.
  constexpr int K = kSweepWindow;
  auto reset = [&](Windowed& w) {
    w = Windowed{};
    w.far_start.assign(1, 0);
    w.near.assign(static_cast<std::size_t>(n_) * K, 0.0);
  };
  reset(forward_);
  for (int i = 0; i < n_; ++i) {
    for (int j = first_[i]; j < i; ++j) {
      const double l = unit_[start_[i] + (j - first_[i])];
      if (j < i - K) {
        forward_.far_col.push_back(j);
        forward_.far_value.push_back(l);
      } else {
        forward_.near[static_cast<std::size_t>(i) * K + (j - (i - K))] = l;  // slot k: column i-K+k
      }
    }
    forward_.far_start.push_back(static_cast<int>(forward_.far_col.size()));
  }
  reset(backward_);
  for (int r = 0; r < n_; ++r) {
    const int i = n_ - 1 - r;
    for (int k = last_[i]; k > i; --k) {
      const double l = upper_[ustart_[i] + (k - i - 1)];
      if (k > i + K) {
        backward_.far_col.push_back(k);
        backward_.far_value.push_back(l);
      } else {
        backward_.near[static_cast<std::size_t>(r) * K + (k - i - 1)] = l;  // slot k: column i+1+k
      }
    }
    backward_.far_start.push_back(static_cast<int>(backward_.far_col.size()));
  }
  message_.clear();
  return true;
}

SkylineView SkylineCholesky::view() const {
  return {n_,           first_.data(),  start_.data(), unit_.data(),      last_.data(),
          ustart_.data(), upper_.data(), inv_d_.data(), forward_.view(), backward_.view()};
}

void SkylineCholesky::solve_in_place(double* x, std::size_t lanes) const {
  const SkylineView v = view();
#if XSIMD_WITH_SSE2
  using Pack = xsimd::batch<double, xsimd::sse2>;
  if (lanes % Pack::size == 0) return ldlt_solve<Pack, false>(v, x, lanes);
#endif
  ldlt_solve<double, false>(v, x, lanes);
}


}  // namespace driveby::linalg
