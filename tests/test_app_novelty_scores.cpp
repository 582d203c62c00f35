// The engine's score learner is stats/novelty's detectors, and the study's
// minimum training-vector counts are the detectors' own (the montecarlo
// layer cannot include stats, so they are written twice and checked here).
#include "apps/study/novelty_scores.hpp"
#include "stats/novelty.hpp"

#include <gtest/gtest.h>

namespace mc = driveby::montecarlo;
namespace nv = driveby::stats::novelty;

TEST(NoveltyScores, MinimumVectorsMatchTheDetectors) {
  auto need = [](mc::ScoreKind k) {
    mc::Scores s;
    s.kinds = {k};
    return s.min_vectors();
  };
  EXPECT_EQ(need(mc::ScoreKind::mahalanobis), nv::kMinMahalanobisVectors);
  EXPECT_EQ(need(mc::ScoreKind::pca), nv::kMinPcaVectors);
  EXPECT_EQ(need(mc::ScoreKind::regressed), nv::min_regression_vectors(2));
  mc::Scores all;
  all.kinds = {mc::ScoreKind::mahalanobis, mc::ScoreKind::pca, mc::ScoreKind::regressed};
  EXPECT_EQ(all.min_vectors(), nv::min_regression_vectors(2));
  // One vector fewer than the minimum is refused by the detector itself.
  const Eigen::MatrixXd x = Eigen::MatrixXd::Random(static_cast<Eigen::Index>(need(mc::ScoreKind::regressed)) - 1, 3);
  const Eigen::MatrixXd z = Eigen::MatrixXd::Random(x.rows(), 2);
  EXPECT_THROW(nv::learn_regressed(x, z), std::invalid_argument);
}

TEST(NoveltyScores, LearnerScoresLikeTheDetectors) {
  const Eigen::MatrixXd x = Eigen::MatrixXd::Random(12, 4);
  Eigen::MatrixXd z(12, 2);
  for (int k = 0; k < 12; ++k) z.row(k) << 144.0 + 0.1 * k, 1.0 + 0.01 * (k % 3);
  mc::Scores s;
  s.pca_variance = 0.8;
  const mc::ScoreLearner learn = driveby::app::novelty_learner();
  const Eigen::VectorXd v = Eigen::VectorXd::Constant(4, 0.3);
  const Eigen::Vector2d c(144.5, 1.01);
  EXPECT_EQ(learn(mc::ScoreKind::mahalanobis, x, z, s)->score(v, c), nv::score(nv::learn_mahalanobis(x), v));
  EXPECT_EQ(learn(mc::ScoreKind::pca, x, z, s)->score(v, c), nv::score(nv::learn_pca(x, nv::PcaOptions{0.8}), v));
  EXPECT_EQ(learn(mc::ScoreKind::regressed, x, z, s)->score(v, c), nv::score(nv::learn_regressed(x, z), v, c));
  EXPECT_THROW(learn(mc::ScoreKind::mahalanobis, x.topRows(2), z.topRows(2), s), std::invalid_argument);
}
