#pragma once
// Internal to the engine (engine.cpp), not part of its interface
// (engine.hpp): the reference coefficients, the detectors' training, and
// the assessment of a sample (its DIs and scores) from simulated crossings.
#include "montecarlo/crossing_context.hpp"
#include "montecarlo/engine.hpp"

#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace driveby::montecarlo::detail {

/// Reference coefficients of one variant: the mean over a reference set.
struct Reference {
  bool ok = true;
  std::string message;
  std::vector<Eigen::MatrixXd> coefficients;  // per variant
};

Reference make_reference(const Study& st, const Context& ctx, std::span<const Crossing> refs);

/// The detectors of one (variant, n, speed, track class): per score kind,
/// per frame; a whole-assessment kind (joint) has no frame models but the
/// one detector of its (variant, speed, track class), shared by every n.
struct Trained {
  bool ok = true;
  std::string message;
  std::vector<std::vector<std::unique_ptr<const FrameScorer>>> models;  // [kind][frame]
  std::shared_ptr<const AssessmentScorer> joint;
};

/// Learns the detectors of variant v at n from the kept training crossings
/// of one (speed, track class): training vector i is the mean of crossings
/// [i n, (i + 1) n) of `set` (a group with a failed crossing is left out).
Trained train(const Study& st, const Context& ctx, const ScoreLearner& learner, std::span<const Crossing* const> set,
              std::size_t v, std::uint64_t n);

/// The joint detector of variant v from every kept training crossing on its
/// own (failed ones left out): one frame-major row each.
Trained train_joint(const Study& st, const JointLearner& learner, std::span<const Crossing* const> set,
                    std::size_t v);

/// One DI per frame for every (variant, n) from the sample's first n test
/// crossings (nested: one running sum per variant); with [scores], every
/// score beside it from `trained` (this sample's (speed, track class), by
/// variant x n index).
SampleResult assess(const Study& st, const Context& ctx, std::uint64_t index, const SampleDraw& d,
                    const Reference& ref, std::span<const Crossing> tests, const Trained* trained = nullptr,
                    std::atomic<std::int64_t>* scoring_ns = nullptr, bool keep_crossing_mfcc = false);

}  // namespace driveby::montecarlo::detail
