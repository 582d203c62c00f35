#include "montecarlo/study.hpp"

#include "kernels/common/format.hpp"
#include "kernels/signal/framing.hpp"
#include "kernels/vtbi/system.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace driveby::montecarlo {

double Distribution::draw(const random::Stream& stream, std::uint64_t block) const {
  double x = a;
  switch (kind) {
    case DistributionKind::fixed: x = a; break;
    case DistributionKind::normal: x = a + b * stream.normal(2 * block); break;
    case DistributionKind::uniform: x = a + (b - a) * stream.uniform_open(4 * block); break;
  }
  if (quantum > 0.0) x = std::round(x / quantum) * quantum;
  return x;
}

double Distribution::lowest() const {
  switch (kind) {
    case DistributionKind::normal: return a - kMaxNormal * b;
    default: return a;
  }
}

double Distribution::highest() const {
  switch (kind) {
    case DistributionKind::normal: return a + kMaxNormal * b;
    case DistributionKind::uniform: return b;
    default: return a;
  }
}

std::string Distribution::describe() const {
  std::string s;
  switch (kind) {
    case DistributionKind::fixed: s = "fixed(" + readable_number(a) + ")"; break;
    case DistributionKind::normal: s = "normal(mean " + readable_number(a) + ", sd " + readable_number(b) + ")"; break;
    case DistributionKind::uniform: s = "uniform(" + readable_number(a) + ", " + readable_number(b) + ")"; break;
  }
  if (quantum > 0.0) s += " quantised to " + readable_number(quantum);
  return s;
}

std::string to_string(TrackClass t) {
  switch (t) {
    case TrackClass::none: return "none";
    case TrackClass::low: return "low";
    case TrackClass::high: return "high";
  }
  return "?";
}

bool DamageCase::healthy() const {
  if (random()) return false;
  for (const auto& r : regions)
    if (r.severity > 0.0) return false;
  return true;
}

double support_low(const Distribution& d) {
  const double x = d.lowest();
  return d.quantum > 0.0 ? std::round(x / d.quantum) * d.quantum : x;
}

double support_high(const Distribution& d) {
  const double x = d.highest();
  return d.quantum > 0.0 ? std::round(x / d.quantum) * d.quantum : x;
}

bool DamageCase::IsValidFor(const vtbi::BridgeParams& b, Problem* problem) const {
  if (count) {
    if (random_regions.size() != 1)
      return fail(problem, "count", "a random number of regions needs exactly one entry in regions to draw them from (got " +
             std::to_string(random_regions.size()) + ")");
    if (!(support_low(*count) >= 0.0))
      return fail(problem, "count", count->describe() + " can draw " + readable_number(support_low(*count)) +
             "; the number of regions must stay >= 0" +
             (count->kind == DistributionKind::normal ? " (a normal draw can reach mean - 8.6 sd)" : ""));
  }
  const int n_el = vtbi::whole_elements(b.span, b.mesh);
  const double h = n_el > 0 ? b.span / n_el : b.mesh;
  for (std::size_t i = 0; i < random_regions.size(); ++i) {
    const RandomDamageRegion& r = random_regions[i];
    const std::string key = "regions[" + std::to_string(i + 1) + "].";
    const double s_lo = support_low(r.severity), s_hi = support_high(r.severity);
    if (!(s_lo >= 0.0 && s_hi < 1.0))
      return fail(problem, key + "severity", r.severity.describe() + " draws values in [" + readable_number(s_lo) + ", " +
             readable_number(s_hi) + "]; every draw must lie in [0, 1)");
    const double l_lo = support_low(r.length), l_hi = support_high(r.length);
    if (!(l_lo > 0.0))
      return fail(problem, key + "length", r.length.describe() + " can draw " + readable_number(l_lo) + " m; lengths must stay > 0");
    const double p_lo = support_low(r.position), p_hi = support_high(r.position);
    if (!(p_lo - 0.5 * l_hi >= -1e-12 && p_hi + 0.5 * l_hi <= b.span + 1e-12))
      return fail(problem, key + "position", r.position.describe() + " with lengths up to " + readable_number(l_hi) +
             " m can place a region over [" + readable_number(p_lo - 0.5 * l_hi) + ", " +
             readable_number(p_hi + 0.5 * l_hi) + "] m; every region must lie inside the span [0, " +
             readable_number(b.span) + "] m");
    // The element-centre rule of vtbi::ModelParams::IsValid: a region holds the
    // centres strictly inside it. A region longer than one element holds one
    // wherever it lies; a shorter one only at some positions.
    if (r.position.is_fixed() && r.position.quantum == 0.0) {
      bool covers = false;
      for (int e = 0; e < n_el && !covers; ++e) covers = std::abs((e + 0.5) * h - r.position.a) < 0.5 * l_lo - 1e-9 * h;
      if (!covers)
        return fail(problem, key + "length", "the shortest draw, " + readable_number(l_lo) + " m, at " + readable_number(r.position.a) +
               " m holds no bridge element centre (mesh " + readable_number(h) + " m)");
    } else if (!(0.5 * l_lo - 1e-9 * h > 0.5 * h)) {
      return fail(problem, key + "length", "the shortest draw, " + readable_number(l_lo) + " m, is not longer than one bridge element (" +
             readable_number(h) + " m): at some of the random positions the region holds no element centre");
    }
  }
  return true;
}

std::uint64_t training_kept(const Study& st, std::size_t sv, std::size_t tc) {
  std::uint64_t kept = 0;
  for (std::uint64_t j = 0; j < st.scores.training_crossings; ++j) {
    const CrossingDraw d = training_crossing(st, sv, tc, static_cast<std::uint32_t>(j));
    kept += st.assessment.keeps(d.speed_kmh, st.speeds_kmh[sv], d.measured_payload) ? 1 : 0;
  }
  return kept;
}

GateCount test_kept(const Study& st, std::uint64_t begin, std::uint64_t end) {
  GateCount g;
  const std::uint64_t maxn = st.assessment.max_crossings();
  for (std::uint64_t i = begin; i < end; ++i) {
    const std::uint64_t s = i / st.samples, k = i % st.samples;
    const double grid = st.speeds_kmh[scenario(st, s).speed];
    for (std::uint64_t j = 0; j < maxn; ++j) {
      const CrossingDraw d = draw_crossing(st, s, k, Role::test, static_cast<std::uint32_t>(j));
      g.kept += st.assessment.keeps(d.speed_kmh, grid, d.measured_payload) ? 1 : 0;
    }
    g.crossings += maxn;
  }
  return g;
}

bool random_damage(const Study& study) {
  for (const auto& d : study.damage)
    if (d.random()) return true;
  return false;
}

std::vector<vtbi::DamageRegion> draw_damage(const DamageCase& dc, const random::StreamId& state) {
  std::vector<vtbi::DamageRegion> out;
  std::size_t n = dc.random_regions.size();
  if (dc.count) n = static_cast<std::size_t>(std::max(0.0, std::round(dc.count->draw(random::Stream(state), 0))));
  for (std::size_t i = 0; i < n; ++i) {
    const RandomDamageRegion& t = dc.random_regions[dc.count ? 0 : i];
    random::StreamId id = state;
    id.substream = static_cast<std::uint32_t>(1 + i);
    const random::Stream s(id);
    vtbi::DamageRegion r;
    r.position = t.position.draw(s, 0);
    r.length = t.length.draw(s, 1);
    r.severity = t.severity.draw(s, 2);
    out.push_back(r);
  }
  return out;
}

std::vector<vtbi::DamageRegion> crossing_damage(const Study& st, const CrossingDraw& d) {
  if (d.damage < 0) return {};
  const DamageCase& dc = st.damage.at(static_cast<std::size_t>(d.damage));
  return dc.random() ? draw_damage(dc, d.damage_state) : dc.regions;
}

std::vector<Scenario> scenarios(const Study& study) {
  std::vector<Scenario> out;
  const std::uint64_t n = study.speeds_kmh.size() * study.track_classes.size() * study.damage.size();
  for (std::uint64_t id = 0; id < n; ++id) out.push_back(scenario(study, id));
  return out;
}

Scenario scenario(const Study& study, std::uint64_t id) {
  const std::uint64_t D = study.damage.size(), T = study.track_classes.size();
  Scenario s;
  s.id = id;
  s.damage = static_cast<std::size_t>(id % D);
  s.track = static_cast<std::size_t>((id / D) % T);
  s.speed = static_cast<std::size_t>(id / (D * T));
  return s;
}

std::uint64_t total_samples(const Study& study) {
  return study.speeds_kmh.size() * study.track_classes.size() * study.damage.size() * study.samples;
}

namespace {

random::StreamId stream(const Study& st, random::Purpose p, std::uint64_t scenario, std::uint64_t sample,
                        std::uint32_t sub, std::uint32_t crossing = 0) {
  random::StreamId id{st.seed, p, scenario, sample, sub};
  id.crossing = crossing;
  return id;
}

/// Speed, payload and EI factor drawn from the operating-condition stream.
void draw_conditions(const Study& st, double nominal_kmh, const random::StreamId& id, CrossingDraw& d) {
  const random::Stream s(id);
  d.speed_kmh = nominal_kmh + st.speed_jitter_kmh.draw(s, 0);
  d.payload = st.payload.draw(s, 1);
  d.ei_factor = st.stiffness.draw(s, 2);
  d.measured_payload = d.payload + st.scores.payload_error_sd * s.normal(6);  // block 3
}

std::uint32_t reference_of(const Study& st, std::uint32_t k) {
  return static_cast<std::uint32_t>(k % std::max<std::uint64_t>(1, st.assessment.reference_crossings));
}

}  // namespace

bool Assessment::IsValid(Problem* problem) const {
  const std::string bound = "[1, " + std::to_string(kMaxAssessmentCrossings) + "]";
  if (crossings.empty()) return fail(problem, "crossings", "must list at least one number of crossings, e.g. [1, 4, 16]");
  for (std::size_t i = 0; i < crossings.size(); ++i) {
    if (crossings[i] < 1 || crossings[i] > kMaxAssessmentCrossings)
      return fail(problem, "crossings", std::to_string(crossings[i]) + " is outside " + bound);
    if (i > 0 && crossings[i] <= crossings[i - 1])
      return fail(problem, "crossings", "must be strictly ascending (" + std::to_string(crossings[i]) + " after " +
             std::to_string(crossings[i - 1]) + ")");
  }
  if (reference_crossings < 1 || reference_crossings > kMaxAssessmentCrossings)
    return fail(problem, "reference_crossings", std::to_string(reference_crossings) + " is outside " + bound);
  if (!(speed_window_kmh >= 0.0 && speed_window_kmh <= 1000.0))
    return fail(problem, "speed_window_kmh", readable_number(speed_window_kmh) + " is outside [0, 1000] km/h (0 = no gate)");
  if (!(payload_window >= 0.0 && payload_window <= 1.0))
    return fail(problem, "payload_window", readable_number(payload_window) + " is outside [0, 1] (0 = no gate)");
  return true;
}

bool Assessment::keeps(double speed_kmh, double grid_kmh, double measured_payload) const {
  if (speed_window_kmh > 0.0 && !(std::abs(speed_kmh - grid_kmh) <= speed_window_kmh)) return false;
  if (payload_window > 0.0 && !(std::abs(measured_payload - 1.0) <= payload_window)) return false;
  return true;
}

const char* to_string(ScoreKind k) {
  switch (k) {
    case ScoreKind::mahalanobis: return "mahalanobis";
    case ScoreKind::pca: return "pca";
    case ScoreKind::regressed: return "regressed";
    case ScoreKind::joint: return "joint";
  }
  return "?";
}

const char* to_string(ShrinkageKind k) {
  switch (k) {
    case ShrinkageKind::none: return "none";
    case ShrinkageKind::identity: return "identity";
    case ShrinkageKind::diagonal: return "diagonal";
  }
  return "?";
}

bool Scores::has(ScoreKind k) const { return std::find(kinds.begin(), kinds.end(), k) != kinds.end(); }

std::uint64_t Scores::min_vectors() const {
  // Must match stats/novelty.hpp (kMinMahalanobisVectors, kMinPcaVectors,
  // min_regression_vectors(2)); the montecarlo layer cannot include stats.
  std::uint64_t m = 0;
  if (has(ScoreKind::mahalanobis)) m = std::max<std::uint64_t>(m, 3);
  if (has(ScoreKind::pca)) m = std::max<std::uint64_t>(m, 2);
  if (has(ScoreKind::regressed)) m = std::max<std::uint64_t>(m, 2 + 1 + 3);
  return m;
}

std::uint64_t Scores::min_joint_crossings() const {
  // stats/novelty min_joint_vectors(joint_order, 2): binomial(order + 2, 2) + 3.
  if (!has(ScoreKind::joint)) return 0;
  const std::uint64_t q = joint_order;
  return (q + 1) * (q + 2) / 2 + 3;
}

bool Scores::IsValidFor(const Assessment& a, Problem* problem) const {
  if (!enabled()) return true;
  if (!(pca_variance > 0.0 && pca_variance <= 1.0))
    return fail(problem, "pca_variance", readable_number(pca_variance) + " is outside (0, 1]");
  if (!(payload_error_sd >= 0.0) || !std::isfinite(payload_error_sd))
    return fail(problem, "payload_error_sd", readable_number(payload_error_sd) + " must be finite and >= 0");
  if (training_crossings < 1 || training_crossings > kMaxTrainingCrossings)
    return fail(problem, "training_crossings", std::to_string(training_crossings) + " is outside [1, " +
           std::to_string(kMaxTrainingCrossings) + "]");
  if (has(ScoreKind::joint)) {
    if (joint_order < 1 || joint_order > kMaxJointOrder)
      return fail(problem, "joint_order", std::to_string(joint_order) + " is outside [1, " + std::to_string(kMaxJointOrder) + "]");
    if (a.average != AverageKind::mfcc)
      return fail(problem, "kinds", "joint averages the n crossings' residuals, which is the mean of their coefficients only with "
             "assessment.average = \"mfcc\"");
    if (training_crossings < min_joint_crossings())
      return fail(problem, "joint_order", "order " + std::to_string(joint_order) + " in speed and payload fits " +
             std::to_string(min_joint_crossings() - 3) + " terms per feature and the residual covariance needs 3 "
             "crossings beyond them: at least " + std::to_string(min_joint_crossings()) +
             " training crossings, scores.training_crossings is " + std::to_string(training_crossings));
  }
  const std::uint64_t need = min_vectors();
  for (const std::uint64_t n : a.crossings)
    if (need > 0 && training_crossings / n < need) {
      std::string which;
      for (ScoreKind k : kinds)
        if (per_frame(k)) which += (which.empty() ? "" : ", ") + std::string(to_string(k));
      return fail(problem, "training_crossings", std::to_string(training_crossings) + " crossings give " +
             std::to_string(training_crossings / n) + " training vectors (disjoint groups) at n = " +
             std::to_string(n) + " crossings per assessment; the scores " + which + " need at least " +
             std::to_string(need) + " (mahalanobis 3, pca 2, regressed 6), so at least " +
             std::to_string(need * a.crossings.back()) + " training crossings");
    }
  return true;
}

std::vector<FeatureVariant> feature_variants(const Study& st) {
  if (!st.variants.empty()) return st.variants;
  FeatureVariant v;
  v.options = st.features;
  return {v};
}

bool multi_assessment(const Study& st) {
  return st.variants.size() > 1 || (st.variants.size() == 1 && st.variants.front().name != "default") ||
         st.assessment.crossings != std::vector<std::uint64_t>{1};
}

CrossingDraw draw_crossing(const Study& st, std::uint64_t scenario_id, std::uint64_t sample, Role role,
                           std::uint32_t k) {
  const Scenario sc = scenario(st, scenario_id);
  using P = random::Purpose;
  const double v = st.speeds_kmh[sc.speed];
  const bool baseline = st.reference == ReferenceMode::baseline;
  if (role == Role::reference && baseline) return baseline_reference(st, sc.speed, sc.track, k);
  CrossingDraw d;
  d.track = st.track_classes[sc.track];
  if (role == Role::test) {
    d.damage = st.damage[sc.damage].healthy() ? -1 : static_cast<int>(sc.damage);
    if (st.damage[sc.damage].random()) d.damage_state = stream(st, P::damage_state, scenario_id, sample, 0);
    draw_conditions(st, v, stream(st, P::operating_condition, scenario_id, sample, 1, k), d);
    d.noise = stream(st, P::measurement_noise, scenario_id, sample, 1, k);
    const std::uint32_t j = reference_of(st, k);
    if (baseline) {
      const CrossingDraw r = baseline_reference(st, sc.speed, sc.track, j);
      d.paired_noise = r.noise;
      d.profile = st.share_profile ? r.profile : stream(st, P::irregularity_phase, scenario_id, sample, 1, k);
    } else {
      d.paired_noise = stream(st, P::measurement_noise, scenario_id, sample, 0, j);
      d.profile = stream(st, P::irregularity_phase, scenario_id, sample, st.share_profile ? 0 : 1,
                         st.share_profile ? 0 : k);
    }
    return d;
  }
  d.damage = -1;
  draw_conditions(st, v, stream(st, P::operating_condition, scenario_id, sample, st.share_conditions ? 1 : 0, k), d);
  d.profile = stream(st, P::irregularity_phase, scenario_id, sample, 0, st.share_profile ? 0 : k);
  d.noise = stream(st, P::measurement_noise, scenario_id, sample, 0, k);
  d.paired_noise = d.noise;
  return d;
}

SampleDraw draw_sample(const Study& st, std::uint64_t scenario_id, std::uint64_t sample) {
  SampleDraw d;
  d.scenario = scenario_id;
  d.sample = sample;
  d.baseline = st.reference == ReferenceMode::baseline;
  d.test = draw_crossing(st, scenario_id, sample, Role::test, 0);
  d.reference = draw_crossing(st, scenario_id, sample, Role::reference, 0);
  return d;
}

CrossingDraw baseline_reference(const Study& st, std::size_t speed, std::size_t track, std::uint32_t k) {
  using P = random::Purpose;
  const std::uint64_t g = baseline_group(st, speed, track);
  CrossingDraw r;
  r.speed_kmh = st.speeds_kmh[speed];
  r.payload = 1.0;
  r.ei_factor = 1.0;
  r.track = st.track_classes[track];
  r.damage = -1;
  r.profile = stream(st, P::irregularity_phase, g, kBaselineSample, 0, st.share_profile ? 0 : k);
  r.noise = stream(st, P::measurement_noise, g, kBaselineSample, 0, k);
  r.paired_noise = r.noise;
  return r;
}

CrossingDraw training_crossing(const Study& st, std::size_t speed, std::size_t track, std::uint32_t k) {
  using P = random::Purpose;
  const std::uint64_t g = baseline_group(st, speed, track);
  CrossingDraw d;
  d.track = st.track_classes[track];
  d.damage = -1;
  draw_conditions(st, st.speeds_kmh[speed], stream(st, P::training, g, 0, 0, k), d);
  d.noise = stream(st, P::training, g, 0, 1, k);
  d.paired_noise = d.noise;
  d.profile = st.share_profile ? baseline_reference(st, speed, track, 0).profile : stream(st, P::training, g, 0, 2, k);
  return d;
}

vtbi::ModelParams crossing_model(const Study& st, const CrossingDraw& d) {
  vtbi::ModelParams m = st.model;
  m.vehicle.speed = d.speed_kmh / 3.6;
  m.vehicle.car.body_mass *= d.payload;
  m.vehicle.car.body_inertia *= d.payload;
  m.bridge.EI *= d.ei_factor;
  // Every car a feature variant reads is recorded in the one simulation.
  for (const FeatureVariant& v : feature_variants(st))
    if (v.options.car > 0 && v.options.car != m.vehicle.instrumented_car &&
        std::find(m.vehicle.recorded_cars.begin(), m.vehicle.recorded_cars.end(), v.options.car) ==
            m.vehicle.recorded_cars.end())
      m.vehicle.recorded_cars.push_back(v.options.car);
  m.bridge.damage.clear();
  if (d.damage >= 0)
    for (const auto& r : crossing_damage(st, d))
      if (r.severity > 0.0) m.bridge.damage.push_back(r);
  return m;
}

CrossingWindows::CrossingWindows(const Study& st) : study_(st) {
  CrossingDraw d;
  d.speed_kmh = st.speeds_kmh.front();
  const vtbi::System sys(crossing_model(st, d));
  x0_ = sys.bridge_start();
  x1_ = sys.bridge_end();
  end_ = sys.crossing_end_position();
  const auto& v = sys.params().vehicle;
  for (const FeatureVariant& f : feature_variants(st)) {
    // System::body_centre_time's offset of car f.options.car (0: the instrumented one).
    double offset = 0.0;
    if (v.model == vtbi::VehicleModel::car10) {
      const auto& c = v.car;
      const int k = f.options.car > 0 ? f.options.car : v.instrumented_car;
      offset = (k - 1) * c.pitch() + 0.5 * c.axle_spacing + 0.5 * c.bogie_spacing;
    }
    offset_.push_back(offset);
    framing_.push_back(f.options.bridge_framing());
  }
}

std::vector<std::uint64_t> CrossingWindows::at(double speed_kmh) const {
  const double speed = speed_kmh / 3.6;  // crossing_model's
  // crossing_steps: the record holds ceil(T / dt) + 1 samples, T = crossing_end_time.
  const double T = end_ / speed;
  const auto samples = static_cast<std::size_t>(static_cast<long>(std::ceil(T / study_.newmark.dt - 1e-9)) + 1);
  std::vector<std::uint64_t> out;
  for (std::size_t i = 0; i < framing_.size(); ++i) {
    const double t0 = (x0_ + offset_[i]) / speed, t1 = (x1_ + offset_[i]) / speed;
    try {
      out.push_back(signal::bridge_aligned_framing(1.0 / study_.newmark.dt, t0, t1, x1_ - x0_, samples,
                                                   framing_[i])
                        .framing.window);
    } catch (const std::invalid_argument&) {
      out.push_back(0);
    }
  }
  return out;
}

irregularity::Profile crossing_profile(const Study& st, const CrossingDraw& d, double x_end) {
  if (d.track == TrackClass::none) return irregularity::Profile{};
  const auto psd = d.track == TrackClass::low ? irregularity::GermanPsd::low_disturbance()
                                              : irregularity::GermanPsd::high_disturbance();
  return irregularity::Profile::from_psd(psd, random::Stream(d.profile), 0.0, x_end, st.synthesis);
}

}  // namespace driveby::montecarlo
