#pragma once
// The engine's score learner (montecarlo::ScoreLearner) from the detectors
// of stats/novelty: the montecarlo layer does not depend on stats, so the
// command line joins the two.
#include "montecarlo/engine.hpp"
#include "stats/novelty.hpp"

namespace driveby::app {

/// Learns mahalanobis (Ledoit-Wolf), pca (study.scores.pca_variance) or
/// regressed (speed and measured payload as covariates) from one frame's
/// training vectors.
montecarlo::ScoreLearner novelty_learner();
/// Learns joint (stats/novelty learn_joint, study.scores.joint_order) from
/// one row per training crossing.
montecarlo::JointLearner joint_learner();
/// The Mahalanobis options of every Mahalanobis-type score (study.scores.shrinkage).
stats::novelty::MahalanobisOptions mahalanobis_options(const montecarlo::Scores& scores);

}  // namespace driveby::app
