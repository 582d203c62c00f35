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
  message_.clear();
  return true;
}

SkylineView SkylineCholesky::view() const {
  return {n_, first_.data(), start_.data(), unit_.data(), last_.data(), ustart_.data(), upper_.data(), inv_d_.data()};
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
