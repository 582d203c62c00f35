// The Monte Carlo engine's structure cache: every (damage, EI) key is
// factorised once, however many threads ask for it at the same time; and an
// exception thrown by the sink or a stage stops the run and reaches the
// caller, with the other threads' work finished safely.
#include "montecarlo/engine.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>

namespace mc = driveby::montecarlo;

namespace {

/// One car on the bare bridge, flat track (cheap crossings), healthy and one
/// damage case, the baseline reference at several speeds: the baselines of
/// all speeds share one structure and are requested together at the start.
mc::Study small_study() {
  mc::Study st;
  st.seed = 11;
  st.samples = 2;
  st.model.vehicle.model = driveby::vtbi::VehicleModel::car10;
  st.model.vehicle.cars = 1;
  st.model.track.model = driveby::vtbi::TrackModel::none;
  st.speeds_kmh = {140, 150, 160, 170, 180, 190};
  st.track_classes = {mc::TrackClass::none};
  st.damage = {{"healthy", {}, {}, {}}, {"d25", {{22.5, 1.2, 0.25}}, {}, {}}};
  st.features.noise = 0.0;
  return st;
}

/// The keys the engine groups crossings by, from the draws themselves.
std::size_t distinct_structures(const mc::Study& st) {
  std::set<std::pair<int, double>> keys;
  auto add = [&](const mc::CrossingDraw& d) { keys.insert({d.damage, d.ei_factor}); };
  if (st.reference == mc::ReferenceMode::baseline)
    for (std::size_t v = 0; v < st.speeds_kmh.size(); ++v)
      for (std::size_t t = 0; t < st.track_classes.size(); ++t) add(mc::baseline_reference(st, v, t));
  for (std::uint64_t g = 0; g < mc::total_samples(st); ++g) {
    const mc::SampleDraw d = mc::draw_sample(st, g / st.samples, g % st.samples);
    add(d.test);
    if (!d.baseline) add(d.reference);
  }
  return keys.size();
}

}  // namespace

TEST(MontecarloEngine, EachStructureIsFactorisedOnceWhateverTheThreads) {
  for (mc::ReferenceMode mode : {mc::ReferenceMode::baseline, mc::ReferenceMode::fresh}) {
    mc::Study st = small_study();
    st.reference = mode;
    const std::size_t keys = distinct_structures(st);
    ASSERT_GE(keys, 2u);
    // One lane per batch on two threads: many batches of one key start
    // together, the case where both threads could miss the cache.
    for (int repeat = 0; repeat < 2; ++repeat) {
      mc::EngineOptions opt;
      opt.threads = 2;
      opt.lanes = 1;
      std::uint64_t committed = 0, failed = 0;
      const mc::EngineSummary sum = mc::run_study(st, opt, [&](std::span<const mc::SampleResult> rs) {
        for (const auto& r : rs) failed += r.ok ? 0 : 1;
        committed += rs.size();
      });
      EXPECT_EQ(committed, mc::total_samples(st));
      EXPECT_EQ(failed, 0u);
      EXPECT_EQ(sum.structures_factorised, keys) << "reference mode " << static_cast<int>(mode) << ", run " << repeat;
    }
  }
}

namespace {

/// Enough chunks (one lane, 2 samples a chunk) that the other thread is
/// integrating crossings when the sink or a stage throws.
mc::Study busy_study() {
  mc::Study st = small_study();
  st.speeds_kmh = {144};
  st.samples = 24;
  st.features.noise = 0.02;
  return st;
}

/// Not a std::exception: the engine takes those as the sample's failure
/// (ok = 0 with the message), so this one leaves the stage.
struct StageBroke {
  int at = 0;
};

/// A detector whose score throws after its first 40 frames.
struct ThrowingScorer final : mc::FrameScorer {
  ThrowingScorer(std::atomic<int>* calls, int after) : calls_(calls), after_(after) {}
  double score(const Eigen::Ref<const Eigen::VectorXd>&, const Eigen::Ref<const Eigen::VectorXd>&) const override {
    if (const int n = calls_->fetch_add(1); n >= after_) throw StageBroke{n};
    return 1.0;
  }
  std::atomic<int>* calls_;
  int after_;
};

}  // namespace

// The sink throws at its third chunk: the exception reaches the caller as
// itself, no chunk is committed after it, and no thread crashes (the engine
// used to let TBB cancel the nested crossing batches mid-run: a segfault in
// FastCrossingBatch::run_impl on the other thread).
TEST(MontecarloEngine, AnExceptionFromTheSinkReachesTheCaller) {
  const mc::Study st = busy_study();
  for (int repeat = 0; repeat < 6; ++repeat) {  // on the old engine about 2 runs in 3 crashed
    mc::EngineOptions opt;
    opt.threads = 2;
    opt.lanes = 1;
    int calls = 0;
    std::uint64_t after = 0;
    try {
      mc::run_study(st, opt, [&](std::span<const mc::SampleResult> rs) {
        if (calls > 2) after += rs.size();
        if (++calls == 3) throw std::runtime_error("sink broke at chunk 3");
      });
      ADD_FAILURE() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()), "sink broke at chunk 3");
    }
    EXPECT_EQ(calls, 3) << "the sink was called after it threw";
    EXPECT_EQ(after, 0u);
  }
  // The progress callback runs in the sink's stage (a Python hook can raise there).
  mc::EngineOptions opt;
  opt.threads = 2;
  opt.lanes = 1;
  int reports = 0;
  opt.progress = [&](const mc::Progress&) {
    if (++reports == 2) throw std::logic_error("progress broke");
  };
  EXPECT_THROW(mc::run_study(st, opt, [](std::span<const mc::SampleResult>) {}), std::logic_error);
  EXPECT_EQ(reports, 2);
}

// A stage throws (the parallel stage, through a detector's score): the run
// stops, the exception reaches the caller, and every chunk committed before
// it is whole and in order.
TEST(MontecarloEngine, AnExceptionFromAStageReachesTheCaller) {
  mc::Study st = busy_study();
  st.scores.kinds = {mc::ScoreKind::mahalanobis};
  st.scores.training_crossings = 8;
  for (int after : {6, 30, 60, 90, 120, 150}) {  // frames scored before the throw: 6 a sample
    std::atomic<int> scored{0};
    mc::EngineOptions opt;
    opt.threads = 2;
    opt.lanes = 1;
    opt.learner = [&](mc::ScoreKind, const Eigen::MatrixXd&, const Eigen::MatrixXd&, const mc::Scores&) {
      return std::unique_ptr<const mc::FrameScorer>(std::make_unique<ThrowingScorer>(&scored, after));
    };
    std::uint64_t next = 0;
    bool in_order = true;
    try {
      mc::run_study(st, opt, [&](std::span<const mc::SampleResult> rs) {
        for (const auto& r : rs) in_order = in_order && r.index == next++;
      });
      ADD_FAILURE() << "no exception";
    } catch (const StageBroke& e) {
      EXPECT_GE(e.at, after);
    }
    EXPECT_TRUE(in_order);
    EXPECT_LE(next * 6, static_cast<std::uint64_t>(after)) << "a chunk scored after the throw was committed";
  }
}
