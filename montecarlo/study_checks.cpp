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
      const signal::FeatureOptions& f = fv.options;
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

}  // namespace driveby::montecarlo
