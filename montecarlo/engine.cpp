#include "montecarlo/engine.hpp"

#include "kernels/common/format.hpp"
#include "kernels/vtbi/fast_solver.hpp"
#include "montecarlo/assessment.hpp"
#include "montecarlo/crossing_context.hpp"
#include "montecarlo/first_failure.hpp"

#include <tbb/collaborative_call_once.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <stdexcept>

namespace driveby::montecarlo {

using namespace detail;

namespace {

using Clock = std::chrono::steady_clock;

struct Chunk {
  std::uint64_t begin = 0, end = 0;
  std::vector<SampleResult> results;
};

}  // namespace

std::uint64_t chunk_samples(const Study& st, std::size_t lanes) {
  const std::uint64_t per_sample =
      st.assessment.max_crossings() + (st.reference == ReferenceMode::fresh ? st.assessment.reference_crossings : 0);
  return std::max<std::uint64_t>(1, 4 * lanes / std::max<std::uint64_t>(2, per_sample));
}

EngineSummary run_study(const Study& st, const EngineOptions& opt, const SampleSink& sink) {
  require_valid_phrase(opt.partition, "partition");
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
              t.mfcc_or_energies = std::move(c->mfcc_or_energies);
              t.window = std::move(c->window);
            }
            training_stopped = opt.share_training(share, stop_requested());
            for (std::uint64_t j = 0; j < N; ++j) {
              set[j].ok = share[j].ok;
              set[j].message = std::move(share[j].message);
              set[j].mfcc_or_energies = std::move(share[j].mfcc_or_energies);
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
                                    &scoring_ns, opt.keep_crossing_mfcc));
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
