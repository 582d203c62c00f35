#pragma once
// Novelty detectors on feature vectors (outlier analysis): each learns the
// distribution of healthy training vectors and scores a new vector by how
// unusual it is. Pure: matrices in, models and numbers out (docs/novelty.md).
//
// Training matrices hold one vector per row (m vectors x p features).
//
// Mahalanobis with Ledoit-Wolf shrinkage (O. Ledoit, M. Wolf, "A
// well-conditioned estimator for large-dimensional covariance matrices",
// J. Multivariate Analysis 88, 2004, Lemma 3.2 / Theorem 3.4): with the
// training mean x_bar, the centred rows y_k = x_k - x_bar and
//   S      = (1/m) sum_k y_k y_k^T          (maximum-likelihood covariance)
//   mu     = tr(S) / p                      (target: mu I, a scaled identity)
//   d2     = ||S - mu I||_F^2 / p
//   b2_bar = (1/m^2) sum_k ||y_k y_k^T - S||_F^2 / p,   b2 = min(b2_bar, d2)
//   rho    = b2 / d2   (0 when d2 = 0: S is already mu I)
//   Sigma  = rho mu I + (1 - rho) S
// (||.||_F^2 / p is the paper's normalised Frobenius norm). Sigma is positive
// definite whenever mu > 0 and rho > 0, so fewer training vectors than
// features stay well posed. Score: (x - x_bar)^T Sigma^-1 (x - x_bar).
//
// PCA residual (the Q statistic, squared prediction error): the first q
// principal components of the training vectors (eigenvectors of the sample
// covariance, divisor m - 1, by descending eigenvalue) are removed; q is the
// smallest number whose eigenvalues reach variance_fraction of the total
// (eigenvalues at or below 1e-12 of the largest count as zero, so q never
// exceeds the numerical rank). Score: ||(I - V_q V_q^T)(x - x_bar)||^2.
//
// Covariate regression: every feature is fitted by least squares on an
// intercept and the standardised covariates (a covariate that does not vary
// over the training set is left out), then the residuals go through the
// Mahalanobis detector above. Score: the squared Mahalanobis distance of
// x - prediction(z) from the training residuals.
//
// Every learn_* throws std::invalid_argument (naming what is wrong) on too
// few vectors, non-finite input or training vectors that do not vary: a
// model, once learned, gives a finite score for every finite vector.
#include <Eigen/Core>

#include <cstddef>
#include <string>

namespace driveby::stats::novelty {

/// Fewest training vectors a Mahalanobis model accepts: one vector has no
/// scatter at all, and two give y_1 = -y_2, so every y_k y_k^T equals S,
/// b2_bar = 0, rho = 0 and Sigma = S of rank 1. From three on, rho > 0
/// whenever the vectors vary.
inline constexpr std::size_t kMinMahalanobisVectors = 3;
/// Fewest training vectors a PCA model accepts (a covariance needs two).
inline constexpr std::size_t kMinPcaVectors = 2;

struct LedoitWolf {
  Eigen::MatrixXd covariance;  ///< Sigma
  double shrinkage = 0.0;      ///< rho in [0, 1]
  double target = 0.0;         ///< mu
};

/// The Ledoit-Wolf estimate from centred rows (each row minus the mean).
LedoitWolf ledoit_wolf(const Eigen::MatrixXd& centred);

struct MahalanobisOptions {
  /// Eigenvalues of Sigma below this fraction of the largest are refused
  /// (the model would amplify round-off): in (0, 1).
  double min_relative_eigenvalue = 1e-12;
  bool IsValid(std::string* error) const;
};

struct MahalanobisModel {
  Eigen::VectorXd mean;
  Eigen::MatrixXd whitening;  ///< W with W^T W = Sigma^-1: score = ||W (x - mean)||^2
  double shrinkage = 0.0;
};

MahalanobisModel learn_mahalanobis(const Eigen::MatrixXd& training, const MahalanobisOptions& options = {});
double score(const MahalanobisModel& model, const Eigen::Ref<const Eigen::VectorXd>& x);

struct PcaOptions {
  double variance_fraction = 0.99;  ///< in (0, 1]
  bool IsValid(std::string* error) const;
};

struct PcaModel {
  Eigen::VectorXd mean;
  Eigen::MatrixXd components;  ///< p x q, orthonormal columns (the removed directions)
  double explained = 0.0;      ///< fraction of the training variance the q components carry (1 if it is 0)
};

PcaModel learn_pca(const Eigen::MatrixXd& training, const PcaOptions& options = {});
double score(const PcaModel& model, const Eigen::Ref<const Eigen::VectorXd>& x);

struct RegressionOptions {
  MahalanobisOptions residual;
  /// A covariate whose training sd is at most this fraction of max(1, |mean|)
  /// is treated as constant and left out of the fit: in [0, 1).
  double constant_covariate = 1e-9;
  bool IsValid(std::string* error) const;
};

struct RegressionModel {
  Eigen::VectorXd covariate_mean, covariate_scale;  ///< c; scale 0 = covariate left out
  Eigen::MatrixXd coefficients;                     ///< (1 + c) x p: intercept row, then one row per covariate
  MahalanobisModel residual;
};

/// Fewest training vectors a regression model with `covariates` covariates
/// accepts: the fit takes 1 + covariates degrees of freedom and the
/// residuals need those of a Mahalanobis model beyond them.
inline constexpr std::size_t min_regression_vectors(std::size_t covariates) {
  return covariates + 1 + kMinMahalanobisVectors;
}

/// `training` m x p, `covariates` m x c (row k: the covariates of vector k).
RegressionModel learn_regressed(const Eigen::MatrixXd& training, const Eigen::MatrixXd& covariates,
                                const RegressionOptions& options = {});
double score(const RegressionModel& model, const Eigen::Ref<const Eigen::VectorXd>& x,
             const Eigen::Ref<const Eigen::VectorXd>& covariates);
/// The model's prediction of the features at `covariates`.
Eigen::VectorXd predict(const RegressionModel& model, const Eigen::Ref<const Eigen::VectorXd>& covariates);

}  // namespace driveby::stats::novelty
