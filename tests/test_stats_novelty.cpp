// The novelty detectors against hand-computed cases, and the synthetic case
// they exist for: a mean shift orthogonal to a large nuisance direction.
#include "kernels/random/streams.hpp"
#include "kernels/signal/damage_index.hpp"
#include "stats/novelty.hpp"
#include "stats/roc.hpp"

#include <Eigen/LU>
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace nv = driveby::stats::novelty;
namespace rnd = driveby::random;

namespace {

Eigen::MatrixXd rows(std::initializer_list<std::initializer_list<double>> r) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(r.size()), static_cast<Eigen::Index>(r.begin()->size()));
  Eigen::Index i = 0;
  for (const auto& row : r) {
    Eigen::Index j = 0;
    for (double v : row) m(i, j++) = v;
    ++i;
  }
  return m;
}

}  // namespace

// Four points (+-1, 0), (0, +-2), mean 0, by hand:
//   S = diag(0.5, 2), mu = 1.25, d2 = (0.75^2 + 0.75^2) / 2 = 0.5625,
//   sum_k ||y_k y_k^T - S||^2 = 4 x (0.5^2 + 2^2) = 17, b2_bar = 17 / 2 / 16 = 0.53125,
//   rho = 0.53125 / 0.5625 = 17/18, Sigma = diag(21.75, 23.25) / 18.
TEST(Novelty, LedoitWolfHandComputed) {
  const Eigen::MatrixXd x = rows({{1, 0}, {-1, 0}, {0, 2}, {0, -2}});
  const nv::LedoitWolf lw = nv::ledoit_wolf(x);
  EXPECT_NEAR(lw.target, 1.25, 1e-15);
  EXPECT_NEAR(lw.shrinkage, 17.0 / 18.0, 1e-15);
  EXPECT_NEAR(lw.covariance(0, 0), 21.75 / 18.0, 1e-14);
  EXPECT_NEAR(lw.covariance(1, 1), 23.25 / 18.0, 1e-14);
  EXPECT_NEAR(lw.covariance(0, 1), 0.0, 1e-15);
  const nv::MahalanobisModel m = nv::learn_mahalanobis(x);
  EXPECT_NEAR(nv::score(m, Eigen::Vector2d(1.0, 1.0)), 18.0 / 21.75 + 18.0 / 23.25, 1e-13);
  EXPECT_NEAR(nv::score(m, Eigen::Vector2d(0.0, 0.0)), 0.0, 1e-15);
}

// The same four points moved to (10, 5): the learner removes the mean.
TEST(Novelty, MahalanobisRemovesTheMean) {
  const Eigen::MatrixXd x = rows({{11, 5}, {9, 5}, {10, 7}, {10, 3}});
  const nv::MahalanobisModel m = nv::learn_mahalanobis(x);
  EXPECT_NEAR(m.mean[0], 10.0, 1e-15);
  EXPECT_NEAR(m.mean[1], 5.0, 1e-15);
  EXPECT_NEAR(nv::score(m, Eigen::Vector2d(11.0, 6.0)), 18.0 / 21.75 + 18.0 / 23.25, 1e-12);
}

// Many draws of a 2-D Gaussian with a known covariance: the shrinkage goes
// to 0 and the score to the true x^T Sigma^-1 x.
TEST(Novelty, MahalanobisKnownGaussian) {
  const int m = 20000;
  Eigen::Matrix2d l;
  l << 2.0, 0.0, 1.2, 0.5;  // Sigma = L L^T = [[4, 2.4], [2.4, 1.69]]
  const rnd::Stream s(rnd::StreamId{7, rnd::Purpose::bootstrap, 0, 0, 0});
  Eigen::MatrixXd x(m, 2);
  for (int k = 0; k < m; ++k) x.row(k) = (l * Eigen::Vector2d(s.normal(2 * k), s.normal(2 * k + 1))).transpose();
  const nv::MahalanobisModel model = nv::learn_mahalanobis(x);
  EXPECT_LT(model.shrinkage, 0.01);
  const Eigen::Matrix2d sigma = l * l.transpose();
  const Eigen::Vector2d v(1.0, -1.0);
  const double truth = v.dot(sigma.inverse() * v);  // 5.37.. : across the correlation
  EXPECT_NEAR(nv::score(model, v + model.mean), truth, 0.05 * truth);
}

// Fewer vectors than features: S is singular, the shrunk covariance is not.
TEST(Novelty, MahalanobisFewerVectorsThanFeatures) {
  const Eigen::MatrixXd x = rows({{1, 0, 0, 0, 0}, {0, 1, 0, 0, 0}, {0, 0, 1, 0, 0}});
  const nv::MahalanobisModel m = nv::learn_mahalanobis(x);
  EXPECT_GT(m.shrinkage, 0.0);
  const double s = nv::score(m, Eigen::VectorXd::Ones(5));
  EXPECT_TRUE(std::isfinite(s));
  EXPECT_GT(s, 0.0);
}

TEST(Novelty, MahalanobisRefusesWhatItCannotLearn) {
  EXPECT_THROW(nv::learn_mahalanobis(rows({{1, 2}, {3, 4}})), std::invalid_argument);  // two: rho = 0, rank 1
  EXPECT_THROW(nv::learn_mahalanobis(rows({{1, 2}, {1, 2}, {1, 2}})), std::invalid_argument);  // no scatter
  EXPECT_THROW(nv::learn_mahalanobis(rows({{1, NAN}, {1, 2}, {3, 2}})), std::invalid_argument);
  const nv::MahalanobisModel m = nv::learn_mahalanobis(rows({{1, 0}, {-1, 0}, {0, 2}, {0, -2}}));
  EXPECT_THROW(nv::score(m, Eigen::Vector3d(1, 2, 3)), std::invalid_argument);
}

// A rank-deficient set: every vector lies in the plane z = 0 of R^3, with far
// more spread along x than y. 0.99 of the variance takes both in-plane
// directions, so an in-plane point has no residual and an out-of-plane
// point's residual is its height squared; a fraction met by x alone keeps
// the y offset.
TEST(Novelty, PcaRankDeficient) {
  const Eigen::MatrixXd x = rows({{10, 1, 0}, {-10, 1, 0}, {10, -1, 0}, {-10, -1, 0}});
  // covariance (divisor 3): diag(400/3, 4/3, 0): the x axis carries 100/101.
  nv::PcaOptions o;
  o.variance_fraction = 0.99;
  const nv::PcaModel all = nv::learn_pca(x, o);
  EXPECT_EQ(all.components.cols(), 1);  // 100/101 = 0.990099 >= 0.99
  EXPECT_NEAR(all.explained, 100.0 / 101.0, 1e-12);
  o.variance_fraction = 0.995;
  const nv::PcaModel two = nv::learn_pca(x, o);
  EXPECT_EQ(two.components.cols(), 2);
  EXPECT_NEAR(nv::score(two, Eigen::Vector3d(3.0, -0.5, 0.0)), 0.0, 1e-20);
  EXPECT_NEAR(nv::score(two, Eigen::Vector3d(3.0, -0.5, 2.0)), 4.0, 1e-12);
  EXPECT_NEAR(nv::score(all, Eigen::Vector3d(3.0, -0.5, 2.0)), 4.25, 1e-12);
  // Fraction 1 stops at the rank: the zero-variance direction is never removed.
  o.variance_fraction = 1.0;
  const nv::PcaModel full = nv::learn_pca(x, o);
  EXPECT_EQ(full.components.cols(), 2);
  EXPECT_NEAR(nv::score(full, Eigen::Vector3d(0.0, 0.0, 2.0)), 4.0, 1e-12);
  EXPECT_FALSE(nv::PcaOptions{0.0}.IsValid(nullptr));
  EXPECT_FALSE(nv::PcaOptions{1.5}.IsValid(nullptr));
  EXPECT_THROW(nv::learn_pca(x, nv::PcaOptions{0.0}), std::invalid_argument);
}

// Features exactly linear in two covariates plus a small scatter: the fit
// recovers the slopes and the residual score ignores the covariates.
TEST(Novelty, RegressionKnownSlope) {
  const int m = 40;
  Eigen::MatrixXd x(m, 2), z(m, 2);
  const rnd::Stream s(rnd::StreamId{3, rnd::Purpose::bootstrap, 1, 0, 0});
  for (int k = 0; k < m; ++k) {
    z(k, 0) = 144.0 + s.normal(4 * k);        // speed
    z(k, 1) = 1.0 + 0.03 * s.normal(4 * k + 1);  // payload
    x(k, 0) = 2.0 + 0.5 * z(k, 0) + 0.01 * s.normal(4 * k + 2);
    x(k, 1) = -1.0 + 3.0 * z(k, 1) + 0.01 * s.normal(4 * k + 3);
  }
  const nv::RegressionModel r = nv::learn_regressed(x, z);
  // Slope on standardised covariates = slope x sd.
  EXPECT_NEAR(r.coefficients(1, 0) / r.covariate_scale[0], 0.5, 0.01);
  EXPECT_NEAR(r.coefficients(2, 1) / r.covariate_scale[1], 3.0, 0.15);
  EXPECT_NEAR(r.coefficients(2, 0) / r.covariate_scale[1], 0.0, 0.5);
  const Eigen::Vector2d far_z(150.0, 1.1);
  const Eigen::Vector2d on_line(2.0 + 0.5 * 150.0, -1.0 + 3.0 * 1.1);
  EXPECT_NEAR(nv::predict(r, far_z)[0], on_line[0], 0.1);
  EXPECT_LT(nv::score(r, on_line, far_z), 20.0);
  EXPECT_GT(nv::score(r, on_line + Eigen::Vector2d(0.1, 0.0), far_z), 50.0);
}

// A covariate that never varies in training is left out (no division by its
// zero sd), and the model is the plain Mahalanobis one.
TEST(Novelty, RegressionConstantCovariate) {
  const Eigen::MatrixXd x = rows({{1, 0}, {-1, 0}, {0, 2}, {0, -2}, {1, 0}, {-1, 0}});
  Eigen::MatrixXd z = Eigen::MatrixXd::Constant(6, 1, 144.0);
  const nv::RegressionModel r = nv::learn_regressed(x, z);
  EXPECT_EQ(r.covariate_scale[0], 0.0);
  const nv::MahalanobisModel m = nv::learn_mahalanobis(x);
  EXPECT_NEAR(nv::score(r, Eigen::Vector2d(1, 1), Eigen::VectorXd::Constant(1, 150.0)),
              nv::score(m, Eigen::Vector2d(1, 1)), 1e-12);
  EXPECT_THROW(nv::learn_regressed(x.topRows(3), z.topRows(3)), std::invalid_argument);  // 3 < 1 + 1 + 3
}

// The case the detectors exist for. Features: 6 coefficients; a nuisance
// (the operating condition c ~ N(0, 1), as a speed would move them) moves
// them along u by c; the noise has sd 0.01; damage shifts the mean by 0.1
// along w, orthogonal to u. The Eq. 9 DI against the healthy mean sees the
// nuisance (size ~1) and not the damage (0.1); every detector that removes
// the nuisance direction sees the damage at 10 noise sd. If the nuisance is
// not removed (PCA keeping it, regression without the covariate, a plain
// covariance instead of the learned one), their AUCs fall to the DI's.
TEST(Novelty, ShiftOrthogonalToTheNuisance) {
  const int p = 6, train = 200, test = 200;
  Eigen::VectorXd base(p), u(p), w(p);
  base << 5, 4, 3, 2, 1, 0.5;
  u << 1, 1, 1, 0, 0, 0;
  w << 1, -1, 0, 0, 0, 0;
  u.normalize();
  w.normalize();
  ASSERT_NEAR(u.dot(w), 0.0, 1e-15);
  const rnd::Stream s(rnd::StreamId{11, rnd::Purpose::bootstrap, 2, 0, 0});
  std::uint64_t draw = 0;
  auto vector = [&](bool damaged, double& c) {
    c = s.normal(draw++);
    Eigen::VectorXd v = base + c * u + (damaged ? 0.1 : 0.0) * w;
    for (int i = 0; i < p; ++i) v[i] += 0.01 * s.normal(draw++);
    return v;
  };
  Eigen::MatrixXd x(train, p), z(train, 1);
  for (int k = 0; k < train; ++k) {
    double c = 0.0;
    x.row(k) = vector(false, c).transpose();
    z(k, 0) = 144.0 + c;
  }
  const Eigen::VectorXd mean = x.colwise().mean().transpose();
  const nv::MahalanobisModel maha = nv::learn_mahalanobis(x);
  const nv::PcaModel pca = nv::learn_pca(x, nv::PcaOptions{0.99});
  ASSERT_EQ(pca.components.cols(), 1);
  EXPECT_NEAR(std::abs(pca.components.col(0).dot(u)), 1.0, 1e-3);
  const nv::RegressionModel reg = nv::learn_regressed(x, z);
  std::vector<double> di[2], se[2], sm[2], sp[2], sr[2];
  for (int k = 0; k < 2 * test; ++k) {
    const bool damaged = k % 2 == 1;
    double c = 0.0;
    const Eigen::VectorXd v = vector(damaged, c);
    di[damaged].push_back(driveby::signal::damage_index(std::span<const double>(mean.data(), p),
                                                        std::span<const double>(v.data(), p)));
    se[damaged].push_back((v - mean).squaredNorm());  // the nuisance left in
    sm[damaged].push_back(nv::score(maha, v));
    sp[damaged].push_back(nv::score(pca, v));
    sr[damaged].push_back(nv::score(reg, v, Eigen::VectorXd::Constant(1, 144.0 + c)));
  }
  namespace st = driveby::stats;
  EXPECT_LT(st::auc_mann_whitney(di[1], di[0]), 0.6);
  EXPECT_LT(st::auc_mann_whitney(se[1], se[0]), 0.6);
  // Shrinkage towards mu I (mu ~ the nuisance variance / 6) inflates the
  // small noise variances, so the Mahalanobis score gains less than the others.
  EXPECT_GT(maha.shrinkage, 0.0);
  EXPECT_GT(st::auc_mann_whitney(sm[1], sm[0]), 0.9);
  EXPECT_GT(st::auc_mann_whitney(sp[1], sp[0]), 0.99);
  EXPECT_GT(st::auc_mann_whitney(sr[1], sr[0]), 0.99);
}
