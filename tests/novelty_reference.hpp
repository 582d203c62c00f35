#pragma once
// Independent reference computations for the novelty-score tests (written
// from the definitions, not from stats/novelty.cpp).
#include <Eigen/Core>

#include <algorithm>

namespace driveby::test {

/// Ledoit-Wolf towards mu I by its definition, b2_bar as the explicit sum
/// over the rows of ||y_k y_k^T - S||_F^2 / p (the library uses a shortcut).
inline Eigen::MatrixXd lw_by_definition(const Eigen::MatrixXd& y) {
  const double m = static_cast<double>(y.rows()), p = static_cast<double>(y.cols());
  const Eigen::MatrixXd s = y.transpose() * y / m;
  const double mu = s.trace() / p;
  const Eigen::MatrixXd t = mu * Eigen::MatrixXd::Identity(y.cols(), y.cols());
  const double d2 = (s - t).squaredNorm() / p;
  double b2 = 0.0;
  for (Eigen::Index k = 0; k < y.rows(); ++k) b2 += (y.row(k).transpose() * y.row(k) - s).squaredNorm() / p;
  b2 = std::min(b2 / (m * m), d2);
  const double rho = b2 / d2;
  return rho * t + (1.0 - rho) * s;
}

}  // namespace driveby::test
