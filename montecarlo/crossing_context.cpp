#include "montecarlo/crossing_context.hpp"

#include "kernels/cuda/crossing_runner.hpp"
#include "kernels/vtbi/crossing_framing.hpp"
#include "kernels/vtbi/fast_solver.hpp"
#include "kernels/vtbi/system.hpp"
#include "montecarlo/first_failure.hpp"

#include <tbb/parallel_for.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <optional>
#include <stdexcept>

namespace driveby::montecarlo {

namespace detail {

namespace {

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

}  // namespace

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

Context::Context(const Study& st, std::size_t lanes, vtbi::Device device)
    : st_(st), lanes_(lanes), device_(device), x_end_(profile_end(st)), variants_(feature_variants(st)) {
  for (const auto& v : variants_) pipelines_.emplace_back(1.0 / st.newmark.dt, v.options);
}

void Context::run(std::vector<Crossing*>& all, const std::function<bool()>& stopped) {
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

std::shared_ptr<Structure> Context::structure(const StructureKey& key, const CrossingDraw& d) {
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

void Context::fail_all(std::vector<Crossing*>& cs, const std::string& why) {
  for (Crossing* c : cs) {
    c->ok = false;
    c->message = why;
  }
}

void Context::run_batch(const StructureKey& key, std::vector<Crossing*>& cs) {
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
  // Each crossing's model and track profile, built in parallel (a GPU batch
  // has thousands); a crossing whose model fails is left out.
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

std::shared_ptr<Structure> Context::lane_structure(const std::shared_ptr<Structure>& group, const vtbi::System& lane,
                                                   const CrossingDraw& d) {
  if (group->batch->accepts(lane)) return group;
  return structure(own_key(st_, d), d);
}

void Context::run_lanes(const Structure& s, std::vector<Crossing*>& lanes, const std::vector<vtbi::System*>& systems,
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
  // A GPU batch holds thousands of crossings: their feature pipelines in parallel.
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

void Context::features(const vtbi::System& sys, const vtbi::CrossingRecord& rec, Crossing& c) {
  const std::size_t V = variants_.size();
  c.mfcc_or_energies.resize(V);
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
      p.compute_energies(a, bf.framing, noise, ws, c.mfcc_or_energies[v]);
    else
      p.compute(a, bf.framing, noise, ws, c.mfcc_or_energies[v]);
    c.position[v] = bf.position;
    c.window[v] = bf.framing.window;
  }
}

}  // namespace detail

double profile_end(const Study& study) {
  CrossingDraw d;
  d.speed_kmh = study.speeds_kmh.empty() ? 144.0 : study.speeds_kmh.front();
  const vtbi::System sys(crossing_model(study, d));
  return sys.crossing_end_position() + 1.0;
}

}  // namespace driveby::montecarlo
