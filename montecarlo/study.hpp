#pragma once
// A Monte Carlo study: the grid of scenarios, the samples per scenario and
// the variability model, and the draws of every sample as pure functions of
// (study seed, scenario, sample, stream purpose, substream).
//
// A sample is one pair (healthy reference crossing, test crossing) and
// yields one DI per frame. Scenario ids enumerate the grid with the damage
// case fastest: id = (speed * T + track) * D + damage. Streams
// (kernels/random/streams.hpp) of sample i of scenario s:
//   irregularity_phase  (s, i, 0) reference profile, (s, i, 1) test profile
//   operating_condition (s, i, 0) reference, (s, i, 1) test; block 0 speed
//                       jitter, block 1 payload factor, block 2 EI factor
//   measurement_noise   (s, i, 0) reference, (s, i, 1) test
//   damage_state        (s, i, 0) block 0: number of regions (count);
//                       (s, i, 1 + r) region r: block 0 position, block 1
//                       length, block 2 severity (random damage cases only;
//                       every test crossing of the sample has that damage)
// The fixed baseline reference of (speed v, track class t) uses scenario =
// v * T + t and sample = kBaselineSample with substream 0 of each purpose.
// Crossing k of a role sets the stream's crossing counter to k (crossing 0
// is the single crossing of the paper's pairing). With profile = shared
// every crossing of a sample (the references' and the tests') rides on
// reference crossing 0's profile; with independent each draws its own.
// Nothing depends on threads, lanes or the order of execution.
#include "kernels/common/problem.hpp"
#include "kernels/irregularity/profile.hpp"
#include "kernels/random/streams.hpp"
#include "kernels/signal/feature_pipeline.hpp"
#include "kernels/vtbi/newmark.hpp"
#include "kernels/vtbi/parameters.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace driveby::montecarlo {

enum class DistributionKind { fixed, normal, uniform };

/// A scalar distribution. fixed: a = value; normal: a = mean, b = sd;
/// uniform: a = min, b = max. quantum > 0 rounds every draw to the nearest
/// multiple of quantum (fewer distinct values: more crossings share a batch).
struct Distribution {
  DistributionKind kind = DistributionKind::fixed;
  double a = 0.0, b = 0.0;
  double quantum = 0.0;

  static Distribution fixed_at(double v) { return {DistributionKind::fixed, v, 0.0, 0.0}; }
  bool is_fixed() const { return kind == DistributionKind::fixed || (kind == DistributionKind::normal && b == 0.0) ||
                                 (kind == DistributionKind::uniform && a == b); }
  /// Draw from Philox block `block` of `stream` (normal: Box-Muller on words 0,
  /// 1; uniform: word 0), then quantised.
  double draw(const random::Stream& stream, std::uint64_t block) const;
  /// Bounds of every possible draw (normal: mean -/+ 8.6 sd, the largest
  /// |z| Box-Muller on 53-bit uniforms can give), before quantisation.
  double lowest() const;
  double highest() const;
  std::string describe() const;
};

/// Largest |z| of Stream::normal: sqrt(-2 ln 2^-53) = 8.57.
inline constexpr double kMaxNormal = 8.6;

enum class TrackClass { none, low, high };
std::string to_string(TrackClass t);

/// A damage region drawn per sample: each of its values from its own distribution.
struct RandomDamageRegion {
  Distribution position = Distribution::fixed_at(22.5);
  Distribution length = Distribution::fixed_at(1.2);
  Distribution severity = Distribution::fixed_at(0.0);
};

struct DamageCase {
  std::string name;
  std::vector<vtbi::DamageRegion> regions;  ///< regions of severity 0 are dropped when a model is built
  /// Non-empty: a random case. Every sample draws its own regions (then
  /// `regions` is unused): one per entry, or, with `count`, count.draw()
  /// rounded to the nearest integer regions all drawn from the one entry.
  std::vector<RandomDamageRegion> random_regions;
  std::optional<Distribution> count;
  bool healthy() const;
  bool random() const { return !random_regions.empty(); }
  /// Whether every draw of a random case gives a valid damage of `bridge`
  /// (checked over the whole support of every distribution, quantisation
  /// included); the problem's key is "count" or "regions[i].<key>" (i from 1).
  /// A fixed case's regions are the model's (vtbi::ModelParams::IsValid).
  bool IsValidFor(const vtbi::BridgeParams& bridge, Problem* problem = nullptr) const;
};

/// Smallest and largest value Distribution::draw can return, quantisation included.
double support_low(const Distribution& d);
double support_high(const Distribution& d);

enum class ReferenceMode {
  baseline,  ///< one fixed healthy crossing per (speed, track class), nominal conditions, shared by all samples
  fresh,     ///< a new healthy crossing per sample
};

/// Which noise draw a test crossing's record gets.
enum class NoisePairing {
  independent,  ///< its own stream: every recording has its own noise (physical)
  identical,    ///< the stream of reference crossing k mod reference_crossings (not physical: a reseeded generator)
};

/// One feature pipeline computed from every crossing of the study.
struct FeatureVariant {
  std::string name = "default";
  /// The pipeline's options (bridge-aligned framing only; the noise stream
  /// of each crossing comes from the study's draws).
  signal::FeatureOptions options;
  NoisePairing noise_pairing = NoisePairing::independent;
};

/// What of the crossings is averaged before Eq. 9 (MFCC or mel energies).
enum class AverageKind {
  mfcc,    ///< mean of the coefficient matrices (cepstral mean)
  energy,  ///< mean of the mel filter energies (before the log), then log and Eq. 7
};

/// Most crossings in one assessment and in one reference set: a sample
/// holds max(n) + reference_crossings crossings' MFCC (or energies) at once.
inline constexpr std::uint64_t kMaxAssessmentCrossings = 1024;

/// How many crossings one assessment combines.
struct Assessment {
  std::vector<std::uint64_t> crossings{1};  ///< n values, strictly ascending, in [1, kMaxAssessmentCrossings]
  std::uint64_t reference_crossings = 1;    ///< healthy crossings averaged into the reference
  AverageKind average = AverageKind::mfcc;
  /// Condition gates (0 = none): a test or training crossing is used only
  /// when its speed is within speed_window_kmh of its grid speed and its
  /// measured payload within payload_window of the nominal factor 1. An
  /// assessment of n averages the kept ones among its n crossings.
  double speed_window_kmh = 0.0;
  double payload_window = 0.0;
  bool gated() const { return speed_window_kmh > 0.0 || payload_window > 0.0; }
  /// Whether a crossing of measured speed / payload at grid speed `grid_kmh` passes the gates.
  bool keeps(double speed_kmh, double grid_kmh, double measured_payload) const;
  std::uint64_t max_crossings() const { return crossings.empty() ? 1 : crossings.back(); }
  /// The problem's key is the [assessment] key ("crossings", ...).
  bool IsValid(Problem* problem = nullptr) const;
};

/// The novelty scores written beside the DI (docs/novelty.md).
enum class ScoreKind { mahalanobis, pca, regressed, joint };
inline constexpr ScoreKind kScoreKinds[] = {ScoreKind::mahalanobis, ScoreKind::pca, ScoreKind::regressed,
                                            ScoreKind::joint};
/// Whether a kind scores each frame on its own (joint scores the whole assessment).
inline bool per_frame(ScoreKind k) { return k != ScoreKind::joint; }

/// The covariance of the Mahalanobis-type scores (stats/novelty Shrinkage).
enum class ShrinkageKind { none, identity, diagonal };
const char* to_string(ShrinkageKind k);
/// Most joint_order (stats/novelty kMaxJointOrder).
inline constexpr unsigned kMaxJointOrder = 3;
const char* to_string(ScoreKind k);

/// Most training crossings per (speed, track class): they are simulated and
/// held at once (N x F x K doubles per feature variant, M filters instead of
/// K for an energy average) before they are reduced to training vectors.
inline constexpr std::uint64_t kMaxTrainingCrossings = 4096;

/// [scores]: detectors learned from healthy training crossings. Absent
/// (kinds empty): no training crossings, no score columns.
struct Scores {
  std::vector<ScoreKind> kinds;        ///< in samples.csv column order; empty = none
  std::uint64_t training_crossings = 0;  ///< N per (speed, track class)
  double pca_variance = 0.99;          ///< variance fraction of the removed components, (0, 1]
  double payload_error_sd = 0.0;       ///< sd of the on-board payload measurement (absolute, factor units)
  ShrinkageKind shrinkage = ShrinkageKind::identity;  ///< of mahalanobis, regressed and joint
  unsigned joint_order = 1;            ///< total degree of joint's covariate monomials, [1, kMaxJointOrder]
  bool enabled() const { return !kinds.empty(); }
  bool has(ScoreKind k) const;
  /// Fewest training vectors (N / n for an assessment of n crossings) the per-frame kinds need.
  std::uint64_t min_vectors() const;
  /// Fewest (kept) training crossings joint needs: its terms + 3 (0 without joint).
  std::uint64_t min_joint_crossings() const;
  /// Whether valid for `assessment`; the problem's key is the [scores] key.
  bool IsValidFor(const Assessment& assessment, Problem* problem = nullptr) const;
};

struct Study {
  std::uint64_t seed = 1;
  std::uint64_t samples = 1;  ///< per scenario
  ReferenceMode reference = ReferenceMode::baseline;
  bool share_profile = true;     ///< test crossing rides on the reference's track profile
  bool share_conditions = false; ///< fresh: reference uses the test's speed / payload / EI draws
  vtbi::ModelParams model;       ///< nominal model (vehicle.speed and bridge.damage unused)
  vtbi::NewmarkOptions newmark;
  irregularity::SynthesisOptions synthesis;
  std::vector<double> speeds_kmh;
  std::vector<TrackClass> track_classes;
  std::vector<DamageCase> damage;
  Distribution speed_jitter_kmh = Distribution::fixed_at(0.0);  ///< added to the scenario speed
  Distribution payload = Distribution::fixed_at(1.0);           ///< car-body mass and inertia factor
  Distribution stiffness = Distribution::fixed_at(1.0);         ///< bridge EI factor (e.g. temperature)
  signal::FeatureOptions features;  ///< [features]: the options of the single variant when `variants` is empty
  std::vector<FeatureVariant> variants;  ///< empty = one variant 'default' with `features`, independent noise
  Assessment assessment;
  Scores scores;
  /// Whether the study can run (montecarlo/study_checks.cpp): its sections'
  /// own checks, then the nominal model, the channel, the framing and the
  /// MFCC at every grid speed and the extremes of the speed jitter. The
  /// problem's key is the study file's ("grid.damage[2].regions[1].length",
  /// "features.fmax", "vehicle.speed_kmh"); empty when the problem names no
  /// single key (its `what` then says where).
  bool IsValid(Problem* problem = nullptr) const;
};

/// The study's feature variants in study-file order (never empty).
std::vector<FeatureVariant> feature_variants(const Study& study);
/// Whether samples.csv carries the feature and crossings columns: more than
/// one variant, a variant not named 'default', or crossings other than [1].
bool multi_assessment(const Study& study);

struct Scenario {
  std::uint64_t id = 0;
  std::size_t speed = 0, track = 0, damage = 0;
};

std::vector<Scenario> scenarios(const Study& study);
Scenario scenario(const Study& study, std::uint64_t id);
std::uint64_t total_samples(const Study& study);

inline constexpr std::uint64_t kBaselineSample = ~std::uint64_t{0};

/// Everything random about one crossing.
struct CrossingDraw {
  double speed_kmh = 0.0;
  double payload = 1.0;
  double ei_factor = 1.0;
  TrackClass track = TrackClass::none;
  random::StreamId profile;  ///< unused for TrackClass::none
  random::StreamId noise;
  /// Noise of a variant with noise_pairing = identical: test crossing k
  /// takes reference crossing (k mod reference_crossings)'s noise stream.
  random::StreamId paired_noise;
  int damage = -1;           ///< index into Study::damage, -1 = healthy
  /// For a random damage case: the sample's damage_state stream (substream
  /// 0), from which crossing_damage draws the regions.
  random::StreamId damage_state;
  /// The payload factor an on-board axle-load estimate reports: payload +
  /// scores.payload_error_sd x a normal draw (block 3 of the crossing's
  /// operating-condition stream). A covariate of the regressed score only.
  double measured_payload = 1.0;
};

enum class Role { reference, test };

struct SampleDraw {
  std::uint64_t scenario = 0, sample = 0;
  bool baseline = false;     ///< reference is the baseline crossing of (speed, track)
  CrossingDraw reference, test;
};

SampleDraw draw_sample(const Study& study, std::uint64_t scenario_id, std::uint64_t sample);
/// Crossing `index` of a sample (index 0: draw_sample's). The reference role
/// of a baseline study is that of baseline_reference.
CrossingDraw draw_crossing(const Study& study, std::uint64_t scenario_id, std::uint64_t sample, Role role,
                           std::uint32_t index);
CrossingDraw baseline_reference(const Study& study, std::size_t speed, std::size_t track, std::uint32_t index = 0);
/// Training crossing `index` of (speed, track class): healthy, drawn like a
/// test crossing (speed jitter, payload, EI factor, noise) from the streams
/// of purpose `training` (scenario = baseline_group, sample 0, substream 0),
/// so it never coincides with a test or reference crossing. Its profile:
/// the baseline reference's with profile = shared, its own otherwise.
CrossingDraw training_crossing(const Study& study, std::size_t speed, std::size_t track, std::uint32_t index);
inline std::uint64_t baseline_group(const Study& study, std::size_t speed, std::size_t track) {
  return speed * study.track_classes.size() + track;
}

/// Training crossings of (speed, track class) within the gates (all of them
/// without gates): their conditions are drawn, nothing is simulated.
std::uint64_t training_kept(const Study& study, std::size_t speed, std::size_t track);
/// Test crossings (max n per sample) of global samples [begin, end) and how
/// many of them are within the gates.
struct GateCount {
  std::uint64_t crossings = 0, kept = 0;
};
GateCount test_kept(const Study& study, std::uint64_t begin, std::uint64_t end);

/// Whether any damage case of the study is random (drawn per sample).
bool random_damage(const Study& study);
/// The damage regions a sample of random case `dc` draws from `state`
/// (its damage_state stream, substream 0), severity 0 regions included.
std::vector<vtbi::DamageRegion> draw_damage(const DamageCase& dc, const random::StreamId& state);
/// The damage regions of a crossing: its case's regions, or those drawn for
/// its sample; none for a healthy crossing.
std::vector<vtbi::DamageRegion> crossing_damage(const Study& study, const CrossingDraw& draw);

/// Model parameters of one crossing.
vtbi::ModelParams crossing_model(const Study& study, const CrossingDraw& draw);

/// Samples per frame (the bridge framing's window) of each feature variant
/// for a crossing at a given speed, as the engine frames its record
/// (vtbi::crossing_framing of the crossing's system): it steps with the
/// speed unless the variant sets fixed_window, and depends on nothing else
/// a crossing draws (payload, EI factor, damage and profile leave the
/// geometry as it is). The geometry comes from the nominal system, built
/// once (assembling a system costs ~8 ms on the paper's model, too much per
/// crossing of crossings.csv); the times are those System::body_centre_time
/// and crossing_end_time compute, in the same operations.
class CrossingWindows {
 public:
  explicit CrossingWindows(const Study& study);
  /// Per variant; 0 where the frames do not fit the record (that crossing fails).
  std::vector<std::uint64_t> at(double speed_kmh) const;

 private:
  const Study& study_;
  double x0_ = 0.0, x1_ = 0.0, end_ = 0.0;  // bridge start / end, front axle at the crossing's end [m]
  std::vector<double> offset_;              // per variant: its car body centre behind the front axle [m]
  std::vector<signal::BridgeFramingOptions> framing_;  // per variant
};

/// Profile of one crossing over [0, x_end] (flat for TrackClass::none).
irregularity::Profile crossing_profile(const Study& study, const CrossingDraw& draw, double x_end);

}  // namespace driveby::montecarlo
