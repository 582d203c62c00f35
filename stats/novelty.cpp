#include "stats/novelty.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace driveby::stats::novelty {

namespace {

std::string dims(const Eigen::MatrixXd& m) { return std::to_string(m.rows()) + " x " + std::to_string(m.cols()); }

void check_training(const Eigen::MatrixXd& x, std::size_t min_rows, const char* what) {
  if (x.cols() < 1) throw std::invalid_argument(std::string(what) + ": the training vectors have no features");
  if (static_cast<std::size_t>(x.rows()) < min_rows)
    throw std::invalid_argument(std::string(what) + ": " + std::to_string(x.rows()) +
                                " training vectors; at least " + std::to_string(min_rows) + " are needed");
  if (!x.allFinite()) throw std::invalid_argument(std::string(what) + ": a training vector is not finite");
}

void check_vector(Eigen::Index p, const Eigen::Ref<const Eigen::VectorXd>& x, const char* what) {
  if (x.size() != p)
    throw std::invalid_argument(std::string(what) + ": a vector of " + std::to_string(x.size()) +
                                " features, the model has " + std::to_string(p));
}

}  // namespace

LedoitWolf ledoit_wolf(const Eigen::MatrixXd& y) {
  const double m = static_cast<double>(y.rows());
  const Eigen::Index p = y.cols();
  if (y.rows() < 1 || p < 1) throw std::invalid_argument("Ledoit-Wolf: no vectors (" + dims(y) + ")");
  LedoitWolf lw;
  const Eigen::MatrixXd s = (y.transpose() * y) / m;
  lw.target = s.trace() / static_cast<double>(p);
  const Eigen::MatrixXd target = lw.target * Eigen::MatrixXd::Identity(p, p);
  const double d2 = (s - target).squaredNorm() / static_cast<double>(p);
  // sum_k ||y_k y_k^T - S||^2 = sum_k |y_k|^4 - m ||S||^2 (the cross terms sum
  // to m ||S||^2), which costs m p instead of m p^2.
  double b2 = 0.0;
  for (Eigen::Index k = 0; k < y.rows(); ++k) b2 += std::pow(y.row(k).squaredNorm(), 2);
  b2 = std::max(0.0, b2 - m * s.squaredNorm()) / (m * m * static_cast<double>(p));
  b2 = std::min(b2, d2);
  lw.shrinkage = d2 > 0.0 ? b2 / d2 : 0.0;
  lw.covariance = lw.shrinkage * target + (1.0 - lw.shrinkage) * s;
  return lw;
}

bool MahalanobisOptions::IsValid(std::string* error) const {
  if (min_relative_eigenvalue > 0.0 && min_relative_eigenvalue < 1.0) return true;
  if (error) *error = "min_relative_eigenvalue " + std::to_string(min_relative_eigenvalue) + ": must lie in (0, 1)";
  return false;
}

MahalanobisModel learn_mahalanobis(const Eigen::MatrixXd& x, const MahalanobisOptions& o) {
  if (std::string why; !o.IsValid(&why)) throw std::invalid_argument("mahalanobis: " + why);
  check_training(x, kMinMahalanobisVectors, "mahalanobis");
  MahalanobisModel model;
  model.mean = x.colwise().mean().transpose();
  const LedoitWolf lw = ledoit_wolf(x.rowwise() - model.mean.transpose());
  model.shrinkage = lw.shrinkage;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(lw.covariance);
  if (eig.info() != Eigen::Success) throw std::invalid_argument("mahalanobis: the covariance eigensolver failed");
  const Eigen::VectorXd& lambda = eig.eigenvalues();  // ascending
  const double top = lambda[lambda.size() - 1];
  if (!(top > 0.0))
    throw std::invalid_argument("mahalanobis: the " + std::to_string(x.rows()) +
                                " training vectors are all equal: no covariance to learn");
  if (!(lambda[0] > o.min_relative_eigenvalue * top))
    throw std::invalid_argument("mahalanobis: the shrunk covariance is singular (smallest eigenvalue " +
                                std::to_string(lambda[0]) + ", largest " + std::to_string(top) + ")");
  model.whitening = lambda.cwiseSqrt().cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
  return model;
}

double score(const MahalanobisModel& model, const Eigen::Ref<const Eigen::VectorXd>& x) {
  check_vector(model.mean.size(), x, "mahalanobis");
  return (model.whitening * (x - model.mean)).squaredNorm();
}

bool PcaOptions::IsValid(std::string* error) const {
  if (variance_fraction > 0.0 && variance_fraction <= 1.0) return true;
  if (error) *error = "variance_fraction " + std::to_string(variance_fraction) + ": must lie in (0, 1]";
  return false;
}

PcaModel learn_pca(const Eigen::MatrixXd& x, const PcaOptions& o) {
  if (std::string why; !o.IsValid(&why)) throw std::invalid_argument("pca: " + why);
  check_training(x, kMinPcaVectors, "pca");
  PcaModel model;
  model.mean = x.colwise().mean().transpose();
  const Eigen::MatrixXd y = x.rowwise() - model.mean.transpose();
  const Eigen::MatrixXd s = (y.transpose() * y) / static_cast<double>(x.rows() - 1);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(s);
  if (eig.info() != Eigen::Success) throw std::invalid_argument("pca: the covariance eigensolver failed");
  const Eigen::Index p = s.rows();
  const Eigen::VectorXd& lambda = eig.eigenvalues();  // ascending
  const double top = std::max(0.0, lambda[p - 1]);
  const double zero = 1e-12 * top;
  double total = 0.0;
  for (Eigen::Index i = p - 1; i >= 0; --i) total += lambda[i] > zero ? lambda[i] : 0.0;
  Eigen::Index q = 0;
  double cumulative = 0.0;
  if (total > 0.0)
    for (Eigen::Index i = p - 1; i >= 0 && lambda[i] > zero && cumulative < o.variance_fraction * total; --i) {
      cumulative += lambda[i];
      ++q;
    }
  model.explained = total > 0.0 ? cumulative / total : 1.0;
  model.components = eig.eigenvectors().rightCols(q).rowwise().reverse();
  return model;
}

double score(const PcaModel& model, const Eigen::Ref<const Eigen::VectorXd>& x) {
  check_vector(model.mean.size(), x, "pca");
  const Eigen::VectorXd y = x - model.mean;
  return (y - model.components * (model.components.transpose() * y)).squaredNorm();
}

bool RegressionOptions::IsValid(std::string* error) const {
  if (!residual.IsValid(error)) return false;
  if (constant_covariate >= 0.0 && constant_covariate < 1.0) return true;
  if (error) *error = "constant_covariate " + std::to_string(constant_covariate) + ": must lie in [0, 1)";
  return false;
}

namespace {

/// The design row of one vector: 1, then the standardised covariates (0 for one left out).
Eigen::VectorXd design(const RegressionModel& m, const Eigen::Ref<const Eigen::VectorXd>& z) {
  Eigen::VectorXd d(1 + z.size());
  d[0] = 1.0;
  for (Eigen::Index i = 0; i < z.size(); ++i)
    d[1 + i] = m.covariate_scale[i] > 0.0 ? (z[i] - m.covariate_mean[i]) / m.covariate_scale[i] : 0.0;
  return d;
}

}  // namespace

RegressionModel learn_regressed(const Eigen::MatrixXd& x, const Eigen::MatrixXd& z, const RegressionOptions& o) {
  if (std::string why; !o.IsValid(&why)) throw std::invalid_argument("regressed: " + why);
  const std::size_t c = static_cast<std::size_t>(z.cols());
  check_training(x, min_regression_vectors(c), "regressed");
  if (z.rows() != x.rows())
    throw std::invalid_argument("regressed: " + std::to_string(x.rows()) + " training vectors but " +
                                std::to_string(z.rows()) + " covariate rows");
  if (!z.allFinite()) throw std::invalid_argument("regressed: a covariate is not finite");
  RegressionModel model;
  const double m = static_cast<double>(x.rows());
  model.covariate_mean = z.colwise().mean().transpose();
  model.covariate_scale = Eigen::VectorXd::Zero(z.cols());
  for (Eigen::Index i = 0; i < z.cols(); ++i) {
    const double sd = std::sqrt((z.col(i).array() - model.covariate_mean[i]).square().sum() / m);
    if (sd > o.constant_covariate * std::max(1.0, std::abs(model.covariate_mean[i]))) model.covariate_scale[i] = sd;
  }
  Eigen::MatrixXd d(x.rows(), 1 + z.cols());
  for (Eigen::Index k = 0; k < x.rows(); ++k) d.row(k) = design(model, z.row(k).transpose()).transpose();
  // Columns of left-out covariates are zero: the complete orthogonal
  // decomposition gives them the minimum-norm coefficient, 0.
  model.coefficients = d.completeOrthogonalDecomposition().solve(x);
  model.residual = learn_mahalanobis(x - d * model.coefficients, o.residual);
  return model;
}

Eigen::VectorXd predict(const RegressionModel& model, const Eigen::Ref<const Eigen::VectorXd>& z) {
  if (z.size() != model.covariate_mean.size())
    throw std::invalid_argument("regressed: " + std::to_string(z.size()) + " covariates, the model has " +
                                std::to_string(model.covariate_mean.size()));
  return model.coefficients.transpose() * design(model, z);
}

double score(const RegressionModel& model, const Eigen::Ref<const Eigen::VectorXd>& x,
             const Eigen::Ref<const Eigen::VectorXd>& z) {
  check_vector(model.coefficients.cols(), x, "regressed");
  return score(model.residual, x - predict(model, z));
}

}  // namespace driveby::stats::novelty
