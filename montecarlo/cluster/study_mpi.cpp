// The MPI driver of a study (the protocol: study_mpi.hpp, docs/cluster.md).
// Every message goes over a duplicate of MPI_COMM_WORLD, point to point,
// whose order MPI keeps per pair of ranks: a worker's chunks and its end
// marker arrive at rank 0 in the order it sent them, and rank 0's stop
// request reaches a worker before its exit code. Built only with MPI
// (one_rank.cpp stands in without it).
#include "montecarlo/cluster/study_mpi.hpp"

#include "montecarlo/cluster/sample_wire.hpp"

#include <mpi.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <string_view>

namespace driveby::montecarlo::cluster {

namespace mc = driveby::montecarlo;

// The messages of the start (study_mpi.hpp), member by member as the samples.
template <>
struct FieldList<Hello> {
  static constexpr auto members =
      std::tuple{&Hello::error, &Hello::version, &Hello::instruction_set, &Hello::lanes, &Hello::study_hash};
};
template <>
struct FieldList<Plan> {
  static constexpr auto members = std::tuple{&Plan::refused, &Plan::first, &Plan::stop_after, &Plan::lanes};
};
static_assert(lists_every_member<Hello>(), "cluster::Hello has a member that FieldList<Hello> (study_mpi.cpp) does not list");
static_assert(lists_every_member<Plan>(), "cluster::Plan has a member that FieldList<Plan> (study_mpi.cpp) does not list");

namespace {

bool launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMI_RANK", "PMIX_RANK"})
    if (std::getenv(v)) return true;
  return false;
}

MPI_Comm g_comm = MPI_COMM_NULL;
World g_world;

enum Tag : int { kHello = 1, kPlan, kData, kEnd, kStop, kExit };

using Clock = std::chrono::steady_clock;

void send(const std::string& bytes, int to, int tag) {
  if (bytes.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw std::runtime_error("MPI message of " + std::to_string(bytes.size()) + " bytes (at most 2^31 - 1)");
  MPI_Send(bytes.data(), static_cast<int>(bytes.size()), MPI_BYTE, to, tag, g_comm);
}

/// The next message from `from` (any tag, MPI's order), its tag in *tag.
std::string receive(int from, int* tag) {
  MPI_Status st;
  MPI_Probe(from, MPI_ANY_TAG, g_comm, &st);
  int n = 0;
  MPI_Get_count(&st, MPI_BYTE, &n);
  std::string bytes(static_cast<std::size_t>(n), '\0');
  MPI_Recv(bytes.data(), n, MPI_BYTE, st.MPI_SOURCE, st.MPI_TAG, g_comm, MPI_STATUS_IGNORE);
  *tag = st.MPI_TAG;
  return bytes;
}

std::string receive(int from, Tag expected) {
  int tag = 0;
  std::string bytes = receive(from, &tag);
  if (tag != expected)
    throw std::runtime_error("MPI: rank " + std::to_string(from) + " sent message " + std::to_string(tag) +
                             ", expected " + std::to_string(expected));
  return bytes;
}

/// EngineOptions::share_training across the ranks: each rank's training
/// crossings (j % ranks == rank) and its stop flag to every rank, in one
/// MPI_Allgatherv per (speed, track class) group.
bool exchange_training(std::vector<mc::TrainingCrossing>& set, bool stopped, const World& w) {
  std::string mine;
  wire::append_value<std::uint8_t>(mine, stopped);
  const auto R = static_cast<std::size_t>(w.size);
  for (std::size_t j = static_cast<std::size_t>(w.rank); j < set.size(); j += R) wire::append_training(mine, j, set[j]);
  constexpr auto kMax = static_cast<std::size_t>(std::numeric_limits<int>::max());
  if (mine.size() > kMax)
    throw std::runtime_error("training crossings of " + std::to_string(mine.size()) + " bytes on one rank (an MPI " +
                             "message holds at most 2^31 - 1): lower scores.training_crossings or use more ranks");
  const int n = static_cast<int>(mine.size());
  std::vector<int> sizes(R), at(R);
  MPI_Allgather(&n, 1, MPI_INT, sizes.data(), 1, MPI_INT, g_comm);
  std::size_t total = 0;
  for (std::size_t r = 0; r < R; ++r) {
    at[r] = static_cast<int>(total);
    total += static_cast<std::size_t>(sizes[r]);
    if (total > kMax)
      throw std::runtime_error("training crossings of " + std::to_string(total) + "+ bytes across the ranks (at most " +
                               "2^31 - 1 in one exchange): lower scores.training_crossings");
  }
  std::string all(total, '\0');
  MPI_Allgatherv(mine.data(), n, MPI_BYTE, all.data(), sizes.data(), at.data(), MPI_BYTE, g_comm);
  bool any = false;
  for (std::size_t r = 0; r < R; ++r) {
    const std::string_view part(all.data() + at[r], static_cast<std::size_t>(sizes[r]));
    std::size_t pos = 0;
    any = wire::read_value<std::uint8_t>(part, pos) != 0 || any;
    if (r == static_cast<std::size_t>(w.rank)) continue;  // this rank's own are in place
    while (pos < part.size()) wire::read_training(part, pos, set);
  }
  return any;
}

/// An error past the point where the ranks can agree on an exit code: the
/// job ends (MPI_Abort kills every rank), which leaves the written prefix
/// resumable, as a killed single process does.
[[noreturn]] void abort_job(const char* what) {
  std::fprintf(stderr, "driveby study: rank %d: internal error: %s; aborting the MPI job (--resume continues)\n",
               g_world.rank, what);
  MPI_Abort(MPI_COMM_WORLD, 1);
  std::abort();
}

/// A message of the start or the end as bytes (its FieldList, or its bytes
/// when it is a plain value), and back.
template <class T>
std::string to_bytes(const T& v) {
  std::string b;
  wire::append(b, v);
  return b;
}
template <class T>
T from_bytes(const std::string& bytes) {
  std::size_t pos = 0;
  return wire::read<T>(bytes, pos);
}

/// A worker's end marker: the chunk it would have sent next and its counts
/// (plain values: it travels as its bytes, every member with it).
struct End {
  std::uint64_t next_chunk = 0, crossings = 0, structures = 0, training_crossings = 0;
  long rss_kib = 0;
};
/// The chunks of a run every rank agrees on (the engine's own arithmetic).
struct Chunks {
  std::uint64_t total = 0, first = 0, limit = 0, size = 1, count = 0;
  Chunks(const mc::Study& st, const mc::EngineOptions& eo)
      : total(mc::total_samples(st)), first(std::min(eo.first, total)),
        limit(eo.stop_after >= total - first ? total : first + eo.stop_after),
        size(mc::chunk_samples(st, eo.lanes)), count((limit - first + size - 1) / size) {}
  std::uint64_t of(std::span<const mc::SampleResult> rs) const { return (rs.front().index - first) / size; }
  std::uint64_t begin(std::uint64_t k) const { return first + k * size; }
  std::uint64_t end(std::uint64_t k) const { return std::min(limit, begin(k) + size); }
};

}  // namespace

Session::Session(int* argc, char*** argv) {
  if (!launched_by_mpi()) return;
  int provided = MPI_THREAD_SINGLE;
  MPI_Init_thread(argc, argv, MPI_THREAD_SERIALIZED, &provided);
  if (provided < MPI_THREAD_SERIALIZED) {
    std::fprintf(stderr, "driveby: this MPI library gives thread level %d, below MPI_THREAD_SERIALIZED, which a "
                         "study needs (its commit stage runs on a TBB thread)\n", provided);
    MPI_Abort(MPI_COMM_WORLD, 2);
  }
  MPI_Comm_dup(MPI_COMM_WORLD, &g_comm);
  MPI_Comm_rank(g_comm, &g_world.rank);
  MPI_Comm_size(g_comm, &g_world.size);
}

Session::~Session() {
  if (g_comm == MPI_COMM_NULL) return;
  MPI_Comm_free(&g_comm);
  MPI_Finalize();
}

World world() {
  if (g_comm != MPI_COMM_NULL) return g_world;
  if (launched_ranks() > 1)
    throw std::invalid_argument("started as one of " + std::to_string(launched_ranks()) +
                     " ranks by an MPI launcher, but MPI was not initialised in this process (no cluster::Session): "
                     "every rank would run the whole study");
  return {};
}

// ---- rank 0 ----------------------------------------------------------------

struct Coordinator::State {
  World world;
  enum class Stage { start, greeted, running, ran, finished } stage = Stage::start;
  void send_all(const std::string& bytes, int tag) const {
    for (int w = 1; w < world.size; ++w) send(bytes, w, tag);
  }
};

Coordinator::Coordinator(World w) : s_(std::make_unique<State>()) { s_->world = w; }
Coordinator::~Coordinator() = default;

void Coordinator::greet(const Hello& mine) {
  std::vector<Hello> theirs;
  for (int w = 1; w < s_->world.size; ++w) theirs.push_back(from_bytes<Hello>(receive(w, kHello)));
  s_->stage = State::Stage::greeted;
  std::string why;
  for (int w = 1; w < s_->world.size && why.empty(); ++w) {
    const Hello& h = theirs[static_cast<std::size_t>(w - 1)];
    const std::string rank = "rank " + std::to_string(w) + " of " + std::to_string(s_->world.size);
    if (!h.error.empty()) {
      why = rank + " cannot run the study: " + h.error;
    } else if (h.version != mine.version || h.instruction_set != mine.instruction_set || h.lanes != mine.lanes ||
               h.study_hash != mine.study_hash) {
      auto what = [](const Hello& x) {
        return "driveby " + x.version + ", " + x.instruction_set + " lane kernel, " + std::to_string(x.lanes) +
               " lanes, study_hash " + x.study_hash;
      };
      why = rank + " runs " + what(h) + "; rank 0 runs " + what(mine) +
            ": every rank must run the same driveby build, lane kernel (DRIVEBY_SIMD), --lanes and study file, or "
            "the samples would not be those of one process";
    }
  }
  if (!why.empty()) {
    refuse(2);
    throw std::invalid_argument(why + " (nothing was changed)");
  }
}

void Coordinator::refuse(int exit_code) noexcept {
  try {
    switch (s_->stage) {
      case State::Stage::start:
        for (int w = 1; w < s_->world.size; ++w) (void)receive(w, kHello);
        [[fallthrough]];
      case State::Stage::greeted: {
        Plan p;
        p.refused = true;
        s_->send_all(to_bytes(p), kPlan);
        break;
      }
      case State::Stage::running:
        abort_job("rank 0 failed while the ranks were running");
      case State::Stage::ran:
        finish(exit_code);
        break;
      case State::Stage::finished:
        break;
    }
  } catch (const std::exception& e) {
    abort_job(e.what());
  }
  s_->stage = State::Stage::finished;
}

void Coordinator::finish(int exit_code) {
  std::string b;
  wire::append_value(b, exit_code);
  s_->send_all(b, kExit);
  s_->stage = State::Stage::finished;
}

mc::EngineSummary Coordinator::run(const mc::Study& st, mc::EngineOptions eo, const mc::SampleSink& commit,
                                   std::atomic<bool>* stop) {
  State& s = *s_;
  const int R = s.world.size;
  s.send_all(to_bytes(Plan{false, eo.first, eo.stop_after, eo.lanes}), kPlan);
  s.stage = State::Stage::running;
  try {
    const auto start = Clock::now();
    const Chunks chunks(st, eo);
    const auto ranks = static_cast<std::size_t>(R);
    std::vector<std::uint64_t> crossings(ranks, 0), structures(ranks, 0), training(ranks, 0);
    std::vector<char> ended(ranks, 0);
    rss_.assign(ranks, 0);
    std::uint64_t next = 0;  // the next chunk to commit
    std::uint64_t committed = 0, failures = 0, reported = 0;
    bool broken = false;     // the committed prefix has ended: a chunk will not come
    bool told = false;       // the workers were asked to stop
    const auto progress = eo.progress;

    auto tell_stop = [&] {
      if (told) return;
      told = true;
      for (int w = 1; w < R; ++w)
        if (!ended[static_cast<std::size_t>(w)]) send(std::string(), w, kStop);
    };
    auto report = [&] {
      reported = committed;
      if (progress) {
        mc::Progress p;
        p.done = chunks.first + committed;
        p.total = chunks.total;
        p.done_this_run = committed;
        p.crossings = std::accumulate(crossings.begin(), crossings.end(), std::uint64_t{0});
        p.elapsed = std::chrono::duration<double>(Clock::now() - start).count();
        progress(p);
      }
    };
    // A worker's chunk is reported at once; rank 0's own after the engine's
    // progress call, which brings rank 0's crossing count up to date.
    auto commit_chunk = [&](std::span<const mc::SampleResult> rs, bool own) {
      const auto t0 = Clock::now();
      commit(rs);
      stats_.commit_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
      for (const auto& r : rs) failures += r.ok ? 0 : 1;
      committed += rs.size();
      ++next;
      if (!own) report();
    };
    auto ended_with = [&](int w, const std::string& bytes) {
      const auto e = from_bytes<End>(bytes);
      const auto i = static_cast<std::size_t>(w);
      ended[i] = 1;
      crossings[i] = e.crossings;
      structures[i] = e.structures;
      training[i] = e.training_crossings;
      rss_[i] = e.rss_kib;
    };
    // Commits the workers' chunks [next, until) while they come; rank 0's
    // own chunk there means rank 0 stopped before computing it.
    std::string bytes;
    auto receive_until = [&](std::uint64_t until) {
      while (!broken && next < until) {
        const int owner = static_cast<int>(next % ranks);
        if (owner == 0) {
          broken = true;
          break;
        }
        int tag = 0;
        bytes = receive(owner, &tag);
        if (tag == kEnd) {
          ended_with(owner, bytes);
          broken = true;
          break;
        }
        if (tag != kData) throw std::runtime_error("rank " + std::to_string(owner) + " sent message " + std::to_string(tag));
        std::size_t pos = 0;
        const auto k = wire::read_value<std::uint64_t>(bytes, pos);
        crossings[static_cast<std::size_t>(owner)] = wire::read_value<std::uint64_t>(bytes, pos);
        const std::vector<mc::SampleResult> rs = wire::read_samples(bytes, pos);
        // A rank with another plan would tile other chunks: never commit them.
        if (k != next || rs.size() != chunks.end(k) - chunks.begin(k) || rs.front().index != chunks.begin(k))
          throw std::runtime_error("rank " + std::to_string(owner) + " sent chunk " + std::to_string(k) + " of " +
                                   std::to_string(rs.size()) + " samples from sample " +
                                   std::to_string(rs.empty() ? 0 : rs.front().index) + ", expected chunk " +
                                   std::to_string(next) + ", samples [" + std::to_string(chunks.begin(next)) + ", " +
                                   std::to_string(chunks.end(next)) + ")");
        stats_.received_bytes += bytes.size();
        stats_.received_samples += rs.size();
        commit_chunk(rs, false);
      }
      if (broken) {
        stop->store(true);
        tell_stop();
      }
    };

    eo.partition = {0, R};
    eo.share_training = [&](std::vector<mc::TrainingCrossing>& set, bool stopped) {
      return exchange_training(set, stopped, s.world);
    };
    eo.progress = [&](const mc::Progress& p) {
      crossings[0] = p.crossings;
      if (committed > reported) report();
    };
    mc::EngineSummary sum = mc::run_study(st, eo, [&](std::span<const mc::SampleResult> rs) {
      receive_until(chunks.of(rs));
      if (!broken) commit_chunk(rs, true);  // finished before the stop: written, as in one process
      if (stop->load()) tell_stop();
    });
    crossings[0] = sum.crossings;
    receive_until(chunks.count);
    // Whatever the workers still send is past the prefix: received and dropped.
    for (int w = 1; w < R; ++w)
      while (!ended[static_cast<std::size_t>(w)]) {
        int tag = 0;
        bytes = receive(w, &tag);
        if (tag == kEnd) ended_with(w, bytes);
      }
    s.stage = State::Stage::ran;
    rss_[0] = cluster::peak_rss_kib();
    sum.committed = committed;
    sum.next = std::min(chunks.limit, chunks.first + next * chunks.size);
    sum.failures = failures;
    sum.crossings = std::accumulate(crossings.begin(), crossings.end(), std::uint64_t{0});
    sum.training_crossings = std::accumulate(training.begin() + 1, training.end(), sum.training_crossings);
    sum.structures_factorised = static_cast<std::size_t>(std::accumulate(structures.begin() + 1, structures.end(),
                                                                         std::uint64_t{sum.structures_factorised}));
    sum.interrupted = sum.next < sum.total;
    sum.wall_seconds = std::chrono::duration<double>(Clock::now() - start).count();
    return sum;
  } catch (const std::exception& e) {
    abort_job(e.what());
  }
}

// ---- workers ---------------------------------------------------------------

struct Worker::State {
  World world;
};

Worker::Worker(World w) : s_(std::make_unique<State>()) { s_->world = w; }
Worker::~Worker() = default;

void Worker::greet(const Hello& mine) { send(to_bytes(mine), 0, kHello); }

Plan Worker::plan() { return from_bytes<Plan>(receive(0, kPlan)); }

mc::EngineSummary Worker::run(const mc::Study& st, mc::EngineOptions eo, std::atomic<bool>* stop) {
  try {
    const Chunks chunks(st, eo);
    const int R = s_->world.size;
    struct Pending {
      MPI_Request request = MPI_REQUEST_NULL;
      std::string bytes;  // not touched until the send completes
    };
    std::deque<Pending> pending;  // deque: elements keep their address
    std::uint64_t crossings = 0, next_chunk = static_cast<std::uint64_t>(s_->world.rank);
    eo.partition = {s_->world.rank, R};
    eo.share_training = [&](std::vector<mc::TrainingCrossing>& set, bool stopped) {
      return exchange_training(set, stopped, s_->world);
    };
    eo.progress = [&](const mc::Progress& p) { crossings = p.crossings; };
    mc::EngineSummary sum = mc::run_study(st, eo, [&](std::span<const mc::SampleResult> rs) {
      int asked = 0;
      MPI_Iprobe(0, kStop, g_comm, &asked, MPI_STATUS_IGNORE);
      if (asked) {
        MPI_Recv(nullptr, 0, MPI_BYTE, 0, kStop, g_comm, MPI_STATUS_IGNORE);
        stop->store(true);
      }
      const std::uint64_t k = chunks.of(rs);
      next_chunk = k + static_cast<std::uint64_t>(R);
      while (pending.size() >= kSendWindow) {
        MPI_Wait(&pending.front().request, MPI_STATUS_IGNORE);
        pending.pop_front();
      }
      Pending& p = pending.emplace_back();
      wire::append_value(p.bytes, k);
      wire::append_value(p.bytes, crossings);
      wire::append_samples(p.bytes, rs);
      MPI_Isend(p.bytes.data(), static_cast<int>(p.bytes.size()), MPI_BYTE, 0, kData, g_comm, &p.request);
    });
    for (Pending& p : pending) MPI_Wait(&p.request, MPI_STATUS_IGNORE);
    send(to_bytes(End{next_chunk, sum.crossings, sum.structures_factorised, sum.training_crossings, peak_rss_kib()}), 0,
         kEnd);
    return sum;
  } catch (const std::exception& e) {
    abort_job(e.what());
  }
}

int Worker::finish() {
  for (;;) {
    int tag = 0;
    const std::string bytes = receive(0, &tag);
    if (tag == kExit) {
      std::size_t pos = 0;
      return wire::read_value<int>(bytes, pos);
    }
    // kStop after this rank had ended: nothing left to stop.
  }
}

}  // namespace driveby::montecarlo::cluster
