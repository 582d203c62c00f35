// The joint (per-crossing) detector and the shrinkage options of every
// Mahalanobis-type score: a case computed by hand, independent Eigen
// computations (explicit sums, raw-monomial least squares, LU inverses),
// and the property the / n scaling exists for.
#include "kernels/random/streams.hpp"
#include "novelty_reference.hpp"
#include "stats/novelty.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/QR>
#include <gtest/gtest.h>

#include <cmath>

namespace nv = driveby::stats::novelty;
namespace rnd = driveby::random;

namespace {

using driveby::test::lw_by_definition;

Eigen::MatrixXd normals(Eigen::Index rows, Eigen::Index cols, std::uint64_t purpose) {
  const rnd::Stream s(rnd::StreamId{7, rnd::Purpose::bootstrap, purpose, 0, 0});
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < rows; ++i)
    for (Eigen::Index j = 0; j < cols; ++j) m(i, j) = s.normal(static_cast<std::uint64_t>(i * cols + j));
  return m;
}


}  // namespace

TEST(NoveltyJoint, TermsAndMinimum) {
  EXPECT_EQ(nv::joint_terms(1, 2), 3u);   // 1, v, w
  EXPECT_EQ(nv::joint_terms(2, 2), 6u);   // + v^2, v w, w^2
  EXPECT_EQ(nv::joint_terms(3, 2), 10u);  // + v^3, v^2 w, v w^2, w^3
  EXPECT_EQ(nv::joint_terms(2, 1), 3u);
  EXPECT_EQ(nv::min_joint_vectors(1, 2), 6u);
  nv::JointOptions o;
  o.order = 0;
  EXPECT_FALSE(o.IsValid(nullptr));
  o.order = nv::kMaxJointOrder + 1;
  driveby::Problem why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.phrase().find("order"), std::string::npos);
}

// One feature, one covariate z in {-1, 0, 1} twice, x = 2 + 3 z + e with
// e = (1, -2, 1, -1, 2, -1): e sums to 0 in each z level, so it is
// orthogonal to 1 and z, the fit is exactly 2 + 3 z and the residuals are e.
// S = 12 / 6 = 2; rank 2, so Sigma = 2 x 6 / (6 - 2) = 3. An assessment of
// crossings at z = 1 and z = 0 with mean feature 5.5: mean prediction
// 2 + 3 x 0.5 = 3.5, r = 2, score = n r^2 / Sigma = 2 x 4 / 3.
TEST(NoveltyJoint, HandComputed) {
  Eigen::MatrixXd z(6, 1), x(6, 1);
  const double zs[] = {-1, 0, 1, -1, 0, 1}, es[] = {1, -2, 1, -1, 2, -1};
  for (int k = 0; k < 6; ++k) {
    z(k, 0) = zs[k];
    x(k, 0) = 2.0 + 3.0 * zs[k] + es[k];
  }
  nv::JointOptions o;
  o.residual.shrinkage = nv::Shrinkage::none;
  const nv::JointModel m = nv::learn_joint(x, z, o);
  EXPECT_EQ(m.rank, 2.0);
  Eigen::MatrixXd za(2, 1);
  za << 1.0, 0.0;
  EXPECT_NEAR(nv::score(m, Eigen::VectorXd::Constant(1, 5.5), za), 8.0 / 3.0, 1e-12);
  // One crossing at z = 1 with x = 5 + 1.5: r = 1.5, score = 1.5^2 / 3.
  EXPECT_NEAR(nv::score(m, Eigen::VectorXd::Constant(1, 6.5), za.topRows(1)), 0.75, 1e-12);
  // Five crossings are too few for order 1 in one covariate (2 terms + 3).
  EXPECT_THROW(nv::learn_joint(x.topRows(4), z.topRows(4), o), std::invalid_argument);
}

// Order 2 in two covariates against an independent computation: least
// squares on the raw (unstandardised) monomials spans the same space, so
// the fitted residuals agree; Sigma = LW(residuals) by its definition,
// times m / (m - 6); score = n r^T Sigma^-1 r through an LU inverse.
TEST(NoveltyJoint, AgreesWithAnIndependentComputation) {
  const Eigen::Index m = 200, p = 7;
  const Eigen::MatrixXd u = normals(m, 2, 1);
  Eigen::MatrixXd z(m, 2);
  z.col(0) = 144.0 + 1.0 * u.col(0).array();
  z.col(1) = 1.0 + 0.03 * u.col(1).array();
  Eigen::MatrixXd raw(m, 6);
  for (Eigen::Index k = 0; k < m; ++k) {
    const double v = z(k, 0), w = z(k, 1);
    raw.row(k) << 1.0, v, w, v * v, v * w, w * w;
  }
  const Eigen::MatrixXd truth = normals(6, p, 2) * 0.01;
  const Eigen::MatrixXd x = raw * truth + normals(m, p, 3) * normals(p, p, 4) * 0.1;
  nv::JointOptions o;
  o.order = 2;
  const nv::JointModel model = nv::learn_joint(x, z, o);
  EXPECT_EQ(model.rank, 6.0);

  const Eigen::MatrixXd beta = raw.colPivHouseholderQr().solve(x);
  const Eigen::MatrixXd res = x - raw * beta;
  const Eigen::VectorXd r0 = res.colwise().mean().transpose();
  const Eigen::MatrixXd sigma =
      lw_by_definition(res.rowwise() - r0.transpose()) * (static_cast<double>(m) / static_cast<double>(m - 6));
  const Eigen::MatrixXd inv = sigma.fullPivLu().inverse();

  const Eigen::MatrixXd zt = z.topRows(4).array() + 0.5;  // four crossings off the training means
  Eigen::VectorXd xbar = Eigen::VectorXd::Zero(p), pred = Eigen::VectorXd::Zero(p);
  for (Eigen::Index i = 0; i < 4; ++i) {
    const double v = zt(i, 0), w = zt(i, 1);
    Eigen::VectorXd d(6);
    d << 1.0, v, w, v * v, v * w, w * w;
    pred += beta.transpose() * d / 4.0;
    xbar += (truth.transpose() * d + 0.2 * Eigen::VectorXd::LinSpaced(p, -1.0, 1.0)) / 4.0;
  }
  const Eigen::VectorXd r = xbar - pred - r0;
  const double expected = 4.0 * r.dot(inv * r);
  EXPECT_GT(expected, 1.0);
  EXPECT_NEAR(nv::score(model, xbar, zt), expected, 1e-8 * expected);
}

// Ledoit-Wolf on standardised features: Sigma = D^1/2 LW(Y D^-1/2) D^1/2,
// computed here by its definition, for the plain Mahalanobis detector.
TEST(NoveltyJoint, DiagonalShrinkageAgreesWithItsDefinition) {
  const Eigen::Index m = 30, p = 6;
  Eigen::MatrixXd x = normals(m, p, 5) * normals(p, p, 6);
  x.col(2) *= 1e-3;  // scales far apart: the identity target would flatten them
  x.col(4) *= 1e2;
  nv::MahalanobisOptions o;
  o.shrinkage = nv::Shrinkage::diagonal;
  const nv::MahalanobisModel model = nv::learn_mahalanobis(x, o);
  const Eigen::VectorXd mean = x.colwise().mean().transpose();
  const Eigen::MatrixXd y = x.rowwise() - mean.transpose();
  const Eigen::VectorXd sd = (y.colwise().squaredNorm().transpose() / static_cast<double>(m)).cwiseSqrt();
  const Eigen::MatrixXd c = lw_by_definition(y * sd.cwiseInverse().asDiagonal());
  const Eigen::MatrixXd sigma = sd.asDiagonal() * c * sd.asDiagonal();
  const Eigen::MatrixXd inv = sigma.fullPivLu().inverse();
  for (int t = 0; t < 3; ++t) {
    const Eigen::VectorXd v = x.row(t).transpose() + sd * (0.5 + t);
    const Eigen::VectorXd d = v - mean;
    const double expected = d.dot(inv * d);
    EXPECT_NEAR(nv::score(model, v), expected, 1e-9 * expected);
  }
  // `none` is the sample covariance itself (on features of one scale, so
  // that two inversions agree to about cond(S) x eps).
  o.shrinkage = nv::Shrinkage::none;
  const Eigen::MatrixXd x1 = normals(m, p, 5) * normals(p, p, 6);
  const nv::MahalanobisModel plain = nv::learn_mahalanobis(x1, o);
  const Eigen::VectorXd mean1 = x1.colwise().mean().transpose();
  const Eigen::MatrixXd y1 = x1.rowwise() - mean1.transpose();
  const Eigen::MatrixXd s = y1.transpose() * y1 / static_cast<double>(m);
  const Eigen::VectorXd ev = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(s).eigenvalues();
  const double tol = 100.0 * (ev[p - 1] / ev[0]) * 2.2e-16;
  ASSERT_LT(tol, 1e-8);
  const Eigen::VectorXd v = x1.row(0).transpose() + Eigen::VectorXd::Ones(p);
  const Eigen::VectorXd d = v - mean1;
  const double expected = d.dot(s.fullPivLu().inverse() * d);
  EXPECT_NEAR(nv::score(plain, v), expected, tol * expected);
}

// A coefficient at rounding level (the Eq. 7 DCT's last one) is refused by
// `diagonal` rather than blown up to unit variance; `identity` keeps it
// harmless (its variance is lifted to rho mu) and `none` refuses the
// near-singular covariance.
TEST(NoveltyJoint, RefusesToStandardiseRoundingResidue) {
  Eigen::MatrixXd x = normals(50, 4, 8);
  x.col(3) = normals(50, 1, 9) * 1e-15;
  nv::MahalanobisOptions o;
  o.shrinkage = nv::Shrinkage::diagonal;
  try {
    (void)nv::learn_mahalanobis(x, o);
    FAIL() << "a rounding-level coefficient was standardised";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("feature 3"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("rounding level"), std::string::npos) << e.what();
  }
  o.shrinkage = nv::Shrinkage::none;
  EXPECT_THROW(nv::learn_mahalanobis(x, o), std::invalid_argument);
  o.shrinkage = nv::Shrinkage::identity;
  const nv::MahalanobisModel model = nv::learn_mahalanobis(x, o);
  Eigen::VectorXd v = x.colwise().mean().transpose();
  v[3] += 1e-13;  // a hundred times its scatter, but rounding all the same
  EXPECT_LT(nv::score(model, v), 1e-20);
}

// Why Sigma / n: healthy assessments of n independent crossings drawn from
// the model score like chi-square with p degrees of freedom (mean p) at
// every n; without the / n (or with group means) the mean would fall as 1/n.
TEST(NoveltyJoint, HealthyScoreDoesNotDependOnN) {
  const Eigen::Index N = 4000, p = 5;
  const Eigen::MatrixXd mix = normals(p, p, 10) + 2.0 * Eigen::MatrixXd::Identity(p, p);
  const Eigen::VectorXd slope = Eigen::VectorXd::LinSpaced(p, -0.5, 0.5);
  auto crossing = [&](const Eigen::MatrixXd& e, const Eigen::MatrixXd& u, Eigen::MatrixXd& x, Eigen::MatrixXd& z) {
    z = u.array() + 144.0;
    x = e * mix;
    x += z.col(0) * slope.transpose();
  };
  Eigen::MatrixXd x, z;
  crossing(normals(N, p, 11), normals(N, 1, 12), x, z);
  nv::JointOptions o;
  o.residual.shrinkage = nv::Shrinkage::none;
  const nv::JointModel model = nv::learn_joint(x, z, o);
  for (const Eigen::Index n : {1, 16}) {
    const Eigen::Index A = 400;
    Eigen::MatrixXd xt, zt;
    crossing(normals(A * n, p, 13 + n), normals(A * n, 1, 14 + n), xt, zt);
    double sum = 0.0;
    for (Eigen::Index a = 0; a < A; ++a) {
      const Eigen::VectorXd mean = xt.middleRows(a * n, n).colwise().mean().transpose();
      sum += nv::score(model, mean, zt.middleRows(a * n, n));
    }
    // mean of 400 chi-square(5): sd sqrt(10 / 400) = 0.16; 5 sd = 0.8
    EXPECT_NEAR(sum / static_cast<double>(A), static_cast<double>(p), 0.8) << "n = " << n;
  }
}
