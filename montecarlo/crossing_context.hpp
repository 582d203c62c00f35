#pragma once
// Internal to the engine (engine.cpp, assessment.cpp), not part of its
// interface (engine.hpp): the crossings one stage hands over, and the
// Context that runs them as lane batches over cached factorised structures
// and turns each record into its MFCC (or mel energies) per feature variant.
#include "kernels/signal/feature_pipeline.hpp"
#include "kernels/vtbi/crossing.hpp"
#include "montecarlo/engine.hpp"

#include <Eigen/Core>

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

namespace driveby::montecarlo::detail {

/// One crossing to integrate and what is kept of it: per feature variant,
/// the MFCC of its channel (F x K), or its mel filter energies (F x M) for
/// an energy average.
struct Crossing {
  CrossingDraw draw;
  Role role = Role::test;
  bool ok = false;
  std::string message;
  std::vector<Eigen::MatrixXd> mfcc_or_energies;  // per variant (average = "energy": the energies)
  std::vector<std::vector<double>> position;      // per variant, F
  std::vector<std::size_t> window;                // per variant: samples per frame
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

struct Structure;
struct CacheEntry;

class Context {
 public:
  Context(const Study& st, std::size_t lanes, vtbi::Device device);

  const std::vector<FeatureVariant>& variants() const { return variants_; }
  const signal::FeaturePipeline& pipeline(std::size_t v) const { return pipelines_[v]; }

  /// Groups the crossings by structure, splits the groups into lane batches
  /// and runs the batches as parallel tasks.
  void run(std::vector<Crossing*>& all, const std::function<bool()>& stopped = {});

  std::uint64_t crossings() const { return crossings_.load(); }
  std::size_t factorised() const { return factorised_.load(); }

 private:
  /// The factorised structure of `key`, built by the first caller; callers
  /// that arrive meanwhile wait for it rather than factorising it again.
  std::shared_ptr<Structure> structure(const StructureKey& key, const CrossingDraw& d);

  void fail_all(std::vector<Crossing*>& cs, const std::string& why);

  void run_batch(const StructureKey& key, std::vector<Crossing*>& cs);

  /// The structure whose batch runs a lane of the group structure `group`:
  /// `group` itself when its batch takes the lane (the same system, or one
  /// that differs in bridge damage only, brought in as an update), else the
  /// lane's own, factorised for it (and cached for the sample's other
  /// crossings).
  std::shared_ptr<Structure> lane_structure(const std::shared_ptr<Structure>& group, const vtbi::System& lane,
                                            const CrossingDraw& d);

  void run_lanes(const Structure& s, std::vector<Crossing*>& lanes, const std::vector<vtbi::System*>& systems,
                 const std::vector<irregularity::Profile*>& profiles);

  /// Every variant from the one record: a variant reading the same channel
  /// with the same pairing sees the same noise draws (paired comparison).
  void features(const vtbi::System& sys, const vtbi::CrossingRecord& rec, Crossing& c);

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

}  // namespace driveby::montecarlo::detail
