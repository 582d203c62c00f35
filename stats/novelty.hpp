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
// Shrinkage (MahalanobisOptions::shrinkage, every Mahalanobis-type score):
// `identity` is the Ledoit-Wolf estimate above; `diagonal` standardises every
// feature by its training sd first and shrinks the correlation matrix
// towards I, i.e. Sigma = D^1/2 LW(Y D^-1/2) D^1/2 with D = diag(S): the
// target is diag(S), so features of very different scales are not pulled
// towards their mean variance. A feature whose variance is at rounding level
// (at most min_relative_variance of the largest) is refused rather than
// standardised: standardising would blow its rounding residue up to unit
// variance (the last coefficient of the paper's Eq. 7 DCT is zero in exact
// arithmetic). `none` takes S itself (needs more vectors than features).
//
// Joint (per-crossing) regression: every feature of the whole frames x
// coefficients vector of ONE crossing is fitted by least squares on the
// monomials of the standardised covariates up to total degree `order`
// (order 1: 1, z1, z2; order 2 adds z1^2, z1 z2, z2^2), learned on all N
// training crossings. The residual covariance Sigma (Mahalanobis above, any
// shrinkage) is scaled by N / (N - rank) for the fitted degrees of freedom.
// An assessment of n crossings with features x_i and covariates z_i is
// scored by its mean residual r = mean_i (x_i - f(z_i)) against Sigma / n:
// score = n (r - r0)^T Sigma^-1 (r - r0), r0 the training residuals' mean
// (0 up to rounding). Under the model (independent crossings) the healthy
// score does not depend on n.
//
// Every learn_* throws std::invalid_argument (naming what is wrong) on too
// few vectors, non-finite input or training vectors that do not vary: a
// model, once learned, gives a finite score for every finite vector.
#include "kernels/common/problem.hpp"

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

/// The covariance a Mahalanobis-type score whitens with (see above).
enum class Shrinkage {
  none,      ///< the maximum-likelihood covariance S
  identity,  ///< Ledoit-Wolf towards mu I (the default)
  diagonal,  ///< Ledoit-Wolf on standardised features: towards diag(S)
};

struct MahalanobisOptions {
  /// Eigenvalues of Sigma below this fraction of the largest are refused
  /// (the model would amplify round-off): in (0, 1).
  double min_relative_eigenvalue = 1e-12;
  Shrinkage shrinkage = Shrinkage::identity;
  /// With `diagonal`: a feature whose variance is at most this fraction of
  /// the largest feature variance is refused (rounding level): in (0, 1).
  double min_relative_variance = 1e-12;
  bool IsValid(Problem* problem = nullptr) const;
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
  bool IsValid(Problem* problem = nullptr) const;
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
  bool IsValid(Problem* problem = nullptr) const;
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

/// Most covariate monomial degree of a joint model.
inline constexpr unsigned kMaxJointOrder = 3;

/// Columns of a joint model's design: the monomials of total degree <= order
/// in `covariates` variables, binomial(order + covariates, covariates).
inline constexpr std::size_t joint_terms(unsigned order, std::size_t covariates) {
  std::size_t t = 1;  // binomial(order + c, c), exact at every step
  for (std::size_t i = 1; i <= covariates; ++i) t = t * (order + i) / i;
  return t;
}

/// Fewest training crossings a joint model of `order` in `covariates`
/// covariates accepts: the fit's terms plus those of a Mahalanobis model.
inline constexpr std::size_t min_joint_vectors(unsigned order, std::size_t covariates) {
  return joint_terms(order, covariates) + kMinMahalanobisVectors;
}

struct JointOptions {
  MahalanobisOptions residual;
  unsigned order = 1;  ///< in [1, kMaxJointOrder]
  /// As RegressionOptions::constant_covariate: in [0, 1).
  double constant_covariate = 1e-9;
  bool IsValid(Problem* problem = nullptr) const;
};

struct JointModel {
  Eigen::VectorXd covariate_mean, covariate_scale;  ///< c; scale 0 = covariate left out
  unsigned order = 1;
  Eigen::MatrixXd coefficients;  ///< terms x p
  MahalanobisModel residual;     ///< of the training residuals, dof-corrected
  double rank = 0.0;             ///< rank of the design (degrees of freedom fitted)
};

/// `training` N x p: ONE crossing's feature vector per row (not group
/// means); `covariates` N x c, the crossing's measured conditions.
JointModel learn_joint(const Eigen::MatrixXd& training, const Eigen::MatrixXd& covariates,
                       const JointOptions& options = {});
/// Score of an assessment of n = covariates.rows() crossings: `mean_features`
/// is the mean of their feature vectors, `covariates` one row per crossing.
double score(const JointModel& model, const Eigen::Ref<const Eigen::VectorXd>& mean_features,
             const Eigen::Ref<const Eigen::MatrixXd>& covariates);
/// The model's design row at `covariates` (1, then the monomials).
Eigen::VectorXd joint_design(const JointModel& model, const Eigen::Ref<const Eigen::VectorXd>& covariates);

}  // namespace driveby::stats::novelty
