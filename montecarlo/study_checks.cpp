#include "montecarlo/engine.hpp"

#include "kernels/common/format.hpp"
#include "kernels/signal/feature_pipeline.hpp"
#include "kernels/vtbi/crossing.hpp"
#include "kernels/vtbi/crossing_framing.hpp"
#include "kernels/vtbi/system.hpp"

#include <stdexcept>
#include <string>
#include <vector>

namespace driveby::montecarlo {

namespace {

/// The gates keep a training set the scores can learn from, in every
/// (speed, track class): the training crossings' conditions are drawn
/// (nothing is simulated) and counted.
bool gates_keep_enough(const Study& st, Problem* problem) {
  // Both gates at fault name both keys (not a key of the file: no line is looked up).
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
        return fail(problem, key,
                    where + "joint of joint_order " + std::to_string(st.scores.joint_order) + " needs at least " +
                        std::to_string(st.scores.min_joint_crossings()) +
                        " (widen the gates or raise scores.training_crossings)");
      if (st.scores.min_vectors() > 0 && kept / n < st.scores.min_vectors())
        return fail(problem, key,
                    where + "they give " + std::to_string(kept / n) + " training vectors at n = " + std::to_string(n) +
                        " and the per-frame scores need " + std::to_string(st.scores.min_vectors()) +
                        ", so at least " + std::to_string(st.scores.min_vectors() * n) +
                        " kept crossings (widen the gates or raise scores.training_crossings)");
    }
  return true;
}

/// A fixed damage case's regions as the model checks them. The model holds
/// the regions of severity > 0 only, so its "bridge.damage[j]" is the j-th
/// of those: the problem is keyed by the case's own region.
bool fixed_case_is_valid(const Study& st, std::size_t i, Problem* problem) {
  const DamageCase& dc = st.damage[i];
  const std::string at = "grid.damage[" + std::to_string(i + 1) + "]";
  CrossingDraw d;
  d.speed_kmh = st.speeds_kmh.front();
  d.damage = static_cast<int>(i);
  const vtbi::ModelParams m = crossing_model(st, d);
  if (Problem q; !m.IsValid(&q)) {
    const std::string model_region = "bridge.damage[";
    if (q.key.compare(0, model_region.size(), model_region) != 0)
      return fail(problem, "", at + " ('" + dc.name + "'): " + q.message());
    const std::size_t close = q.key.find(']');
    std::size_t j = std::stoul(q.key.substr(model_region.size(), close - model_region.size()));
    std::size_t region = 0;
    for (; region < dc.regions.size(); ++region)
      if (dc.regions[region].severity > 0.0 && --j == 0) break;
    return fail(problem, at + ".regions[" + std::to_string(region + 1) + q.key.substr(close), q.what);
  }
  try {
    (void)vtbi::System(m);
  } catch (const std::invalid_argument& e) {
    return fail(problem, "", at + " ('" + dc.name + "'): " + e.what());
  }
  return true;
}

}  // namespace

bool Study::IsValid(Problem* problem) const {
  const Study& st = *this;
  if (st.samples == 0) return fail(problem, "study.samples", "must be at least 1");
  if (!st.assessment.IsValid(problem)) return fail_under(problem, "assessment");
  if (!st.scores.IsValidFor(st.assessment, problem)) return fail_under(problem, "scores");
  if (st.scores.enabled() && st.assessment.gated() && !gates_keep_enough(st, problem)) return false;
  for (const FeatureVariant& fv : st.variants)
    if (fv.options.frames != st.features.frames)
      return fail(problem, "features." + fv.name + ".frames",
                  "every variant needs the same number of frames (" + std::to_string(st.features.frames) +
                      ", the first variant's): samples.csv has one row per frame");
  if (st.speeds_kmh.empty()) return fail(problem, "grid.speeds_kmh", "the grid needs at least one speed");
  if (st.track_classes.empty()) return fail(problem, "grid.track_classes", "the grid needs at least one track class");
  if (st.damage.empty()) return fail(problem, "grid.damage", "the grid needs at least one damage case ([[grid.damage]])");
  for (std::size_t i = 0; i < st.damage.size(); ++i) {
    if (st.damage[i].random()) {  // its samples' systems are checked through their support
      if (!st.damage[i].IsValidFor(st.model.bridge, problem))
        return fail_under(problem, "grid.damage[" + std::to_string(i + 1) + "]");
      continue;
    }
    if (!fixed_case_is_valid(st, i, problem)) return false;
  }
  std::vector<double> speeds;
  for (double v : st.speeds_kmh) {
    speeds.push_back(v + support_low(st.speed_jitter_kmh));  // quantisation included: what a sample can draw
    speeds.push_back(v + support_high(st.speed_jitter_kmh));
  }
  for (double v : speeds) {
    if (!(v > 0.0))
      return fail(problem, "variability.speed_jitter_kmh",
                  "a grid speed plus the jitter can reach " + std::to_string(v) + " km/h; speeds must stay > 0");
    CrossingDraw d;
    d.speed_kmh = v;
    const vtbi::ModelParams model = crossing_model(st, d);
    if (!model.IsValid(problem)) return false;  // the model's keys are the file's
    const vtbi::System sys(model);
    vtbi::CrossingOptions o;
    o.newmark = st.newmark;
    const std::size_t n = static_cast<std::size_t>(vtbi::crossing_steps(sys, o) + 1);
    const double fs = 1.0 / st.newmark.dt;
    const std::string at = "at " + std::to_string(v) + " km/h: ";
    const std::vector<FeatureVariant> variants = feature_variants(st);
    for (const FeatureVariant& fv : variants) {
      // The single [features] table keeps its plain key names.
      const bool plain = variants.size() == 1 && fv.name == "default";
      const std::string section = plain ? "features" : "features." + fv.name;
      const signal::FeatureOptions& f = fv.options;
      const std::string column = vtbi::car_channel(f.channel, f.car, sys.params().vehicle.instrumented_car);
      bool known = false;
      std::string list;
      for (const auto& p : sys.probes()) {
        known = known || p.name == column;
        list += (list.empty() ? "" : ", ") + p.name;
      }
      if (!known)
        return fail(problem, section + ".channel",
                    "'" + column + "' is not a recorded channel of this model (channels: " + list + ")");
      signal::BridgeFraming bf;
      try {
        bf = vtbi::crossing_framing(sys, fs, n, f.bridge_framing(), f.car);
      } catch (const std::invalid_argument& e) {
        return fail(problem, section + ".frames", at + e.what());
      }
      if (Problem q; !f.IsValidFor(fs, bf.framing.window, "the simulated record at " + std::to_string(v) + " km/h", &q))
        return fail(problem, section + "." + q.key, at + q.what);
      try {
        (void)signal::FeaturePipeline(fs, f).extractor(bf.framing.window);
      } catch (const std::invalid_argument& e) {
        return fail(problem, section, at + e.what());
      }
    }
  }
  return true;
}

void check_study(const Study& study) { require_valid(study, ""); }

bool Partition::IsValid(Problem* problem) const {
  return (ranks >= 1 && rank >= 0 && rank < ranks) ||
         fail(problem, "rank", std::to_string(rank) + " of " + std::to_string(ranks) + " (ranks >= 1, rank in [0, ranks))");
}

}  // namespace driveby::montecarlo
