#pragma once
// A study over the ranks of an MPI job (docs/cluster.md): `mpirun -n R
// driveby study ...` or `srun driveby study ...` writes the same bytes as one
// process. The engine's static partition (montecarlo::Partition) gives chunk
// k to rank k % R; every rank computes its chunks with its own threads and
// lanes, the workers (ranks > 0) send each finished chunk to rank 0, and rank
// 0 alone writes: before committing its own chunk k it receives every chunk
// < k it does not own from its owner, in order, and after its own chunks it
// receives the rest. Rank 0 holds one received chunk at a time; a worker has
// at most kSendWindow chunks in flight (its commit stage waits for rank 0
// beyond that), so memory does not grow with the samples on any rank.
//
// Stopping: a rank that stops (a signal, or rank 0 telling it to) schedules
// no new chunks, sends the ones it finished and then an end marker, so rank 0
// never waits for a chunk that will not come; rank 0 commits the contiguous
// prefix of chunks, tells the others to stop once the prefix has ended, and
// receives (and drops) whatever they still send before the job ends.
//
// The target driveby::cluster (study_mpi.cpp, sample_wire.cpp) is built when
// CMake finds MPI. A build without MPI (DRIVEBY_MPI=OFF) links one_rank.cpp
// in its place: World is one rank and Coordinator and Worker are never
// constructed. A process that no MPI launcher started is one rank either way
// and calls nothing of MPI.
#include "montecarlo/engine.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace driveby::montecarlo::cluster {

/// The processes of this job.
struct World {
  int rank = 0;
  int size = 1;
  bool distributed() const { return size > 1; }
};

/// MPI for the life of the object, when an MPI launcher started this process
/// (its environment has OMPI_COMM_WORLD_SIZE, PMI_SIZE or PMIX_RANK):
/// MPI_Init_thread asking for MPI_THREAD_SERIALIZED (the commit stage calls
/// MPI from whichever TBB thread runs it, one call at a time), MPI_Finalize
/// at the end. A process no launcher started never initialises MPI.
class Session {
 public:
  Session(int* argc, char*** argv);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
};

/// This job's ranks; one rank without a Session. Throws
/// std::invalid_argument (bad input: exit 2) when a launcher started several
/// ranks that cannot talk to each other (a build without MPI, or no
/// Session): each would run the whole study.
World world();

/// The ranks an MPI launcher says it started (1 when none did).
inline long launched_ranks() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"})
    if (const char* s = std::getenv(v)) return std::max(1L, std::strtol(s, nullptr, 10));
  return 1;
}

/// Peak resident set of this process [KiB] (getrusage).
inline long peak_rss_kib() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;  // KiB on Linux
}

/// What each rank tells rank 0 before a study starts: the study it loaded
/// (or why it could not) and what its numbers depend on.
struct Hello {
  std::string error;            ///< why this rank cannot run the study; empty: it can
  std::string version;          ///< DRIVEBY_VERSION
  std::string instruction_set;  ///< simd::active()
  std::uint64_t lanes = 0;      ///< resolved crossings per batch
  std::string study_hash;
};

/// What rank 0 tells every rank: run these samples, or exit 2 (it printed why).
struct Plan {
  bool refused = false;
  std::uint64_t first = 0;
  std::uint64_t stop_after = std::numeric_limits<std::uint64_t>::max();
  std::uint64_t lanes = 0;
};

/// Most chunks a worker has sent that rank 0 has not received yet.
inline constexpr std::size_t kSendWindow = 2;

/// Rank 0's side of a distributed study. Calls go greet, then run, then
/// finish; refuse in place of whatever has not happened yet when rank 0
/// fails, so no worker waits for a message that will not come.
class Coordinator {
 public:
  explicit Coordinator(World world);
  ~Coordinator();
  Coordinator(const Coordinator&) = delete;
  Coordinator& operator=(const Coordinator&) = delete;

  /// Receives every worker's Hello and compares it with rank 0's own:
  /// throws std::invalid_argument naming the first rank that could not load the study
  /// or runs another version, instruction set, lane count or study (the
  /// workers are told to exit 2 first).
  void greet(const Hello& mine);
  /// Runs the study over the ranks: sends every worker the plan of `options`
  /// (first, stop_after, lanes), computes rank 0's chunks, and commits every
  /// rank's chunks in global order through `commit`, calling
  /// options.progress for the whole job after each. Sets *stop when the
  /// committed prefix ends early (a worker stopped), so rank 0 schedules no
  /// more. The summary counts the whole job: committed and next of the
  /// prefix, crossings and structures summed over the ranks (each rank
  /// learns the novelty detectors itself, so training crossings count R
  /// times), failures of the committed samples.
  montecarlo::EngineSummary run(const montecarlo::Study& study, montecarlo::EngineOptions options,
                                const montecarlo::SampleSink& commit, std::atomic<bool>* stop);
  /// Peak resident set per rank [KiB], rank 0 first: known after run.
  const std::vector<long>& peak_rss_kib() const { return rss_; }
  /// What rank 0 received and how long it took to write, after run.
  struct Stats {
    std::uint64_t received_bytes = 0;    ///< the workers' chunk messages, headers included
    std::uint64_t received_samples = 0;  ///< the samples in them that were committed
    double commit_seconds = 0.0;         ///< in the sink (rows formatted and written), every rank's chunks
  };
  const Stats& stats() const { return stats_; }
  /// Tells every worker the job's exit code (they exit with it).
  void finish(int exit_code);
  /// Rank 0 failed: the workers are told to exit 2 (before run) or with
  /// exit_code (after it). Never throws.
  void refuse(int exit_code = 2) noexcept;

 private:
  struct State;
  std::unique_ptr<State> s_;
  std::vector<long> rss_;
  Stats stats_;
};

/// A worker's side (rank > 0): greet, plan, run unless refused, finish.
class Worker {
 public:
  explicit Worker(World world);
  ~Worker();
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  void greet(const Hello& mine);
  Plan plan();
  /// Computes this rank's chunks and sends them to rank 0; stores true in
  /// *stop when rank 0 says the job stops.
  montecarlo::EngineSummary run(const montecarlo::Study& study, montecarlo::EngineOptions options,
                                std::atomic<bool>* stop);
  /// Waits for rank 0's exit code for the job.
  int finish();

 private:
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace driveby::montecarlo::cluster
