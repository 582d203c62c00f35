#include "stats/novelty.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace driveby::stats::novelty {

namespace {

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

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

bool MahalanobisOptions::IsValid(Problem* problem) const {
  if (!(min_relative_eigenvalue > 0.0 && min_relative_eigenvalue < 1.0))
    return fail(problem, "min_relative_eigenvalue", std::to_string(min_relative_eigenvalue) + ": must lie in (0, 1)");
  if (!(min_relative_variance > 0.0 && min_relative_variance < 1.0))
    return fail(problem, "min_relative_variance", std::to_string(min_relative_variance) + ": must lie in (0, 1)");
  if (shrinkage != Shrinkage::none && shrinkage != Shrinkage::identity && shrinkage != Shrinkage::diagonal)
    return fail(problem, "shrinkage", "of unknown kind");
  return true;
}

MahalanobisModel learn_mahalanobis(const Eigen::MatrixXd& x, const MahalanobisOptions& o) {
  require_valid_phrase(o, "mahalanobis");
  check_training(x, kMinMahalanobisVectors, "mahalanobis");
  MahalanobisModel model;
  model.mean = x.colwise().mean().transpose();
  Eigen::MatrixXd y = x.rowwise() - model.mean.transpose();
  const Eigen::Index p = y.cols();
  // With `diagonal`, the features are standardised first (scale = 1/sd) and
  // the whitening of their covariance is mapped back: W = W_std diag(scale).
  Eigen::VectorXd scale = Eigen::VectorXd::Ones(p);
  if (o.shrinkage == Shrinkage::diagonal) {
    const Eigen::VectorXd var = y.colwise().squaredNorm().transpose() / static_cast<double>(y.rows());
    const double top = var.maxCoeff();
    if (!(top > 0.0))
      throw std::invalid_argument("mahalanobis: the " + std::to_string(x.rows()) +
                                  " training vectors are all equal: no covariance to learn");
    for (Eigen::Index i = 0; i < p; ++i) {
      if (!(var[i] > o.min_relative_variance * top))
        throw std::invalid_argument("mahalanobis: feature " + std::to_string(i) + " has variance " +
                                    num(var[i]) + ", at rounding level (<= " + num(o.min_relative_variance) +
                                    " x the largest, " + num(top) +
                                    "): refusing to standardise it (drop that coefficient, e.g. the last of "
                                    "Eq. 7's DCT, which is zero in exact arithmetic)");
      scale[i] = 1.0 / std::sqrt(var[i]);
    }
    y = y * scale.asDiagonal();
  }
  Eigen::MatrixXd sigma;
  if (o.shrinkage == Shrinkage::none) {
    sigma = (y.transpose() * y) / static_cast<double>(y.rows());
  } else {
    LedoitWolf lw = ledoit_wolf(y);
    model.shrinkage = lw.shrinkage;
    sigma = std::move(lw.covariance);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(sigma);
  if (eig.info() != Eigen::Success) throw std::invalid_argument("mahalanobis: the covariance eigensolver failed");
  const Eigen::VectorXd& lambda = eig.eigenvalues();  // ascending
  const double top = lambda[lambda.size() - 1];
  if (!(top > 0.0))
    throw std::invalid_argument("mahalanobis: the " + std::to_string(x.rows()) +
                                " training vectors are all equal: no covariance to learn");
  if (!(lambda[0] > o.min_relative_eigenvalue * top))
    throw std::invalid_argument(std::string("mahalanobis: the ") +
                                (o.shrinkage == Shrinkage::none ? "sample" : "shrunk") +
                                " covariance is singular (smallest eigenvalue " + num(lambda[0]) +
                                ", largest " + num(top) + ", " + std::to_string(x.rows()) +
                                " vectors of " + std::to_string(p) + " features)");
  model.whitening = lambda.cwiseSqrt().cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
  if (o.shrinkage == Shrinkage::diagonal) model.whitening = model.whitening * scale.asDiagonal();
  return model;
}

double score(const MahalanobisModel& model, const Eigen::Ref<const Eigen::VectorXd>& x) {
  check_vector(model.mean.size(), x, "mahalanobis");
  return (model.whitening * (x - model.mean)).squaredNorm();
}

bool PcaOptions::IsValid(Problem* problem) const {
  return (variance_fraction > 0.0 && variance_fraction <= 1.0) ||
         fail(problem, "variance_fraction", std::to_string(variance_fraction) + ": must lie in (0, 1]");
}

PcaModel learn_pca(const Eigen::MatrixXd& x, const PcaOptions& o) {
  require_valid_phrase(o, "pca");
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

bool RegressionOptions::IsValid(Problem* problem) const {
  if (!residual.IsValid(problem)) return fail_under(problem, "residual");
  return (constant_covariate >= 0.0 && constant_covariate < 1.0) ||
         fail(problem, "constant_covariate", std::to_string(constant_covariate) + ": must lie in [0, 1)");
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
  require_valid_phrase(o, "regressed");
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

bool JointOptions::IsValid(Problem* problem) const {
  if (!residual.IsValid(problem)) return fail_under(problem, "residual");
  if (order < 1 || order > kMaxJointOrder)
    return fail(problem, "order", std::to_string(order) + ": must lie in [1, " + std::to_string(kMaxJointOrder) + "]");
  return (constant_covariate >= 0.0 && constant_covariate < 1.0) ||
         fail(problem, "constant_covariate", std::to_string(constant_covariate) + ": must lie in [0, 1)");
}

namespace {

/// Appends to d[at...] the monomials of degree `degree` in u[first...],
/// each times `prefix`, in lexicographic order of their factors.
void monomials(const Eigen::VectorXd& u, Eigen::Index first, unsigned degree, double prefix, Eigen::VectorXd& d,
               Eigen::Index& at) {
  if (degree == 0) {
    d[at++] = prefix;
    return;
  }
  for (Eigen::Index i = first; i < u.size(); ++i) monomials(u, i, degree - 1, prefix * u[i], d, at);
}

}  // namespace

Eigen::VectorXd joint_design(const JointModel& m, const Eigen::Ref<const Eigen::VectorXd>& z) {
  if (z.size() != m.covariate_mean.size())
    throw std::invalid_argument("joint: " + std::to_string(z.size()) + " covariates, the model has " +
                                std::to_string(m.covariate_mean.size()));
  Eigen::VectorXd u(z.size());
  for (Eigen::Index i = 0; i < z.size(); ++i)
    u[i] = m.covariate_scale[i] > 0.0 ? (z[i] - m.covariate_mean[i]) / m.covariate_scale[i] : 0.0;
  Eigen::VectorXd d(static_cast<Eigen::Index>(joint_terms(m.order, static_cast<std::size_t>(z.size()))));
  Eigen::Index at = 0;
  for (unsigned g = 0; g <= m.order; ++g) monomials(u, 0, g, 1.0, d, at);
  return d;
}

JointModel learn_joint(const Eigen::MatrixXd& x, const Eigen::MatrixXd& z, const JointOptions& o) {
  require_valid_phrase(o, "joint");
  const std::size_t c = static_cast<std::size_t>(z.cols());
  check_training(x, min_joint_vectors(o.order, c), "joint");
  if (z.rows() != x.rows())
    throw std::invalid_argument("joint: " + std::to_string(x.rows()) + " training crossings but " +
                                std::to_string(z.rows()) + " covariate rows");
  if (!z.allFinite()) throw std::invalid_argument("joint: a covariate is not finite");
  JointModel model;
  model.order = o.order;
  const double m = static_cast<double>(x.rows());
  model.covariate_mean = z.colwise().mean().transpose();
  model.covariate_scale = Eigen::VectorXd::Zero(z.cols());
  for (Eigen::Index i = 0; i < z.cols(); ++i) {
    const double sd = std::sqrt((z.col(i).array() - model.covariate_mean[i]).square().sum() / m);
    if (sd > o.constant_covariate * std::max(1.0, std::abs(model.covariate_mean[i]))) model.covariate_scale[i] = sd;
  }
  const Eigen::Index terms = static_cast<Eigen::Index>(joint_terms(o.order, c));
  Eigen::MatrixXd d(x.rows(), terms);
  for (Eigen::Index k = 0; k < x.rows(); ++k) d.row(k) = joint_design(model, z.row(k).transpose()).transpose();
  // Monomials of a left-out covariate are zero columns: the complete
  // orthogonal decomposition gives them the minimum-norm coefficient, 0.
  const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(d);
  model.coefficients = cod.solve(x);
  model.rank = static_cast<double>(cod.rank());
  if (m - model.rank < static_cast<double>(kMinMahalanobisVectors))
    throw std::invalid_argument("joint: " + std::to_string(x.rows()) + " training crossings leave " +
                                std::to_string(static_cast<long>(m - model.rank)) +
                                " degrees of freedom for the residual covariance");
  model.residual = learn_mahalanobis(x - d * model.coefficients, o.residual);
  // The residuals of a least-squares fit scatter less than the errors by
  // (m - rank) / m: Sigma is scaled up by m / (m - rank), W down by its root.
  model.residual.whitening *= std::sqrt((m - model.rank) / m);
  return model;
}

double score(const JointModel& model, const Eigen::Ref<const Eigen::VectorXd>& x,
             const Eigen::Ref<const Eigen::MatrixXd>& z) {
  check_vector(model.coefficients.cols(), x, "joint");
  if (z.rows() < 1) throw std::invalid_argument("joint: an assessment of no crossings");
  Eigen::VectorXd mean_design = Eigen::VectorXd::Zero(model.coefficients.rows());
  for (Eigen::Index i = 0; i < z.rows(); ++i) mean_design += joint_design(model, z.row(i).transpose());
  mean_design /= static_cast<double>(z.rows());
  // mean_i f(z_i) = B^T mean_i design(z_i): the model is linear in its design.
  return static_cast<double>(z.rows()) *
         score(model.residual, x - model.coefficients.transpose() * mean_design);
}

}  // namespace driveby::stats::novelty
