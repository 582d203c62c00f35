#pragma once
// The Monte Carlo engine: expands scenarios x samples, groups the crossings
// that share a track-bridge system into SIMD-lane batches over one
// factorisation (vtbi::FastCrossingBatch), schedules them over TBB threads
// and hands finished samples to a sink strictly in sample order.
//
// Scheduling: the samples (in global order g = scenario * samples + sample)
// are cut into chunks of chunk_samples() samples (2 x lanes of the paper's
// pairing). A tbb::parallel_pipeline takes chunks in order (serial stage),
// computes them in parallel (each chunk's crossings grouped by structure
// and run as lane batches, one task each), and commits them in order
// (serial stage): at most threads + 1 chunks are alive, so memory does not
// grow with the number of samples. With a Partition, a process computes
// only chunks k with k % ranks == rank (montecarlo/cluster/, the MPI
// driver, shares a study so).
// Factorised structures are cached (16 entries, oldest dropped first): a
// (damage, EI) key is factorised once while it is cached, by the first
// batch that needs it, however many threads ask at once (the
// others wait for that build); EngineSummary::structures_factorised counts
// the builds. Crossings of a random damage case (each sample its own
// damage) are grouped on the healthy structure of their EI factor; a lane
// the group's batch does not accept (FastCrossingBatch::accepts) runs on a
// batch factorised for its sample's own system, cached like any other.
//
// One stage per file: engine.cpp the pipeline (run_study), crossing_context
// the batches, the cache and each crossing's MFCC (or mel energies),
// assessment the references, the detectors' training and each sample's DIs
// and scores, study_checks the checks before any crossing runs (check_study).
//
// Every crossing's numbers are bit-identical whatever lane it rides in and
// whatever else shares its batch (kernel property), and every draw is a
// pure function of its ids (study.hpp): the committed results do not depend
// on threads, lanes or execution order.
#include "kernels/cuda/crossing_batch.hpp"
#include "montecarlo/study.hpp"

#include <Eigen/Core>

#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace driveby::montecarlo {

/// A learned novelty detector of one frame of one (variant, n, speed, track
/// class). The learner comes from the caller (apps/ wires stats/novelty):
/// the montecarlo layer does not depend on stats.
class FrameScorer {
 public:
  virtual ~FrameScorer() = default;
  /// Score of one assessment's coefficient vector of that frame, given its
  /// covariates (mean speed in km/h, mean measured payload factor).
  virtual double score(const Eigen::Ref<const Eigen::VectorXd>& x,
                       const Eigen::Ref<const Eigen::VectorXd>& covariates) const = 0;
};

/// Learns `kind` from the training vectors of one frame (m x K, one per
/// disjoint group of n training crossings) and their covariates (m x 2:
/// speed in km/h, measured payload factor); throws std::invalid_argument
/// when it cannot.
using ScoreLearner = std::function<std::unique_ptr<const FrameScorer>(
    ScoreKind kind, const Eigen::MatrixXd& training, const Eigen::MatrixXd& covariates, const Scores& scores)>;

/// A learned detector of a whole assessment (every frame at once) of one
/// (variant, speed, track class), the same for every n: ScoreKind::joint.
class AssessmentScorer {
 public:
  virtual ~AssessmentScorer() = default;
  /// `coefficients`: the mean of the assessment's crossings' F x K MFCC,
  /// frame-major (index j K + k); `covariates`: one row per crossing used
  /// (speed in km/h, measured payload factor).
  virtual double score(const Eigen::Ref<const Eigen::VectorXd>& coefficients,
                       const Eigen::Ref<const Eigen::MatrixXd>& covariates) const = 0;
};

/// Learns the joint detector from ONE row per training crossing (N x F K,
/// frame-major, not group means) and its covariates (N x 2); throws
/// std::invalid_argument when it cannot.
using JointLearner = std::function<std::unique_ptr<const AssessmentScorer>(
    const Eigen::MatrixXd& training, const Eigen::MatrixXd& covariates, const Scores& scores)>;

/// The DI of one (feature variant, n) of a sample.
struct AssessmentResult {
  std::size_t variant = 0;      ///< index into feature_variants(study)
  std::uint64_t crossings = 1;  ///< n: test crossings averaged
  bool ok = true;
  std::string message;
  std::vector<double> di;
  std::vector<double> position;
  /// Per study.scores.kinds (in order), per frame; empty without [scores].
  /// A joint score is one number per assessment, written in every frame.
  std::vector<std::vector<double>> scores;
};

struct SampleResult {
  std::uint64_t index = 0;     ///< global index: scenario * samples + sample
  SampleDraw draw;
  bool ok = true;
  std::string message;         ///< why not ok
  std::vector<double> di;      ///< per frame
  std::vector<double> position;///< frame positions on the bridge [m]
  std::vector<std::vector<double>> scores;  ///< as AssessmentResult::scores, for the one assessment
  /// Several (variant, n): one entry each, variants in study order, n
  /// ascending (then ok/di/position above are unused). Empty: the one
  /// assessment is ok/di/position.
  std::vector<AssessmentResult> assessments;
  /// With EngineOptions::keep_crossing_mfcc only: the MFCC (F x K_v) of
  /// every feature variant v of each test crossing k (the crossings.csv rows
  /// of role test, index k) at crossing_mfcc[v x T + k], T test crossings per
  /// sample; an empty matrix for a crossing that failed (samples.h5's
  /// /features).
  std::vector<Eigen::MatrixXd> crossing_mfcc;
  /// Samples per frame of crossing_mfcc[i] (0 for a crossing that failed):
  /// the bridge framing's window steps with the speed unless fixed_window is
  /// set.
  std::vector<std::uint64_t> crossing_windows;
};

struct Progress {
  std::uint64_t done = 0;       ///< samples committed (including those of an earlier run)
  std::uint64_t total = 0;
  std::uint64_t done_this_run = 0;
  std::uint64_t crossings = 0;  ///< crossings integrated in this run
  double elapsed = 0.0;         ///< s, this run
};

/// A static share of the chunks among cooperating processes (the MPI ranks
/// of montecarlo/cluster/study_mpi): chunk k, the samples [first + k c, first + (k + 1) c)
/// with c = chunk_samples(study, lanes), is computed by rank k % ranks. A
/// rank's sink receives its own chunks only, in order; every rank must use
/// the same study, lanes, first and stop_after, or the chunks do not tile.
struct Partition {
  int rank = 0;
  int ranks = 1;
  /// The problem's key is "rank" (of `ranks`).
  bool IsValid(Problem* problem = nullptr) const;
};

/// One training crossing of the novelty scores as the detectors see it:
/// what a rank that simulated it hands to the others (share_training).
struct TrainingCrossing {
  bool ok = false;
  std::string message;                  ///< why it failed
  /// Per feature variant, as the crossing left it: its MFCC (F x K), or its
  /// mel filter energies (F x M) for an energy average.
  std::vector<Eigen::MatrixXd> mfcc_or_energies;
  std::vector<std::size_t> window;      ///< per variant: samples per frame
};

/// Completes the training set of one (speed, track class) group across the
/// ranks: on entry, this rank's crossings j with j % ranks == rank are
/// filled; on return, all of them, the same on every rank (so every rank
/// learns the same detectors as one process would). `stopped` says whether
/// this rank was asked to stop; the result, whether any rank was (then every
/// rank ends its training there). Called for every group on every rank, in
/// the same order.
using TrainingExchange = std::function<bool(std::vector<TrainingCrossing>& set, bool stopped)>;

struct EngineOptions {
  int threads = 1;
  std::size_t lanes = 0;                 ///< crossings per batch; 0 = FastCrossingBatch::default_lanes() (cuda: cuda::kDefaultLanes)
  /// Where the crossings are integrated: the CPU lane kernels, or the GPU
  /// (vtbi::cuda::CrossingBatch; the noise, MFCC and DI stay on the CPU).
  vtbi::Device device = vtbi::Device::cpu;
  std::uint64_t first = 0;               ///< first global sample index to compute (resume)
  std::uint64_t stop_after = std::numeric_limits<std::uint64_t>::max();  ///< test hook: stop after this many committed in this run
  const std::atomic<bool>* stop = nullptr;  ///< set (e.g. by SIGINT): schedule no more chunks
  std::function<void(const Progress&)> progress;  ///< after every commit, on the committing thread
  Partition partition;                   ///< this process's chunks (all of them by default)
  /// Required when study.scores.enabled(): learns the detectors.
  ScoreLearner learner;
  /// Required when study.scores.has(ScoreKind::joint).
  JointLearner joint_learner;
  /// Keep every test crossing's MFCC in SampleResult::crossing_mfcc
  /// (samples.h5 /features); off, nothing is copied.
  bool keep_crossing_mfcc = false;
  /// With a partition of several ranks: each rank simulates its share of the
  /// training crossings and this completes the set (montecarlo/cluster/study_mpi: an
  /// MPI_Allgatherv). Empty: every rank simulates all of them.
  TrainingExchange share_training;
};

/// Receives finished samples, in global order, one call at a time.
using SampleSink = std::function<void(std::span<const SampleResult>)>;

/// Counts of this process; with a partition of several ranks, `next` is the
/// end of this rank's last committed chunk and `interrupted` compares it with
/// the total: the caller that gathers the ranks combines them.
struct EngineSummary {
  std::uint64_t committed = 0;  ///< samples committed in this run
  std::uint64_t next = 0;       ///< first global index not committed
  std::uint64_t total = 0;
  std::uint64_t crossings = 0;  ///< crossings integrated (baseline references included)
  std::uint64_t failures = 0;   ///< samples whose crossing or features failed
  double wall_seconds = 0.0;
  bool interrupted = false;
  std::size_t lanes = 0;
  std::size_t structures_factorised = 0;
  std::uint64_t training_crossings = 0;  ///< of the novelty scores this process simulated (in `crossings` too)
  double training_seconds = 0.0;         ///< simulating them and learning the detectors
  double scoring_seconds = 0.0;          ///< scoring every assessment, summed over threads
  /// Detectors that could not be learned ("speed 144 km/h, track low,
  /// feature f, n = 4: why"): then no sample is run (committed = 0), the
  /// same on every rank, since the study has no result for its scores.
  std::vector<std::string> training_failures;
};

/// Samples per chunk, the unit the engine schedules, commits and partitions:
/// about 4 x lanes crossings (2 x lanes samples of the paper's pairing),
/// fewer samples when a sample has many crossings.
std::uint64_t chunk_samples(const Study& study, std::size_t lanes);

/// Runs samples [options.first, total) of the study (this rank's chunks of them).
EngineSummary run_study(const Study& study, const EngineOptions& options, const SampleSink& sink);

/// Study::IsValid, throwing std::invalid_argument ("KEY: what") when it is not.
void check_study(const Study& study);

/// Front-axle position at the end of a crossing (+ 1 m): every profile covers [0, x_end].
double profile_end(const Study& study);

}  // namespace driveby::montecarlo
