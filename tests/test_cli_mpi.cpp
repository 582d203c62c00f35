// `mpirun -n R driveby study` (montecarlo/cluster/study_mpi.hpp, docs/cluster.md): the
// same samples.csv, crossings.csv, scenarios.csv and study.json results as
// one process for R = 1, 2, 3 ranks with 1 or 2 threads; stopped by the test
// hook, by SIGTERM to mpirun or by a signal to one worker alone, the job ends
// with a contiguous prefix that --resume (under any R) completes to the same
// bytes; bad inputs and ranks that differ exit 2 with one message; peak
// memory per rank does not grow with the samples. Built only with MPI
// (DRIVEBY_MPIEXEC); the launcher options are OpenMPI's.
#ifdef DRIVEBY_MPIEXEC

#include "cli_harness.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

/// The tiny study of the single-process tests (one car, bare 45 m bridge,
/// healthy and 25 %), `samples` per scenario.
std::string tiny_study(int samples) {
  return "[study]\nseed = 7\nsamples = " + std::to_string(samples) +
         "\n[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 22.5, severity = 0.25 }]\n"
         "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
         "payload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n"
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n";
}

/// A short (15 m) bridge, so a crossing takes milliseconds, with `extra`
/// appended: feature variants, assessments, scores.
std::string short_study(int samples, const std::string& extra) {
  return "[study]\nseed = 11\nsamples = " + std::to_string(samples) +
         "\n[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"none\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 7.5, severity = 0.25 }]\n"
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n[bridge]\nspan = 15\n"
         "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
         "payload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n" +
         extra;
}

/// Two variants, n = 1 and 2, every score kind: SampleResult::assessments and
/// their scores travel between the ranks.
std::string scores_study(int samples) {
  return short_study(samples,
                     "[[features]]\nname = \"paper\"\nframes = 4\nnoise = 0.05\n"
                     "[[features]]\nname = \"low\"\nframes = 4\nfilters = 20\nfmax = 15\nnoise = 0.05\n"
                     "[assessment]\ncrossings = [1, 2]\n"
                     "[scores]\ntraining_crossings = 12\nkinds = [\"di\", \"mahalanobis\", \"pca\", \"regressed\"]\n");
}

/// The launcher line: every rank may run several threads (no binding).
std::string mpirun(int ranks) {
  return std::string(DRIVEBY_MPIEXEC) + " -n " + std::to_string(ranks) +
         " --oversubscribe --allow-run-as-root --bind-to none";
}

/// study.json without what differs between runs (runs[]: times, ranks, threads).
nlohmann::json results_meta(const fs::path& out) {
  nlohmann::json j = nlohmann::json::parse(slurp(out / "study.json"));
  j.erase("runs");
  return j;
}

/// Exit code, or 128 + signal.
int exit_code(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status); }

class MpiStudy : public driveby::test::ScratchDirTest {
 protected:
  MpiStudy() : ScratchDirTest("mpi_") {}

  /// `mpirun -n ranks driveby study ARGS --quiet` (killed after 120 s: a hang fails, never blocks).
  CommandResult run(int ranks, const std::string& args, const std::string& env = "") {
    const fs::path out = dir_ / "mpi_stdout.txt", err = dir_ / "mpi_stderr.txt";
    const std::string cmd = env + " timeout -k 5 120 " + mpirun(ranks) + " '" + DRIVEBY_BINARY + "' study " + args +
                            " --quiet > '" + out.string() + "' 2> '" + err.string() + "'";
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
  }
  /// One process, no MPI: the bytes every job must reproduce.
  fs::path alone(const fs::path& cfg, const std::string& name) {
    const fs::path out = dir_ / name;
    const CommandResult r = driveby::test::run_driveby("study " + cfg.string() + " --out " + out.string() +
                                                       " --threads 2 --quiet", dir_);
    EXPECT_EQ(r.code, 0) << r.err;
    return out;
  }
  static void expect_same_results(const fs::path& a, const fs::path& b) {
    for (const char* f : {"samples.csv", "crossings.csv", "scenarios.csv"})
      EXPECT_TRUE(slurp(a / f) == slurp(b / f)) << b / f << " differs from " << a / f;
    EXPECT_EQ(results_meta(a), results_meta(b)) << b / "study.json";
  }

  /// mpirun in the background (its own pid, no shell), output to `log`.
  pid_t spawn(int ranks, const std::vector<std::string>& study_args, const fs::path& log) {
    std::istringstream launcher(mpirun(ranks));
    std::vector<std::string> all{std::istream_iterator<std::string>(launcher), std::istream_iterator<std::string>()};
    all.push_back(DRIVEBY_BINARY);
    all.push_back("study");
    all.insert(all.end(), study_args.begin(), study_args.end());
    all.push_back("--quiet");
    return driveby::test::spawn_logged(all, log);
  }
  /// Waits up to `seconds` for `pid`; a job that does not end is killed and fails the test.
  static int wait_for(pid_t pid, int seconds) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
    int status = 0;
    while (::waitpid(pid, &status, WNOHANG) == 0) {
      if (std::chrono::steady_clock::now() > until) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, &status, 0);
        ADD_FAILURE() << "the MPI job did not end within " << seconds << " s (a rank waits forever?)";
        return -1;
      }
      ::usleep(20000);
    }
    return exit_code(status);
  }
  /// Waits (up to 60 s) until samples.csv in `out` holds `rows` rows after its header.
  static bool wait_for_rows(const fs::path& out, long rows) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < until) {
      const std::string s = slurp(out / "samples.csv");
      if (std::count(s.begin(), s.end(), '\n') >= rows + 1) return true;
      ::usleep(5000);
    }
    return false;
  }
  /// The pid of rank `rank` among mpirun's children (their OMPI_COMM_WORLD_RANK).
  static pid_t rank_pid(pid_t launcher, int rank) {
    std::ifstream children("/proc/" + std::to_string(launcher) + "/task/" + std::to_string(launcher) + "/children");
    const std::string want = "OMPI_COMM_WORLD_RANK=" + std::to_string(rank);
    for (pid_t child = 0; children >> child;) {
      const std::string env = slurp("/proc/" + std::to_string(child) + "/environ");
      std::istringstream vars(env);
      for (std::string v; std::getline(vars, v, '\0');)
        if (v == want) return child;
    }
    return -1;
  }
  /// samples.csv of an interrupted job is a prefix of the full one (a
  /// killed job may end in a partial row), and study.json says interrupted.
  static void expect_interrupted_prefix(const fs::path& out, const std::string& full) {
    const std::string part = slurp(out / "samples.csv");
    ASSERT_LT(part.size(), full.size()) << "the job was meant to stop early";
    EXPECT_TRUE(full.compare(0, part.size(), part) == 0) << "the interrupted job's samples.csv must be a prefix";
    EXPECT_EQ(nlohmann::json::parse(slurp(out / "study.json"))["status"], "interrupted");
  }
};

}  // namespace

TEST_F(MpiStudy, SameBytesAsOneProcessForAnyRanksAndThreads) {
  // 16 samples in chunks of 4 (--lanes 2): 4 chunks, so 3 ranks own 2, 1 and 1.
  const fs::path cfg = write("s.toml", tiny_study(8));
  const fs::path one = alone(cfg, "alone");
  for (int ranks : {1, 2, 3})
    for (int threads : {1, 2}) {
      const fs::path out = dir_ / (std::to_string(ranks) + "_ranks_" + std::to_string(threads) + "_threads");
      const CommandResult r =
          run(ranks, cfg.string() + " --out " + out.string() + " --lanes 2 --threads " + std::to_string(threads));
      ASSERT_EQ(r.code, 0) << ranks << " ranks x " << threads << " threads: " << r.err;
      expect_same_results(one, out);
      const auto run0 = nlohmann::json::parse(slurp(out / "study.json"))["runs"][0];
      EXPECT_EQ(run0["ranks"], ranks);
      EXPECT_EQ(run0["threads"], threads);
      EXPECT_EQ(run0["peak_rss_kib"].size(), static_cast<std::size_t>(ranks));
    }
  // Assessments of two variants at n = 1, 2 with every score kind, on 3 ranks.
  const fs::path scored = write("scores.toml", scores_study(6));
  const fs::path scored_one = alone(scored, "scores_alone");
  const fs::path out = dir_ / "scores_r3";
  const CommandResult r = run(3, scored.string() + " --out " + out.string() + " --lanes 1 --threads 1");
  ASSERT_EQ(r.code, 0) << r.err;
  expect_same_results(scored_one, out);
  // The ranks share the training: each of the 12 training crossings is
  // simulated once in the job, as in one process (not once per rank).
  const auto alone_run = nlohmann::json::parse(slurp(scored_one / "study.json"))["runs"][0];
  const auto job_run = nlohmann::json::parse(slurp(out / "study.json"))["runs"][0];
  EXPECT_EQ(alone_run["training_crossings"], 12);
  EXPECT_EQ(job_run["training_crossings"], 12);
}

TEST_F(MpiStudy, StoppedJobResumesUnderOtherRanksToTheSameBytes) {
  const fs::path cfg = write("s.toml", tiny_study(8));
  const fs::path one = alone(cfg, "alone");
  const std::string full = slurp(one / "samples.csv");
  const fs::path out = dir_ / "cut";
  // The test hook stops the job after 5 samples: chunks of 2 (--lanes 1) over
  // 3 ranks, the last one (rank 2's) cut to one sample.
  CommandResult r = run(3, cfg.string() + " --out " + out.string() + " --lanes 1 --threads 1",
                        "DRIVEBY_STUDY_STOP_AFTER=5");
  EXPECT_EQ(r.code, 130) << r.err;
  expect_interrupted_prefix(out, full);
  EXPECT_EQ(nlohmann::json::parse(slurp(out / "study.json"))["runs"][0]["next_sample"], 5);
  const std::string part = slurp(out / "samples.csv");
  EXPECT_EQ(std::count(part.begin(), part.end(), '\n'), 1 + 22 * 5) << "exactly the 5 samples, 22 frames each";
  r = run(2, cfg.string() + " --out " + out.string() + " --resume --threads 2");
  EXPECT_EQ(r.code, 0) << r.err;
  expect_same_results(one, out);
  EXPECT_EQ(nlohmann::json::parse(slurp(out / "study.json"))["runs"].size(), 2u);
}

TEST_F(MpiStudy, SigtermToMpirunLeavesAnInterruptedStudyThatResumes) {
  // mpirun forwards SIGTERM to the ranks and kills them 1 s later: study.json
  // says interrupted from the first signal on, and --resume drops a partial row.
  // Chunks of 4 samples (--lanes 2): with the default lanes the few chunks in
  // flight at the signal were the whole study on an idle machine. 300
  // samples: with the lane kernel's scratch on a huge page (2026-12-18), 100
  // were done before the signal took effect whenever the test ran alone.
  const fs::path cfg = write("s.toml", tiny_study(300));
  const std::string full = slurp(alone(cfg, "alone") / "samples.csv");
  const fs::path out = dir_ / "term";
  const pid_t job =
      spawn(2, {cfg.string(), "--out", out.string(), "--threads", "1", "--lanes", "2"}, dir_ / "term.log");
  ASSERT_TRUE(wait_for_rows(out, 1)) << slurp(dir_ / "term.log");
  ASSERT_EQ(::kill(job, SIGTERM), 0);
  EXPECT_NE(wait_for(job, 60), 0) << slurp(dir_ / "term.log");
  expect_interrupted_prefix(out, full);
  const CommandResult r = run(3, cfg.string() + " --out " + out.string() + " --resume --threads 1");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(slurp(out / "samples.csv") == full) << "the resumed samples.csv differs from one process's";
  EXPECT_EQ(slurp(out / "crossings.csv"), slurp(dir_ / "alone" / "crossings.csv"));
}

TEST_F(MpiStudy, AWorkerThatStopsEndsTheJobAtItsChunk) {
  // SIGTERM to rank 1 alone: it finishes and sends its chunks in flight, then
  // its end marker; rank 0 commits the prefix up to the first chunk that will
  // not come, asks the others to stop and ends the job (it must not wait).
  const fs::path cfg = write("s.toml", tiny_study(100));
  const fs::path one = alone(cfg, "alone");
  const std::string full = slurp(one / "samples.csv");
  const fs::path out = dir_ / "worker";
  const pid_t job = spawn(3, {cfg.string(), "--out", out.string(), "--threads", "1", "--lanes", "2"},
                          dir_ / "worker.log");
  ASSERT_TRUE(wait_for_rows(out, 1)) << slurp(dir_ / "worker.log");
  const pid_t rank1 = rank_pid(job, 1);
  ASSERT_GT(rank1, 0) << "rank 1 not found among mpirun's children";
  ASSERT_EQ(::kill(rank1, SIGTERM), 0);
  EXPECT_EQ(wait_for(job, 90), 130) << slurp(dir_ / "worker.log");
  expect_interrupted_prefix(out, full);
  const auto run0 = nlohmann::json::parse(slurp(out / "study.json"))["runs"][0];
  EXPECT_LT(run0["next_sample"].get<int>(), 200);
  // The prefix is whole samples of 22 frames (every rank finished its chunks in flight).
  const std::string part = slurp(out / "samples.csv");
  EXPECT_EQ(std::count(part.begin(), part.end(), '\n'), 1 + 22 * run0["next_sample"].get<long>());
  const CommandResult r = run(2, cfg.string() + " --out " + out.string() + " --resume --threads 1");
  EXPECT_EQ(r.code, 0) << r.err;
  expect_same_results(one, out);
}

TEST_F(MpiStudy, ASignalToOneRankDuringTheSharedTrainingEndsItOnEveryRank) {
  // The ranks share the training through one exchange per group, which
  // carries each rank's stop flag: SIGTERM to rank 1 alone while it trains
  // ends the training on both ranks at that exchange (rank 0 finishes its
  // share first) and the job, with no sample; a rank that left without the
  // exchange would leave rank 0 waiting in it for ever.
  const fs::path cfg = write("t.toml", scores_study(4).replace(scores_study(4).find("training_crossings = 12"), 23,
                                                                "training_crossings = 4096"));
  const fs::path out = dir_ / "training";
  const pid_t job = spawn(2, {cfg.string(), "--out", out.string(), "--threads", "1"}, dir_ / "training.log");
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (slurp(out / "study.json").find("\"running\"") == std::string::npos &&
         std::chrono::steady_clock::now() < until)
    ::usleep(5000);
  ::usleep(1000000);  // rank 1 has its plan and its signal handlers, and trains (rank 0's share alone takes ~8 s here)
  const pid_t rank1 = rank_pid(job, 1);
  ASSERT_GT(rank1, 0) << "rank 1 not found among mpirun's children";
  ASSERT_EQ(::kill(rank1, SIGTERM), 0);
  EXPECT_NE(wait_for(job, 90), 0) << slurp(dir_ / "training.log");
  const auto meta = nlohmann::json::parse(slurp(out / "study.json"));
  EXPECT_EQ(meta["status"], "interrupted") << slurp(dir_ / "training.log");
  ASSERT_TRUE(meta.contains("runs") && meta["runs"].size() == 1) << slurp(dir_ / "training.log");
  EXPECT_EQ(meta["runs"][0]["samples"], 0);
  EXPECT_LT(meta["runs"][0]["training_crossings"].get<long>(), 4096);
  EXPECT_FALSE(meta["runs"][0].contains("training_failures"));
}

TEST_F(MpiStudy, RefusedInputsExitTwoOnEveryRankWithOneMessage) {
  auto errors = [](const std::string& err) {
    std::size_t n = 0;
    for (std::size_t at = err.find("error:"); at != std::string::npos; at = err.find("error:", at + 1)) ++n;
    return n;
  };
  {
    // A bad study file: every rank refuses it, rank 0 says why, nothing is written.
    std::string bad = tiny_study(4);
    bad.replace(bad.find("samples = 4"), 11, "samples = 0");
    const fs::path cfg = write("bad.toml", bad);
    const CommandResult r = run(3, cfg.string() + " --out " + (dir_ / "bad_out").string());
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("study.samples"), std::string::npos) << r.err;
    EXPECT_EQ(errors(r.err), 1u) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / "bad_out"));
  }
  {
    // --resume into another study's directory: decided on rank 0, every rank exits 2.
    const fs::path cfg = write("s.toml", tiny_study(4));
    const fs::path out = dir_ / "theirs";
    ASSERT_EQ(run(2, cfg.string() + " --out " + out.string(), "DRIVEBY_STUDY_STOP_AFTER=2").code, 130);
    const std::string csv = slurp(out / "samples.csv"), meta = slurp(out / "study.json");
    std::string other = tiny_study(4);
    other.replace(other.find("seed = 7"), 8, "seed = 8");
    const fs::path cfg2 = write("other.toml", other);
    const CommandResult r = run(3, cfg2.string() + " --out " + out.string() + " --resume");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("another study"), std::string::npos) << r.err;
    EXPECT_EQ(errors(r.err), 1u) << r.err;
    EXPECT_EQ(slurp(out / "samples.csv"), csv);
    EXPECT_EQ(slurp(out / "study.json"), meta);
  }
  {
    // Ranks that would compute other numbers (another lane kernel) or other
    // chunks (another --lanes) are refused before anything is written.
    const fs::path cfg = write("s.toml", tiny_study(4));
    for (const std::string& second : {std::string("env DRIVEBY_SIMD=sse2 '") + DRIVEBY_BINARY + "' study " +
                                          cfg.string() + " --out " + (dir_ / "mixed").string(),
                                      std::string("'") + DRIVEBY_BINARY + "' study " + cfg.string() + " --out " +
                                          (dir_ / "mixed").string() + " --lanes 3"}) {
      const std::string cmd = "timeout -k 5 120 " + mpirun(1) + " '" + DRIVEBY_BINARY + "' study " + cfg.string() +
                              " --out " + (dir_ / "mixed").string() + " : -n 1 " + second + " > /dev/null 2> '" +
                              (dir_ / "mixed.err").string() + "'";
      const int status = std::system(cmd.c_str());
      const std::string err = slurp(dir_ / "mixed.err");
      EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 2) << err;
      EXPECT_NE(err.find("rank 1 of 2"), std::string::npos) << err;
      EXPECT_EQ(errors(err), 1u) << err;
      EXPECT_FALSE(fs::exists(dir_ / "mixed"));
    }
  }
}

TEST_F(MpiStudy, PeakMemoryPerRankDoesNotGrowWithTheSamples) {
  // 500 and 5,000 samples of the short bridge with eight feature variants
  // (about 2 KiB per finished sample in memory) on 2 ranks x 1 thread: a
  // rank that kept its chunks, or let rank 0's lag pile up in its send
  // queue, would grow by megabytes (seen: +5.5 MiB on the worker with an
  // unbounded send window). The feature pipeline's extractor per window
  // length (speed jitter) must stay small for this to hold: when each kept
  // its own FFT plan and bank the worker grew by up to 2.1 MiB here.
  std::string variants;
  for (const char* v : {"a", "b", "c", "d", "e", "f", "g", "h"})
    variants += std::string("[[features]]\nname = \"") + v + "\"\nframes = 4\n";
  std::vector<std::vector<long>> rss;
  for (int samples : {250, 2500}) {
    const fs::path cfg = write(std::to_string(samples) + "_samples.toml", short_study(samples, variants));
    const fs::path out = dir_ / (std::to_string(samples) + "_samples");
    const CommandResult r = run(2, cfg.string() + " --out " + out.string() + " --threads 1");
    ASSERT_EQ(r.code, 0) << r.err;
    rss.push_back(nlohmann::json::parse(slurp(out / "study.json"))["runs"][0]["peak_rss_kib"].get<std::vector<long>>());
    ASSERT_EQ(rss.back().size(), 2u);
  }
  for (std::size_t rank = 0; rank < 2; ++rank)
    EXPECT_LT(rss[1][rank] - rss[0][rank], 2048) << "rank " << rank << ": peak RSS " << rss[0][rank] << " KiB at 500 "
                                                 << "samples, " << rss[1][rank] << " KiB at 5000";
}

#endif  // DRIVEBY_MPIEXEC
