#include "montecarlo/engine.hpp"

#include "kernels/common/format.hpp"
#include "kernels/cuda/crossing_runner.hpp"
#include "kernels/signal/feature_pipeline.hpp"
#include "kernels/vtbi/crossing.hpp"
#include "kernels/vtbi/crossing_framing.hpp"
#include "kernels/vtbi/fast_solver.hpp"
#include "kernels/vtbi/system.hpp"

#include <tbb/collaborative_call_once.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <exception>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <tuple>

namespace driveby::montecarlo {

namespace {

using Clock = std::chrono::steady_clock;

/// One crossing to integrate and what is kept of it: per feature variant,
/// the MFCC of its channel (F x K), or its mel filter energies (F x M) for
/// an energy average.
struct Crossing {
  CrossingDraw draw;
  Role role = Role::test;
  bool ok = false;
  std::string message;
  std::vector<Eigen::MatrixXd> features;        // per variant
  std::vector<std::vector<double>> position;    // per variant, F
  std::vector<std::size_t> window;              // per variant: samples per frame
};

/// Crossings with equal keys share the track-bridge system (FastCrossingBatch).
/// A sample of a random damage case has a structure of its own: its
/// (scenario, sample) are part of its key (0 for every other structure).
struct StructureKey {
  int damage = -1;
  double ei = 1.0;
  std::uint64_t scenario = 0, sample = 0;
  auto tie() const { return std::tie(damage, ei, scenario, sample); }
  bool operator<(const StructureKey& o) const { return tie() < o.tie(); }
  bool operator==(const StructureKey& o) const { return tie() == o.tie(); }
};

bool random_case(const Study& st, const CrossingDraw& d) {
  return d.damage >= 0 && st.damage[static_cast<std::size_t>(d.damage)].random();
}

/// The structure a crossing's own system is: its sample's for random damage.
StructureKey own_key(const Study& st, const CrossingDraw& d) {
  StructureKey k{d.damage, d.ei_factor};
  if (random_case(st, d)) {
    k.scenario = d.damage_state.scenario;
    k.sample = d.damage_state.sample;
  }
  return k;
}

/// The batch group of a crossing: crossings of random damage cases ride on
/// the healthy structure of their EI factor (lanes that differ from it in
/// bridge damage only), every other crossing on its own structure.
StructureKey group_key(const Study& st, const CrossingDraw& d) {
  return random_case(st, d) ? StructureKey{-1, d.ei_factor} : StructureKey{d.damage, d.ei_factor};
}

/// The first exception of the tasks it guards. An exception that reaches TBB
/// cancels the group it escapes from and every algorithm nested in that
/// group's tasks: a parallel_for then skips the iterations not yet started,
/// and a crossing batch running on another thread went on with lanes never
/// set up (a segfault in FastCrossingBatch::run_impl). So none reaches TBB:
/// the first is kept, the caller schedules no more work, the work in flight
/// ends normally, and the exception is rethrown once every task is done.
class FirstFailure {
 public:
  template <class F>
  void guard(F&& f) noexcept {
    try {
      f();
    } catch (...) {
      std::lock_guard lock(mu_);
      if (!first_) first_ = std::current_exception();
      failed_.store(true);
    }
  }
  bool failed() const { return failed_.load(); }
  void rethrow() const {
    if (first_) std::rethrow_exception(first_);
  }

 private:
  std::mutex mu_;
  std::exception_ptr first_;
  std::atomic<bool> failed_{false};
};

struct Structure {
  explicit Structure(const vtbi::ModelParams& m) : system(m) {}
  vtbi::System system;
  std::unique_ptr<vtbi::FastCrossingBatch> batch;
  std::unique_ptr<vtbi::CrossingRunner> runner;  // batch's time loop on the CPU or the GPU
};

/// A cache slot: its mutex serialises the one build of the structure.
struct CacheEntry {
  std::mutex build_mu;
  std::shared_ptr<Structure> structure;
};

class Context {
 public:
  Context(const Study& st, std::size_t lanes, vtbi::Device device)
      : st_(st), lanes_(lanes), device_(device), x_end_(profile_end(st)), variants_(feature_variants(st)) {
    for (const auto& v : variants_) pipelines_.emplace_back(1.0 / st.newmark.dt, v.options);
  }

  const std::vector<FeatureVariant>& variants() const { return variants_; }
  const signal::FeaturePipeline& pipeline(std::size_t v) const { return pipelines_[v]; }

  /// Groups the crossings by structure, splits the groups into lane batches
  /// and runs the batches as parallel tasks.
  void run(std::vector<Crossing*>& all, const std::function<bool()>& stopped = {}) {
    std::vector<std::pair<StructureKey, std::vector<Crossing*>>> groups;
    for (Crossing* c : all) {
      const StructureKey k = group_key(st_, c->draw);
      auto it = std::find_if(groups.begin(), groups.end(), [&](const auto& g) { return g.first == k; });
      if (it == groups.end()) groups.push_back({k, {c}});
      else it->second.push_back(c);
    }
    std::vector<std::pair<StructureKey, std::vector<Crossing*>>> batches;
    for (auto& [k, cs] : groups)
      for (std::size_t i = 0; i < cs.size(); i += lanes_)
        batches.push_back({k, std::vector<Crossing*>(cs.begin() + static_cast<std::ptrdiff_t>(i),
                                                     cs.begin() + static_cast<std::ptrdiff_t>(std::min(cs.size(), i + lanes_)))});
    tbb::task_group tg;
    FirstFailure failure;
    for (auto& b : batches)
      tg.run([this, &b, &stopped, &failure] {
        failure.guard([&] {
          if (failure.failed()) fail_all(b.second, "not run: another batch threw");
          else if (stopped && stopped()) fail_all(b.second, "stopped before it ran");
          else run_batch(b.first, b.second);
        });
      });
    tg.wait();
    failure.rethrow();
  }

  std::uint64_t crossings() const { return crossings_.load(); }
  std::size_t factorised() const { return factorised_.load(); }

 private:
  /// The factorised structure of `key`, built by the first caller; callers
  /// that arrive meanwhile wait for it rather than factorising it again.
  std::shared_ptr<Structure> structure(const StructureKey& key, const CrossingDraw& d) {
    std::shared_ptr<CacheEntry> entry;
    {
      std::lock_guard lock(cache_mu_);
      auto [it, inserted] = cache_.try_emplace(key);
      if (inserted) {
        it->second = std::make_shared<CacheEntry>();
        order_.push_back(key);
        while (order_.size() > kCacheSize) {  // in-use entries stay alive through their shared_ptr
          cache_.erase(order_.front());
          order_.pop_front();
        }
      }
      entry = it->second;
    }
    std::lock_guard build(entry->build_mu);
    if (!entry->structure) {  // a build that threw leaves it empty: the next caller tries again
      vtbi::ModelParams m = crossing_model(st_, d);
      if (key.damage < 0) m.bridge.damage.clear();  // a group of random damage lanes: the healthy structure
      auto s = std::make_shared<Structure>(m);
      s->batch = std::make_unique<vtbi::FastCrossingBatch>(s->system, st_.newmark);
      s->runner = std::make_unique<vtbi::CrossingRunner>(device_, *s->batch);
      entry->structure = std::move(s);
      factorised_.fetch_add(1);
    }
    return entry->structure;
  }

  void fail_all(std::vector<Crossing*>& cs, const std::string& why) {
    for (Crossing* c : cs) {
      c->ok = false;
      c->message = why;
    }
  }

  void run_batch(const StructureKey& key, std::vector<Crossing*>& cs) {
    std::shared_ptr<Structure> s;
    try {
      s = structure(key, cs.front()->draw);
    } catch (const std::exception& e) {
      fail_all(cs, std::string("structure: ") + e.what());
      return;
    }
    if (!s->batch->status().ok) {
      fail_all(cs, "factorisation: " + s->batch->status().message);
      return;
    }
    // Each crossing's model and track profile, built at once (a few ms each;
    // a GPU batch has thousands); a crossing whose model fails is left out.
    std::vector<std::unique_ptr<vtbi::System>> built(cs.size());
    std::vector<std::optional<irregularity::Profile>> drawn(cs.size());
    tbb::parallel_for(std::size_t{0}, cs.size(), [&](std::size_t i) {
      Crossing* c = cs[i];
      try {
        built[i] = std::make_unique<vtbi::System>(crossing_model(st_, c->draw));
        drawn[i] = crossing_profile(st_, c->draw, x_end_);
      } catch (const std::exception& e) {
        built[i].reset();
        c->ok = false;
        c->message = std::string("model: ") + e.what();
      }
    });
    std::vector<std::unique_ptr<vtbi::System>> systems;
    std::vector<irregularity::Profile> profiles;
    std::vector<Crossing*> lanes;
    systems.reserve(cs.size());
    profiles.reserve(cs.size());
    for (std::size_t i = 0; i < cs.size(); ++i)
      if (built[i] && drawn[i]) {
        systems.push_back(std::move(built[i]));
        profiles.push_back(std::move(*drawn[i]));
        lanes.push_back(cs[i]);
      }
    if (lanes.empty()) return;
    // Lanes the group's batch does not take run on their own structure's.
    std::vector<std::pair<std::shared_ptr<Structure>, std::vector<std::size_t>>> parts;
    for (std::size_t i = 0; i < lanes.size(); ++i) {
      std::shared_ptr<Structure> own;
      try {
        own = lane_structure(s, *systems[i], lanes[i]->draw);
      } catch (const std::exception& e) {
        lanes[i]->ok = false;
        lanes[i]->message = std::string("structure: ") + e.what();
        continue;
      }
      auto it = std::find_if(parts.begin(), parts.end(), [&](const auto& p) { return p.first == own; });
      if (it == parts.end()) parts.push_back({own, {i}});
      else it->second.push_back(i);
    }
    for (auto& [structure, idx] : parts) {
      std::vector<Crossing*> part_lanes;
      std::vector<vtbi::System*> part_systems;
      std::vector<irregularity::Profile*> part_profiles;
      for (std::size_t i : idx) {
        part_lanes.push_back(lanes[i]);
        part_systems.push_back(systems[i].get());
        part_profiles.push_back(&profiles[i]);
      }
      run_lanes(*structure, part_lanes, part_systems, part_profiles);
    }
  }

  /// The structure whose batch runs a lane of the group structure `group`:
  /// `group` itself when its batch takes the lane (the same system, or one
  /// that differs in bridge damage only, brought in as an update), else the
  /// lane's own, factorised for it (and cached for the sample's other
  /// crossings).
  std::shared_ptr<Structure> lane_structure(const std::shared_ptr<Structure>& group, const vtbi::System& lane,
                                            const CrossingDraw& d) {
    if (group->batch->accepts(lane)) return group;
    return structure(own_key(st_, d), d);
  }

  void run_lanes(const Structure& s, std::vector<Crossing*>& lanes, const std::vector<vtbi::System*>& systems,
                 const std::vector<irregularity::Profile*>& profiles) {
    if (!s.batch->status().ok) {
      fail_all(lanes, "factorisation: " + s.batch->status().message);
      return;
    }
    std::vector<const vtbi::System*> sp(systems.begin(), systems.end());
    std::vector<const irregularity::Profile*> pp(profiles.begin(), profiles.end());
    vtbi::CrossingOptions options;
    options.newmark = st_.newmark;
    options.for_each_lane = [](std::size_t n, const std::function<void(std::size_t)>& body) {
      tbb::parallel_for(std::size_t{0}, n, body);
    };
    std::vector<vtbi::CrossingResult> results;
    try {
      results = s.runner->run(sp, pp, options);
    } catch (const std::exception& e) {
      fail_all(lanes, std::string("solver: ") + e.what());
      return;
    }
    crossings_.fetch_add(lanes.size());
    // A GPU batch holds thousands of crossings: their features in parallel.
    tbb::parallel_for(std::size_t{0}, lanes.size(), [&](std::size_t i) {
      Crossing& c = *lanes[i];
      if (!results[i].status.ok) {
        c.ok = false;
        c.message = "solver: " + results[i].status.message;
        return;
      }
      try {
        features(*sp[i], results[i].record, c);
        c.ok = true;
      } catch (const std::exception& e) {
        c.ok = false;
        c.message = std::string("features: ") + e.what();
      }
    });
  }

  /// Every variant from the one record: a variant reading the same channel
  /// with the same pairing sees the same noise draws (paired comparison).
  void features(const vtbi::System& sys, const vtbi::CrossingRecord& rec, Crossing& c) {
    const std::size_t V = variants_.size();
    c.features.resize(V);
    c.position.resize(V);
    c.window.resize(V);
    signal::FeatureWorkspace ws;
    std::vector<double> a;
    std::string channel;
    for (std::size_t v = 0; v < V; ++v) {
      const FeatureVariant& fv = variants_[v];
      const std::string column = vtbi::car_channel(fv.options.channel, fv.options.car, sys.params().vehicle.instrumented_car);
      if (v == 0 || channel != column) {
        a = rec.column(column);
        channel = column;
      }
      const signal::FeaturePipeline& p = pipelines_[v];
      const auto bf = vtbi::crossing_framing(sys, p.fs(), a.size(), fv.options.bridge_framing(), fv.options.car);
      const bool paired = c.role == Role::test && fv.noise_pairing == NoisePairing::identical;
      const random::StreamId& noise = paired ? c.draw.paired_noise : c.draw.noise;
      if (st_.assessment.average == AverageKind::energy)
        p.compute_energies(a, bf.framing, noise, ws, c.features[v]);
      else
        p.compute(a, bf.framing, noise, ws, c.features[v]);
      c.position[v] = bf.position;
      c.window[v] = bf.framing.window;
    }
  }

  static constexpr std::size_t kCacheSize = 16;
  const Study& st_;
  std::size_t lanes_;
  vtbi::Device device_;
  double x_end_;
  std::mutex cache_mu_;
  std::map<StructureKey, std::shared_ptr<CacheEntry>> cache_;
  std::deque<StructureKey> order_;
  std::vector<FeatureVariant> variants_;
  std::vector<signal::FeaturePipeline> pipelines_;  // per variant; one extractor per window length, shared by all threads
  std::atomic<std::uint64_t> crossings_{0};
  std::atomic<std::size_t> factorised_{0};
};

/// The mean of crossings' features of one variant (summed in crossing
/// order, so the result does not depend on scheduling), turned into MFCC for
/// an energy average. A mean of one crossing is that crossing's features.
class Mean {
 public:
  void add(const Crossing& c, std::size_t v) {
    if (count_ == 0) {
      sum_ = c.features[v];
      window_ = c.window[v];
    } else {
      sum_ += c.features[v];
    }
    ++count_;
  }
  std::size_t count() const { return count_; }
  /// Coefficients of the mean so far.
  /// (The cepstral transform depends on the bank's size only, so the first
  /// crossing's window picks the extractor even when speeds differ.)
  void coefficients(const Study& st, const signal::FeaturePipeline& p, Eigen::MatrixXd& out) const {
    if (count_ == 1 && st.assessment.average == AverageKind::mfcc) {
      out = sum_;
      return;
    }
    mean_ = sum_ / static_cast<double>(count_);
    if (st.assessment.average == AverageKind::energy) {
      signal::FeatureWorkspace ws;
      p.cepstrum(window_, mean_, ws, out);
    } else {
      out = mean_;
    }
  }

 private:
  Eigen::MatrixXd sum_;
  mutable Eigen::MatrixXd mean_;
  std::size_t count_ = 0, window_ = 0;
};

/// Reference coefficients of one variant: the mean over a reference set.
struct Reference {
  bool ok = true;
  std::string message;
  std::vector<Eigen::MatrixXd> coefficients;  // per variant
};

Reference make_reference(const Study& st, const Context& ctx, std::span<const Crossing> refs) {
  Reference r;
  for (std::size_t j = 0; j < refs.size(); ++j)
    if (!refs[j].ok) {
      r.ok = false;
      r.message = (refs.size() > 1 ? "reference crossing " + std::to_string(j) + ": " : "reference crossing: ") +
                  refs[j].message;
      return r;
    }
  const std::size_t V = ctx.variants().size();
  r.coefficients.resize(V);
  try {
    for (std::size_t v = 0; v < V; ++v) {
      Mean m;
      for (const Crossing& c : refs) m.add(c, v);
      m.coefficients(st, ctx.pipeline(v), r.coefficients[v]);
    }
  } catch (const std::exception& e) {
    r.ok = false;
    r.message = std::string("reference: ") + e.what();
  }
  return r;
}

/// The detectors of one (variant, n, speed, track class): per score kind,
/// per frame; a whole-assessment kind (joint) has no frame models but the
/// one detector of its (variant, speed, track class), shared by every n.
struct Trained {
  bool ok = true;
  std::string message;
  std::vector<std::vector<std::unique_ptr<const FrameScorer>>> models;  // [kind][frame]
  std::shared_ptr<const AssessmentScorer> joint;
};

/// Covariates of one crossing: speed (km/h) and measured payload.
Eigen::Vector2d covariates(const Crossing& c) { return {c.draw.speed_kmh, c.draw.measured_payload}; }

/// Mean covariates of an assessment's crossings, summed in crossing order.
Eigen::Vector2d covariates(std::span<const Crossing* const> cs) {
  Eigen::Vector2d z = Eigen::Vector2d::Zero();
  for (const Crossing* c : cs) z += covariates(*c);
  return z / static_cast<double>(cs.size());
}

/// An F x K coefficient matrix as one frame-major vector (index j K + k).
void flatten(const Eigen::MatrixXd& m, Eigen::Ref<Eigen::VectorXd, 0, Eigen::InnerStride<>> out) {
  for (Eigen::Index j = 0; j < m.rows(); ++j)
    for (Eigen::Index k = 0; k < m.cols(); ++k) out[j * m.cols() + k] = m(j, k);
}

/// Learns the detectors of variant v at n from the kept training crossings
/// of one (speed, track class): training vector i is the mean of crossings
/// [i n, (i + 1) n) of `set` (a group with a failed crossing is left out).
Trained train(const Study& st, const Context& ctx, const ScoreLearner& learner, std::span<const Crossing* const> set,
              std::size_t v, std::uint64_t n) {
  Trained t;
  if (st.scores.min_vectors() == 0) return t;  // no per-frame kind
  const std::uint64_t groups = set.size() / n;
  std::vector<Eigen::MatrixXd> vectors;
  std::vector<Eigen::Vector2d> z;
  std::string failed;
  try {
    for (std::uint64_t i = 0; i < groups; ++i) {
      const std::span<const Crossing* const> g = set.subspan(i * n, n);
      const auto bad = std::find_if(g.begin(), g.end(), [](const Crossing* c) { return !c->ok; });
      if (bad != g.end()) {
        if (failed.empty()) failed = (*bad)->message;
        continue;
      }
      Mean m;
      for (const Crossing* c : g) m.add(*c, v);
      vectors.emplace_back();
      m.coefficients(st, ctx.pipeline(v), vectors.back());
      z.push_back(covariates(g));
    }
  } catch (const std::exception& e) {
    t.ok = false;
    t.message = std::string("training: ") + e.what();
    return t;
  }
  if (vectors.size() < st.scores.min_vectors()) {
    t.ok = false;
    t.message = "training: " + std::to_string(vectors.size()) + " of " + std::to_string(groups) +
                " training vectors at n = " + std::to_string(n) + ", the scores need " +
                std::to_string(st.scores.min_vectors()) + (failed.empty() ? "" : " (a training crossing: " + failed + ")");
    return t;
  }
  const Eigen::Index F = vectors.front().rows(), K = vectors.front().cols();
  const Eigen::Index m = static_cast<Eigen::Index>(vectors.size());
  Eigen::MatrixXd zs(m, 2), x(m, K);
  for (Eigen::Index i = 0; i < m; ++i) zs.row(i) = z[static_cast<std::size_t>(i)].transpose();
  t.models.resize(st.scores.kinds.size());
  for (std::size_t k = 0; k < st.scores.kinds.size(); ++k) {
    if (!per_frame(st.scores.kinds[k])) continue;
    for (Eigen::Index j = 0; j < F; ++j) {
      for (Eigen::Index i = 0; i < m; ++i) x.row(i) = vectors[static_cast<std::size_t>(i)].row(j);
      try {
        t.models[k].push_back(learner(st.scores.kinds[k], x, zs, st.scores));
      } catch (const std::exception& e) {
        t.ok = false;
        t.message = std::string("training ") + to_string(st.scores.kinds[k]) + ", frame " + std::to_string(j) + ": " +
                    e.what();
        t.models.clear();
        return t;
      }
    }
  }
  return t;
}

/// The joint detector of variant v from every kept training crossing on its
/// own (failed ones left out): one frame-major row each.
Trained train_joint(const Study& st, const JointLearner& learner, std::span<const Crossing* const> set,
                    std::size_t v) {
  Trained t;
  std::vector<const Crossing*> ok;
  std::string failed;
  for (const Crossing* c : set) {
    if (c->ok) ok.push_back(c);
    else if (failed.empty()) failed = c->message;
  }
  if (ok.size() < st.scores.min_joint_crossings()) {
    t.ok = false;
    t.message = "training joint: " + std::to_string(ok.size()) + " of " + std::to_string(set.size()) +
                " kept training crossings succeeded, joint_order " + std::to_string(st.scores.joint_order) +
                " needs " + std::to_string(st.scores.min_joint_crossings()) +
                (failed.empty() ? "" : " (a training crossing: " + failed + ")");
    return t;
  }
  const Eigen::MatrixXd& f0 = ok.front()->features[v];
  const Eigen::Index p = f0.rows() * f0.cols();
  Eigen::MatrixXd x(static_cast<Eigen::Index>(ok.size()), p), z(x.rows(), 2);
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    // a crossing's own coefficients: its features (an mfcc average of one)
    flatten(ok[static_cast<std::size_t>(i)]->features[v], x.row(i).transpose());
    z.row(i) = covariates(*ok[static_cast<std::size_t>(i)]).transpose();
  }
  try {
    t.joint = learner(x, z, st.scores);
  } catch (const std::exception& e) {
    t.ok = false;
    t.message = std::string("training joint: ") + e.what();
  }
  return t;
}

/// Every score of one assessment (coefficients F x K of the crossings `cs`
/// it averages); false with `why` when a model is missing or a score not finite.
bool score_assessment(const Study& st, const Trained& t, const Eigen::MatrixXd& test,
                      std::span<const Crossing* const> cs, std::vector<std::vector<double>>& out, std::string& why) {
  if (!t.ok) {
    why = t.message;
    return false;
  }
  const Eigen::Vector2d z = covariates(cs);
  out.assign(st.scores.kinds.size(), std::vector<double>(static_cast<std::size_t>(test.rows())));
  for (std::size_t k = 0; k < out.size(); ++k) {
    if (!per_frame(st.scores.kinds[k])) {
      Eigen::VectorXd x(test.size());
      flatten(test, x);
      Eigen::MatrixXd zs(static_cast<Eigen::Index>(cs.size()), 2);
      for (std::size_t i = 0; i < cs.size(); ++i) zs.row(static_cast<Eigen::Index>(i)) = covariates(*cs[i]).transpose();
      const double s = t.joint->score(x, zs);
      if (!std::isfinite(s)) {
        why = std::string("score ") + to_string(st.scores.kinds[k]) + " is not finite";
        out.clear();
        return false;
      }
      std::fill(out[k].begin(), out[k].end(), s);
      continue;
    }
    for (Eigen::Index j = 0; j < test.rows(); ++j) {
      const double s = t.models[k].at(static_cast<std::size_t>(j))->score(test.row(j).transpose(), z);
      if (!std::isfinite(s)) {
        why = std::string("score ") + to_string(st.scores.kinds[k]) + " is not finite at frame " + std::to_string(j);
        out.clear();
        return false;
      }
      out[k][static_cast<std::size_t>(j)] = s;
    }
  }
  return true;
}

/// One DI per frame for every (variant, n) from the sample's first n test
/// crossings (nested: one running sum per variant); with [scores], every
/// score beside it from `trained` (this sample's (speed, track class), by
/// variant x n index).
SampleResult assess(const Study& st, const Context& ctx, std::uint64_t index, const SampleDraw& d,
                    const Reference& ref, std::span<const Crossing> tests, const Trained* trained = nullptr,
                    std::atomic<std::int64_t>* scoring_ns = nullptr, bool keep_features = false) {
  SampleResult r;
  r.index = index;
  r.draw = d;
  if (keep_features) {  // each crossing's own coefficients: a mean of one (an energy mean's cepstrum)
    const std::size_t T = tests.size();
    r.features.resize(ctx.variants().size() * T);
    r.windows.assign(r.features.size(), 0);
    for (std::size_t v = 0; v < ctx.variants().size(); ++v)
      for (std::size_t k = 0; k < T; ++k) {
        if (!tests[k].ok) continue;
        Eigen::MatrixXd& out = r.features[v * T + k];
        try {
          Mean m;
          m.add(tests[k], v);
          m.coefficients(st, ctx.pipeline(v), out);
          r.windows[v * T + k] = tests[k].window[v];
        } catch (const std::exception&) {
          out.resize(0, 0);
        }
      }
  }
  const std::vector<std::uint64_t>& ns = st.assessment.crossings;
  const std::size_t V = ctx.variants().size();
  const bool single = V == 1 && ns.size() == 1 && ns.front() == 1;
  const double grid_kmh = st.speeds_kmh[scenario(st, d.scenario).speed];
  for (std::size_t v = 0; v < V; ++v) {
    Mean m;
    std::string failed;  // the first failed test crossing fails every n that needs it
    std::vector<const Crossing*> used;  // the kept crossings averaged so far
    std::size_t k = 0;
    for (std::size_t ni = 0; ni < ns.size(); ++ni) {
      const std::uint64_t n = ns[ni];
      AssessmentResult a;
      a.variant = v;
      a.crossings = n;
      if (!ref.ok) failed = ref.message;
      for (; failed.empty() && k < n; ++k) {
        const Crossing& t = tests[k];
        // A gated-out crossing is dropped whether or not it succeeded: its
        // measured conditions are known without its record.
        if (!st.assessment.keeps(t.draw.speed_kmh, grid_kmh, t.draw.measured_payload)) continue;
        if (!t.ok) failed = (single ? "test crossing: " : "test crossing " + std::to_string(k) + ": ") + t.message;
        else {
          m.add(t, v);
          used.push_back(&t);
        }
      }
      if (!failed.empty() || used.empty()) {  // none kept so far: a larger n may keep some
        a.ok = false;
        a.message = !failed.empty() ? failed
                                    : "gates: none of the " + std::to_string(n) +
                                          " test crossings is within assessment.speed_window_kmh / payload_window";
      } else {
        try {
          Eigen::MatrixXd test;
          m.coefficients(st, ctx.pipeline(v), test);
          const Eigen::VectorXd di = signal::FeaturePipeline::damage_index(ref.coefficients[v], test);
          a.di.assign(di.data(), di.data() + di.size());
          a.position = used.front()->position[v];
          if (trained) {
            const auto t0 = Clock::now();
            std::string why;
            if (!score_assessment(st, trained[v * ns.size() + ni], test, used, a.scores, why)) {
              a.ok = false;
              a.message = why;
            }
            if (scoring_ns)
              scoring_ns->fetch_add(std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0).count());
          }
        } catch (const std::exception& e) {
          a.ok = false;
          a.message = std::string("damage index: ") + e.what();
        }
      }
      r.assessments.push_back(std::move(a));
    }
  }
  for (const auto& a : r.assessments)
    if (!a.ok) {
      r.ok = false;
      r.message = a.message;
      break;
    }
  if (single) {  // the paper's pairing: the one assessment is the sample's
    AssessmentResult& a = r.assessments.front();
    r.di = std::move(a.di);
    r.position = std::move(a.position);
    r.scores = std::move(a.scores);
    r.assessments.clear();
  }
  return r;
}

struct Chunk {
  std::uint64_t begin = 0, end = 0;
  std::vector<SampleResult> results;
};

}  // namespace

double profile_end(const Study& study) {
  CrossingDraw d;
  d.speed_kmh = study.speeds_kmh.empty() ? 144.0 : study.speeds_kmh.front();
  const vtbi::System sys(crossing_model(study, d));
  return sys.crossing_end_position() + 1.0;
}

namespace {

/// The gates keep a training set the scores can learn from, in every
/// (speed, track class): the training crossings' conditions are drawn
/// (nothing is simulated) and counted.
void check_gates(const Study& st) {
  const std::string key = st.assessment.speed_window_kmh > 0.0 && st.assessment.payload_window > 0.0
                              ? "assessment.speed_window_kmh / payload_window"
                              : (st.assessment.speed_window_kmh > 0.0 ? "assessment.speed_window_kmh"
                                                                      : "assessment.payload_window");
  const std::uint64_t N = st.scores.training_crossings, n = st.assessment.max_crossings();
  for (std::size_t sv = 0; sv < st.speeds_kmh.size(); ++sv)
    for (std::size_t tc = 0; tc < st.track_classes.size(); ++tc) {
      const std::uint64_t kept = training_kept(st, sv, tc);
      const std::string where = "the gates keep " + std::to_string(kept) + " of the " + std::to_string(N) +
                                " training crossings at " + readable_number(st.speeds_kmh[sv]) + " km/h, track " +
                                to_string(st.track_classes[tc]) + "; ";
      if (kept < st.scores.min_joint_crossings())
        throw std::invalid_argument(key + ": " + where + "joint of joint_order " +
                                    std::to_string(st.scores.joint_order) + " needs at least " +
                                    std::to_string(st.scores.min_joint_crossings()) +
                                    " (widen the gates or raise scores.training_crossings)");
      if (st.scores.min_vectors() > 0 && kept / n < st.scores.min_vectors())
        throw std::invalid_argument(key + ": " + where + "they give " + std::to_string(kept / n) +
                                    " training vectors at n = " + std::to_string(n) +
                                    " and the per-frame scores need " + std::to_string(st.scores.min_vectors()) +
                                    ", so at least " + std::to_string(st.scores.min_vectors() * n) +
                                    " kept crossings (widen the gates or raise scores.training_crossings)");
    }
}

}  // namespace

void check_study(const Study& st) {
  if (st.samples == 0) throw std::invalid_argument("study.samples: must be at least 1");
  if (const std::string p = st.assessment.problem(); !p.empty()) throw std::invalid_argument("assessment." + p);
  if (const std::string p = st.scores.problem(st.assessment); !p.empty()) throw std::invalid_argument("scores." + p);
  if (st.scores.enabled() && st.assessment.gated()) check_gates(st);
  for (const FeatureVariant& fv : st.variants)
    if (fv.options.frames != st.features.frames)
      throw std::invalid_argument("features." + fv.name + ".frames: every variant needs the same number of frames (" +
                                  std::to_string(st.features.frames) + ", the first variant's): samples.csv has one "
                                  "row per frame");
  if (st.speeds_kmh.empty()) throw std::invalid_argument("grid.speeds_kmh: the grid needs at least one speed");
  if (st.track_classes.empty()) throw std::invalid_argument("grid.track_classes: the grid needs at least one track class");
  if (st.damage.empty()) throw std::invalid_argument("grid.damage: the grid needs at least one damage case ([[grid.damage]])");
  for (std::size_t i = 0; i < st.damage.size(); ++i) {
    if (st.damage[i].random()) {  // its samples' systems are checked through their support
      if (const std::string p = st.damage[i].random_problem(st.model.bridge); !p.empty())
        throw std::invalid_argument("grid.damage[" + std::to_string(i + 1) + "]." + p);
      continue;
    }
    CrossingDraw d;
    d.speed_kmh = st.speeds_kmh.front();
    d.damage = static_cast<int>(i);
    try {
      (void)vtbi::System(crossing_model(st, d));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("grid.damage[" + std::to_string(i + 1) + "] ('" + st.damage[i].name + "'): " + e.what());
    }
  }
  std::vector<double> speeds;
  for (double v : st.speeds_kmh) {
    speeds.push_back(v + support_low(st.speed_jitter_kmh));  // quantisation included: what a sample can draw
    speeds.push_back(v + support_high(st.speed_jitter_kmh));
  }
  for (double v : speeds) {
    if (!(v > 0.0))
      throw std::invalid_argument("variability.speed_jitter_kmh: a grid speed plus the jitter can reach " +
                                  std::to_string(v) + " km/h; speeds must stay > 0");
    CrossingDraw d;
    d.speed_kmh = v;
    const vtbi::System sys(crossing_model(st, d));
    vtbi::CrossingOptions o;
    o.newmark = st.newmark;
    const std::size_t n = static_cast<std::size_t>(vtbi::crossing_steps(sys, o) + 1);
    const double fs = 1.0 / st.newmark.dt;
    const std::vector<FeatureVariant> variants = feature_variants(st);
    for (const FeatureVariant& fv : variants) {
      // The single [features] table keeps its plain key names.
      const bool plain = variants.size() == 1 && fv.name == "default";
      const std::string key = plain ? "features." : "features." + fv.name + ".";
      const FeatureSpec& f = fv.options;
      const std::string column = vtbi::car_channel(f.channel, f.car, sys.params().vehicle.instrumented_car);
      bool known = false;
      std::string list;
      for (const auto& p : sys.probes()) {
        known = known || p.name == column;
        list += (list.empty() ? "" : ", ") + p.name;
      }
      if (!known)
        throw std::invalid_argument(key + "channel: '" + column +
                                    "' is not a recorded channel of this model (channels: " + list + ")");
      signal::BridgeFraming bf;
      try {
        bf = vtbi::crossing_framing(sys, fs, n, f.bridge_framing(), f.car);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(key + "frames: at " + std::to_string(v) + " km/h: " + e.what());
      }
      try {
        f.validate_for(fs, bf.framing.window, "the simulated record at " + std::to_string(v) + " km/h");
        (void)signal::FeaturePipeline(fs, f).extractor(bf.framing.window);
      } catch (const signal::OptionError& e) {
        throw std::invalid_argument(key + e.key() + ": at " + std::to_string(v) + " km/h: " + e.what());
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(key.substr(0, key.size() - 1) + ": at " + std::to_string(v) + " km/h: " + e.what());
      }
    }
  }
}

bool Partition::IsValid(std::string* error) const {
  if (ranks >= 1 && rank >= 0 && rank < ranks) return true;
  if (error)
    *error = "partition: rank " + std::to_string(rank) + " of " + std::to_string(ranks) +
             " (ranks >= 1, rank in [0, ranks))";
  return false;
}

std::uint64_t chunk_samples(const Study& st, std::size_t lanes) {
  const std::uint64_t per_sample =
      st.assessment.max_crossings() + (st.reference == ReferenceMode::fresh ? st.assessment.reference_crossings : 0);
  return std::max<std::uint64_t>(1, 4 * lanes / std::max<std::uint64_t>(2, per_sample));
}

EngineSummary run_study(const Study& st, const EngineOptions& opt, const SampleSink& sink) {
  if (std::string why; !opt.partition.IsValid(&why)) throw std::invalid_argument(why);
  const auto start = Clock::now();
  EngineSummary sum;
  sum.total = total_samples(st);
  sum.next = std::min(opt.first, sum.total);
  sum.lanes = opt.lanes > 0 ? opt.lanes
                            : (opt.device == vtbi::Device::cuda ? vtbi::cuda::kDefaultLanes
                                                                : vtbi::FastCrossingBatch::default_lanes());
  const int threads = std::max(1, opt.threads);
  Context ctx(st, sum.lanes, opt.device);
  auto stop_requested = [&] { return opt.stop && opt.stop->load(); };
  FirstFailure failure;  // of the pipeline's stages and the sink

  tbb::task_arena arena(threads);
  arena.execute([&] {
    // The fixed baseline reference sets, one per (speed, track class): made
    // by the first chunk that has simulated its crossings and needs them, so
    // that they run beside the other threads' first chunks instead of before
    // them (a lone baseline crossing runs on one lane of one thread). A thread
    // that needs them meanwhile helps to make them (collaborative_call_once).
    const std::uint64_t R = st.assessment.reference_crossings;
    const std::uint64_t maxn = st.assessment.max_crossings();
    std::vector<Reference> baselines;
    tbb::collaborative_once_flag baselines_made;
    auto make_baselines = [&] {
      std::vector<Crossing> set(st.speeds_kmh.size() * st.track_classes.size() * R);
      std::vector<Crossing*> ptrs;
      for (std::size_t v = 0; v < st.speeds_kmh.size(); ++v)
        for (std::size_t t = 0; t < st.track_classes.size(); ++t)
          for (std::uint64_t j = 0; j < R; ++j) {
            Crossing& c = set[baseline_group(st, v, t) * R + j];
            c.draw = baseline_reference(st, v, t, static_cast<std::uint32_t>(j));
            c.role = Role::reference;
            ptrs.push_back(&c);
          }
      ctx.run(ptrs);
      for (std::size_t g = 0; g * R < set.size(); ++g)
        baselines.push_back(make_reference(st, ctx, std::span<const Crossing>(set.data() + g * R, R)));
    };

    // The novelty detectors, per (speed, track class) x variant x n: the N
    // training crossings of one group are simulated at once, reduced to
    // training vectors and models, and dropped before the next group.
    const std::size_t V = ctx.variants().size(), A = st.assessment.crossings.size();
    std::vector<Trained> trained;
    bool training_stopped = false;  // on every rank alike when the ranks share the training
    std::atomic<std::int64_t> scoring_ns{0};
    if (st.scores.enabled() && sum.next < sum.total) {
      if (!opt.learner) throw std::invalid_argument("scores: the engine needs a score learner (EngineOptions::learner)");
      const auto t0 = Clock::now();
      const std::uint64_t before = ctx.crossings();
      const std::uint64_t N = st.scores.training_crossings;
      const bool shared = opt.share_training && opt.partition.ranks > 1;
      const auto rank = static_cast<std::uint64_t>(opt.partition.rank),
                 ranks = static_cast<std::uint64_t>(opt.partition.ranks);
      if (st.scores.has(ScoreKind::joint) && !opt.joint_learner)
        throw std::invalid_argument("scores: the engine needs a joint learner (EngineOptions::joint_learner)");
      trained.resize(st.speeds_kmh.size() * st.track_classes.size() * V * A);
      for (std::size_t sv = 0; sv < st.speeds_kmh.size() && !training_stopped; ++sv)
        for (std::size_t tc = 0; tc < st.track_classes.size(); ++tc) {
          std::vector<Crossing> set(N);
          std::vector<Crossing*> ptrs;
          for (std::uint64_t j = 0; j < N; ++j) {
            set[j].draw = training_crossing(st, sv, tc, static_cast<std::uint32_t>(j));
            set[j].role = Role::reference;  // own noise, whatever the variant's pairing
            // Gated-out training crossings are never used: not simulated.
            if (!st.assessment.keeps(set[j].draw.speed_kmh, st.speeds_kmh[sv], set[j].draw.measured_payload)) {
              set[j].message = "outside the gates";
              continue;
            }
            if (!shared || j % ranks == rank) ptrs.push_back(&set[j]);
          }
          // A stop during training ends it at the next batch: the detectors
          // are not kept (a resumed run trains them again), and no chunk is
          // scheduled after it. Ranks that share the training agree on it.
          ctx.run(ptrs, stop_requested);
          if (shared) {
            std::vector<TrainingCrossing> share(N);
            for (Crossing* c : ptrs) {
              TrainingCrossing& t = share[static_cast<std::size_t>(c - set.data())];
              t.ok = c->ok;
              t.message = std::move(c->message);
              t.features = std::move(c->features);
              t.window = std::move(c->window);
            }
            training_stopped = opt.share_training(share, stop_requested());
            for (std::uint64_t j = 0; j < N; ++j) {
              set[j].ok = share[j].ok;
              set[j].message = std::move(share[j].message);
              set[j].features = std::move(share[j].features);
              set[j].window = std::move(share[j].window);
            }
          } else {
            training_stopped = stop_requested();
          }
          if (training_stopped) break;
          const std::size_t g = baseline_group(st, sv, tc);
          // The gates drop a training crossing as they drop a test crossing.
          std::vector<const Crossing*> kept;
          for (const Crossing& c : set)
            if (st.assessment.keeps(c.draw.speed_kmh, st.speeds_kmh[sv], c.draw.measured_payload)) kept.push_back(&c);
          const bool joint = st.scores.has(ScoreKind::joint);
          std::vector<Trained> joints(joint ? V : 0);
          tbb::parallel_for(std::size_t{0}, V * A + joints.size(), [&](std::size_t i) {
            if (i < V * A) trained[g * V * A + i] = train(st, ctx, opt.learner, kept, i / A, st.assessment.crossings[i % A]);
            else joints[i - V * A] = train_joint(st, opt.joint_learner, kept, i - V * A);
          });
          for (std::size_t i = 0; i < V * A && joint; ++i) {
            Trained& t = trained[g * V * A + i];
            const Trained& j = joints[i / A];
            if (!j.ok && t.ok) {
              t.ok = false;
              t.message = j.message;
              t.models.clear();
            }
            t.joint = j.joint;
          }
        }
      for (std::size_t i = 0; i < trained.size() && !training_stopped; ++i)
        if (!trained[i].ok) {
          const std::size_t g = i / (V * A), sv = g / st.track_classes.size(), tc = g % st.track_classes.size();
          sum.training_failures.push_back("speed " + readable_number(st.speeds_kmh[sv]) + " km/h, track " +
                                          to_string(st.track_classes[tc]) + ", feature " +
                                          ctx.variants()[i / A % V].name + ", n = " +
                                          std::to_string(st.assessment.crossings[i % A]) + ": " + trained[i].message);
        }
      sum.training_crossings = ctx.crossings() - before;
      sum.training_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    }

    const std::uint64_t chunk = chunk_samples(st, sum.lanes);
    const std::uint64_t limit =
        opt.stop_after >= sum.total - sum.next ? sum.total : sum.next + opt.stop_after;
    const std::uint64_t first = sum.next;
    const auto ranks = static_cast<std::uint64_t>(opt.partition.ranks);
    const std::uint64_t chunks = (limit - first + chunk - 1) / chunk;
    std::uint64_t next_chunk = static_cast<std::uint64_t>(opt.partition.rank);  // this rank's next chunk number
    std::uint64_t committed = 0;
    // The parallel stage: chunk c's crossings, references and assessments.
    auto simulate_chunk = [&](Chunk* c) {
      const std::size_t n = static_cast<std::size_t>(c->end - c->begin);
      const bool fresh = st.reference == ReferenceMode::fresh;
      std::vector<SampleDraw> draws(n);
      std::vector<Crossing> refs(fresh ? n * R : 0), tests(n * maxn);
      std::vector<Crossing*> todo;
      for (std::size_t i = 0; i < n; ++i) {
        const std::uint64_t g = c->begin + i;
        const std::uint64_t s = g / st.samples, k = g % st.samples;
        draws[i] = draw_sample(st, s, k);
        const double grid_kmh = st.speeds_kmh[scenario(st, s).speed];
        for (std::uint64_t j = 0; j < maxn; ++j) {
          Crossing& t = tests[i * maxn + j];
          t.draw = j == 0 ? draws[i].test : draw_crossing(st, s, k, Role::test, static_cast<std::uint32_t>(j));
          // A crossing outside the gates is known to be dropped
          // from its conditions alone: it is not simulated.
          if (st.assessment.keeps(t.draw.speed_kmh, grid_kmh, t.draw.measured_payload)) {
            todo.push_back(&t);
          } else {
            t.message = "outside the gates";
          }
        }
        if (fresh)
          for (std::uint64_t j = 0; j < R; ++j) {
            Crossing& r = refs[i * R + j];
            r.draw = j == 0 ? draws[i].reference
                            : draw_crossing(st, s, k, Role::reference, static_cast<std::uint32_t>(j));
            r.role = Role::reference;
            todo.push_back(&r);
          }
      }
      ctx.run(todo);
      if (!fresh) tbb::collaborative_call_once(baselines_made, make_baselines);
      c->results.reserve(n);
      for (std::size_t i = 0; i < n; ++i) {
        const Scenario sc = scenario(st, draws[i].scenario);
        Reference own;
        if (fresh) own = make_reference(st, ctx, std::span<const Crossing>(refs.data() + i * R, R));
        const Reference& ref = fresh ? own : baselines[baseline_group(st, sc.speed, sc.track)];
        const Trained* tr =
            trained.empty() ? nullptr : trained.data() + baseline_group(st, sc.speed, sc.track) * V * A;
        c->results.push_back(assess(st, ctx, c->begin + i, draws[i], ref,
                                    std::span<const Crossing>(tests.data() + i * maxn, maxn), tr,
                                    &scoring_ns, opt.keep_features));
      }
    };
    // The last stage: hands chunk c to the sink, in order.
    auto commit_chunk = [&](Chunk* c) {
      sink(c->results);
      for (const auto& r : c->results) sum.failures += r.ok ? 0 : 1;
      committed += c->results.size();
      sum.next = c->end;
      if (opt.progress) {
        Progress p;
        p.done = sum.next;
        p.total = sum.total;
        p.done_this_run = committed;
        p.crossings = ctx.crossings();
        p.elapsed = std::chrono::duration<double>(Clock::now() - start).count();
        opt.progress(p);
      }
    };
    // A stage or the sink that throws stops the scheduling like a stop
    // request; no chunk is committed after it, and run_study rethrows it.
    tbb::parallel_pipeline(
        static_cast<std::size_t>(threads) + 1,
        tbb::make_filter<void, std::shared_ptr<Chunk>>(
            tbb::filter_mode::serial_in_order,
            [&](tbb::flow_control& fc) -> std::shared_ptr<Chunk> {
              std::shared_ptr<Chunk> c;
              // Detectors that could not be learned: the study has no result for
              // the scores it asks for, so no sample is run (the caller says why).
              if (next_chunk < chunks && !training_stopped && sum.training_failures.empty() && !failure.failed() &&
                  !stop_requested())
                failure.guard([&] {
                  c = std::make_shared<Chunk>();
                  c->begin = first + next_chunk * chunk;
                  c->end = std::min(limit, c->begin + chunk);
                  next_chunk += ranks;
                });
              if (!c) fc.stop();
              return c;
            }) &
            tbb::make_filter<std::shared_ptr<Chunk>, std::shared_ptr<Chunk>>(
                tbb::filter_mode::parallel,
                [&](std::shared_ptr<Chunk> c) {
                  if (failure.failed()) return c;
                  failure.guard([&] { simulate_chunk(c.get()); });
                  return c;
                }) &
            tbb::make_filter<std::shared_ptr<Chunk>, void>(
                tbb::filter_mode::serial_in_order, [&](std::shared_ptr<Chunk> c) {
                  if (failure.failed()) return;
                  failure.guard([&] { commit_chunk(c.get()); });
                }));
    sum.committed = committed;
    sum.scoring_seconds = static_cast<double>(scoring_ns.load()) * 1e-9;
  });
  failure.rethrow();
  sum.crossings = ctx.crossings();
  sum.structures_factorised = ctx.factorised();
  sum.interrupted = sum.next < sum.total;
  sum.wall_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return sum;
}

}  // namespace driveby::montecarlo
