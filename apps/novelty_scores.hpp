#pragma once
// The engine's score learner (montecarlo::ScoreLearner) from the detectors
// of stats/novelty: the montecarlo layer does not depend on stats, so the
// command line joins the two.
#include "montecarlo/engine.hpp"

namespace driveby::app {

/// Learns mahalanobis (Ledoit-Wolf), pca (study.scores.pca_variance) or
/// regressed (speed and measured payload as covariates) from one frame's
/// training vectors.
montecarlo::ScoreLearner novelty_learner();

}  // namespace driveby::app
