// `driveby study`: byte-identical samples.csv for any --threads / --lanes,
// interrupted + resumed = uninterrupted, bad study files refused with exit
// code 2 without touching existing results, draws as pure functions of ids.
#include "montecarlo/study.hpp"

#include "cli_harness.hpp"

#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
namespace mc = driveby::montecarlo;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

/// A small study: one car on the bare bridge (track model none), two
/// scenarios (healthy, 25 %) with speed jitter and payload variability.
std::string tiny_study(const std::string& study_extra = "", const std::string& extra = "") {
  return "[study]\nseed = 7\nsamples = 5\n" + study_extra +
         "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 22.5, severity = 0.25 }]\n"
         "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
         "payload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n"
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n" + extra;
}

/// tiny_study with 40 samples per scenario: runs long enough to be caught running.
std::string longer_study() {
  std::string t = tiny_study();
  return t.replace(t.find("samples = 5\n"), 12, "samples = 40\n");
}

class Study : public driveby::test::ScratchDirTest {
 protected:
  Study() : ScratchDirTest("study_") {}
  CommandResult run(const std::string& args, const std::string& env = "") {
    return driveby::test::run_driveby("study " + args + " --quiet", dir_, env);
  }
  std::string samples(const std::string& config, const std::string& name, const std::string& opts) {
    const fs::path out = dir_ / name;
    const CommandResult r = run(config + " --out " + out.string() + " " + opts);
    EXPECT_EQ(r.code, 0) << r.err;
    return slurp(out / "samples.csv");
  }
  void expect_bad(const std::string& text, const std::string& key, const std::string& what = "") {
    driveby::test::expect_study_refused(dir_, text, key, what);
  }
  /// `driveby study ARGS --quiet` in the background; stdout and stderr go to `log`.
  pid_t spawn(const std::vector<std::string>& args, const fs::path& log) {
    std::vector<std::string> all{DRIVEBY_BINARY, "study"};
    all.insert(all.end(), args.begin(), args.end());
    all.push_back("--quiet");
    return driveby::test::spawn_logged(all, log);
  }
  /// Stops `pid` (SIGSTOP) and returns once it has stopped: the signal is
  /// delivered asynchronously, and a study still running for a moment after
  /// kill() returned could write another row.
  static void stop(pid_t pid) {
    ASSERT_EQ(::kill(pid, SIGSTOP), 0);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, WUNTRACED), pid);
    ASSERT_TRUE(WIFSTOPPED(status));
  }
  /// Exit code, or 128 + signal for a process killed by a signal.
  static int wait_for(pid_t pid) {
    int status = 0;
    ::waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  /// Waits (up to 60 s) until samples.csv in `out` holds a row after its header.
  static bool wait_for_rows(const fs::path& out) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < until) {
      const std::string s = slurp(out / "samples.csv");
      if (std::count(s.begin(), s.end(), '\n') >= 2) return true;
      ::usleep(2000);
    }
    return false;
  }
  /// A study on `out` (one thread) in the background, returned once it has
  /// written a sample; its output goes to OUT.log.
  pid_t start_study(const fs::path& cfg, const fs::path& out) {
    const fs::path log = out.string() + ".log";
    const pid_t pid = spawn({cfg.string(), "--out", out.string(), "--threads", "1"}, log);
    EXPECT_TRUE(wait_for_rows(out)) << slurp(log);
    return pid;
  }
};

}  // namespace

TEST(StudyDraws, PureFunctionsOfTheIds) {
  mc::Study st;
  st.seed = 3;
  st.samples = 10;
  st.reference = mc::ReferenceMode::fresh;
  st.share_profile = false;
  st.speeds_kmh = {144, 200};
  st.track_classes = {mc::TrackClass::low};
  st.damage = {{"h", {}, {}, {}}, {"d", {{22.5, 1.2, 0.2}}, {}, {}}};
  st.speed_jitter_kmh = {mc::DistributionKind::normal, 0.0, 2.0, 0.0};
  st.payload = {mc::DistributionKind::uniform, 0.9, 1.1, 0.0};
  st.stiffness = {mc::DistributionKind::uniform, 0.98, 1.02, 0.01};
  const auto a = mc::draw_sample(st, 3, 7);
  const auto b = mc::draw_sample(st, 3, 7);
  EXPECT_EQ(a.test.speed_kmh, b.test.speed_kmh);
  EXPECT_EQ(a.test.payload, b.test.payload);
  EXPECT_NE(a.test.speed_kmh, a.reference.speed_kmh);  // independent conditions
  EXPECT_EQ(a.test.damage, 1);
  EXPECT_EQ(a.reference.damage, -1);
  EXPECT_EQ(mc::scenario(st, 3).speed, 1u);
  EXPECT_GT(a.test.speed_kmh, 200 - 8.6 * 2);
  EXPECT_LT(a.test.payload, 1.1);
  EXPECT_GT(a.test.payload, 0.9);
  // Quantised EI factor: a multiple of 0.01.
  EXPECT_NEAR(a.test.ei_factor * 100, std::round(a.test.ei_factor * 100), 1e-9);
  EXPECT_NE(a.test.profile.substream, a.reference.profile.substream);
  st.share_profile = true;
  const auto c = mc::draw_sample(st, 3, 7);
  EXPECT_EQ(c.test.profile.substream, c.reference.profile.substream);
  EXPECT_EQ(c.test.speed_kmh, a.test.speed_kmh);  // one setting does not move another draw
  st.reference = mc::ReferenceMode::baseline;
  const auto d = mc::draw_sample(st, 3, 7);
  EXPECT_TRUE(d.baseline);
  EXPECT_EQ(d.reference.profile.sample, mc::kBaselineSample);
  EXPECT_EQ(d.reference.speed_kmh, 200.0);
}

TEST_F(Study, ThreadsAndLanesGiveIdenticalBytes) {
  const fs::path cfg = write("s.toml", tiny_study());
  const std::string a = samples(cfg.string(), "t1", "--threads 1 --lanes 2");
  const std::string b = samples(cfg.string(), "t2", "--threads 2 --lanes 2");
  const std::string c = samples(cfg.string(), "l1", "--threads 2 --lanes 1");
  const std::string d = samples(cfg.string(), "l4", "--threads 1 --lanes 4");
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(a, b) << "--threads 1 vs 2";
  EXPECT_EQ(a, c) << "--lanes 2 vs 1";
  EXPECT_EQ(a, d) << "--lanes 2 vs 4";
  // 10 samples x 22 frames + header.
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), 10 * 22 + 1);
  const std::string sc = slurp(dir_ / "t1" / "scenarios.csv");
  EXPECT_NE(sc.find("1,144,low,d25,1,0.25,22.5,1.2,5"), std::string::npos) << sc;
  const auto j = nlohmann::json::parse(slurp(dir_ / "t1" / "study.json"));
  EXPECT_EQ(j["status"], "complete");
  EXPECT_EQ(j["samples_total"], 10);
  EXPECT_TRUE(j["reference"].contains("track_profile"));
  EXPECT_GT(j["runs"][0]["crossings_per_second"].get<double>(), 0.0);
}

TEST_F(Study, FreshReferenceIndependentProfileIdenticalAcrossLanes) {
  const fs::path cfg = write("s.toml", tiny_study("reference = \"fresh\"\nprofile = \"independent\"\n",
                                                  "[features]\nnoise = 0.02\nframes = 12\n"));
  const std::string a = samples(cfg.string(), "a", "--threads 2 --lanes 4");
  const std::string b = samples(cfg.string(), "b", "--threads 1 --lanes 1");
  EXPECT_EQ(a, b);
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), 10 * 12 + 1);
}

TEST_F(Study, InterruptedAndResumedEqualsUninterrupted) {
  const fs::path cfg = write("s.toml", tiny_study());
  const std::string full = samples(cfg.string(), "full", "--threads 2");
  const fs::path out = dir_ / "cut";
  // Stop after 3 samples (the test hook behaves like SIGINT: no new samples
  // are scheduled, the finished ones are written in order, exit 130).
  CommandResult r = run(cfg.string() + " --out " + out.string() + " --threads 2", "DRIVEBY_STUDY_STOP_AFTER=3");
  EXPECT_EQ(r.code, 130) << r.err;
  EXPECT_NE(r.err.find("--resume"), std::string::npos) << r.err;
  std::string part = slurp(out / "samples.csv");
  ASSERT_LT(part.size(), full.size());
  ASSERT_EQ(full.compare(0, part.size(), part), 0);
  EXPECT_EQ(nlohmann::json::parse(slurp(out / "study.json"))["status"], "interrupted");
  // A crash mid-write: two rows of the next sample and half a row.
  {
    const std::string tail = full.substr(part.size());
    std::size_t cut = 0;
    for (int i = 0; i < 2; ++i) cut = tail.find('\n', cut) + 1;
    std::ofstream(out / "samples.csv", std::ios::app) << tail.substr(0, cut + 25);
  }
  // Without --resume a non-empty directory is refused and left alone.
  const std::string before = slurp(out / "samples.csv");
  r = run(cfg.string() + " --out " + out.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--resume"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(out / "samples.csv"), before);
  // Resume, on another thread count and lane width.
  r = run(cfg.string() + " --out " + out.string() + " --resume --threads 1 --lanes 4");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(slurp(out / "samples.csv"), full);
  const auto j = nlohmann::json::parse(slurp(out / "study.json"));
  EXPECT_EQ(j["status"], "complete");
  EXPECT_EQ(j["runs"].size(), 2u);
}

TEST_F(Study, ResumeIntoAnotherStudysDirectoryIsRefused) {
  const fs::path cfg = write("s.toml", tiny_study());
  const fs::path out = dir_ / "out";
  ASSERT_EQ(run(cfg.string() + " --out " + out.string() + " --threads 2", "DRIVEBY_STUDY_STOP_AFTER=2").code, 130);
  const std::string before = slurp(out / "samples.csv");
  const std::string meta = slurp(out / "study.json");
  std::string other = tiny_study();
  other.replace(other.find("seed = 7"), 8, "seed = 8");
  const fs::path cfg2 = write("other.toml", other);
  const CommandResult r = run(cfg2.string() + " --out " + out.string() + " --resume");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("another study"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(out / "samples.csv"), before);
  EXPECT_EQ(slurp(out / "study.json"), meta);
  // A non-study directory is not resumed either.
  const fs::path junk = dir_ / "junk";
  fs::create_directories(junk);
  std::ofstream(junk / "notes.txt") << "mine";
  EXPECT_EQ(run(cfg.string() + " --out " + junk.string() + " --resume").code, 2);
  EXPECT_EQ(slurp(junk / "notes.txt"), "mine");
}

TEST_F(Study, BadStudyFilesAreRefused) {
  std::string t = tiny_study();
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = t;
    const auto p = s.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    return s.replace(p, from.size(), to);
  };
  expect_bad(with("speeds_kmh = [144]", "speeds_kmh = []"), "grid.speeds_kmh", "empty");
  expect_bad(with("track_classes = [\"low\"]", "track_classes = []"), "grid.track_classes", "empty");
  expect_bad(with("track_classes = [\"low\"]", "track_classes = [\"medium\"]"), "grid.track_classes", "medium");
  {
    std::string s = t;
    s.erase(s.find("[[grid.damage]]"), s.find("[variability]") - s.find("[[grid.damage]]"));
    expect_bad(s, "grid.damage", "at least one damage case");
  }
  expect_bad(with("samples = 5", "samples = 0"), "study.samples", "[1, 1000000000]");
  expect_bad(with("distribution = \"normal\"", "distribution = \"lognormal\""), "variability.speed_jitter_kmh.distribution",
             "lognormal");
  expect_bad(tiny_study("", "[features]\nnoise = -0.05\n"), "features.noise", "-0.05");
  expect_bad(with("min = 0.95", "min = -0.5"), "variability.payload.min", "> 0");
  expect_bad(tiny_study("colour = 1\n"), "study.colour", "unknown key");
  expect_bad(tiny_study("reference = \"sometimes\"\n"), "study.reference", "sometimes");
  expect_bad(tiny_study("", "[features]\nchannel = \"nope\"\n"), "features.channel", "nope");
  expect_bad(with("[vehicle]\n", "[vehicle]\nspeed_kmh = 100\n"), "vehicle.speed_kmh", "grid.speeds_kmh");
  expect_bad(with("severity = 0.25", "severity = 1.5"), "grid.damage[2].regions[1].severity");
  expect_bad(with("position = 22.5", "position = 60"), "grid.damage[2]");
  expect_bad(with("speeds_kmh = [144]", "speeds_kmh = [144, 144, -3]"), "grid.speeds_kmh", "-3");
}

TEST_F(Study, BallastedCar10IdenticalAcrossThreadsAndLanes) {
  // The paper's ballasted track and car, one car, low-disturbance track.
  std::string t = tiny_study("samples = 2\n");
  t.replace(t.find("samples = 5\n"), 12, "");
  t.replace(t.find("model = \"none\""), 14, "model = \"ballasted\"");
  const fs::path cfg = write("s.toml", t);
  const std::string a = samples(cfg.string(), "a", "--threads 2 --lanes 2");
  const std::string b = samples(cfg.string(), "b", "--threads 1 --lanes 1");
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(a, b);
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), 4 * 22 + 1);
  const auto j = nlohmann::json::parse(slurp(dir_ / "a" / "study.json"));
  EXPECT_EQ(j["study"]["track"]["model"], "ballasted");
}

TEST_F(Study, SecondWriterOnTheSameDirectoryIsRefused) {
  const fs::path cfg = write("s.toml", longer_study());
  const fs::path out = dir_ / "out";
  const pid_t first = start_study(cfg, out);
  // Frozen mid-run, the first study still holds the lock.
  stop(first);
  const std::string csv = slurp(out / "samples.csv"), meta = slurp(out / "study.json");
  for (const std::string opts : {"", " --resume"}) {
    const CommandResult r = run(cfg.string() + " --out " + out.string() + opts);
    EXPECT_EQ(r.code, 2) << opts << ": " << r.err;
    EXPECT_NE(r.err.find(out.string()), std::string::npos) << "must name the directory: " << r.err;
    EXPECT_NE(r.err.find("lock"), std::string::npos) << "must name the lock: " << r.err;
    EXPECT_TRUE(slurp(out / "samples.csv") == csv) << opts;
    EXPECT_EQ(slurp(out / "study.json"), meta) << opts;
  }
  ASSERT_EQ(::kill(first, SIGCONT), 0);
  EXPECT_EQ(wait_for(first), 0) << slurp(out.string() + ".log");
  const std::string full = samples(cfg.string(), "alone", "--threads 2");
  EXPECT_TRUE(slurp(out / "samples.csv") == full) << "samples.csv differs from the uninterrupted run";
  const auto j = nlohmann::json::parse(slurp(out / "study.json"));
  EXPECT_EQ(j["status"], "complete");
  EXPECT_EQ(j["runs"].size(), 1u);
}

TEST_F(Study, KilledStudyResumes) {
  const fs::path cfg = write("s.toml", longer_study());
  const fs::path out = dir_ / "out";
  const pid_t first = start_study(cfg, out);
  ASSERT_EQ(::kill(first, SIGKILL), 0);
  EXPECT_EQ(wait_for(first), 128 + SIGKILL);
  // The kernel released the lock with the process.
  const CommandResult r = run(cfg.string() + " --out " + out.string() + " --resume --threads 2");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(slurp(out / "samples.csv") == samples(cfg.string(), "alone", "--threads 2"))
      << "samples.csv differs from the uninterrupted run";
  EXPECT_EQ(nlohmann::json::parse(slurp(out / "study.json"))["status"], "complete");
}

TEST_F(Study, SigtermAndASecondSignalLeaveTheStudyInterrupted) {
  const fs::path cfg = write("s.toml", longer_study());
  const std::string full = samples(cfg.string(), "alone", "--threads 2");
  {
    // SIGTERM (what a scheduler sends) stops like Ctrl-C: samples in order, exit 128 + 15.
    const fs::path out = dir_ / "term";
    const pid_t pid = start_study(cfg, out);
    ASSERT_EQ(::kill(pid, SIGTERM), 0);
    EXPECT_EQ(wait_for(pid), 128 + SIGTERM) << slurp(out.string() + ".log");
    EXPECT_EQ(nlohmann::json::parse(slurp(out / "study.json"))["status"], "interrupted");
    const std::string part = slurp(out / "samples.csv");
    ASSERT_LT(part.size(), full.size());
    EXPECT_TRUE(full.compare(0, part.size(), part) == 0) << "the interrupted run must be a prefix";
    EXPECT_EQ(run(cfg.string() + " --out " + out.string() + " --resume").code, 0);
    EXPECT_TRUE(slurp(out / "samples.csv") == full) << "samples.csv differs from the uninterrupted run";
  }
  {
    // Two signals (both pending while the process is stopped, so both are
    // delivered): the second quits at once, still not leaving "running".
    const fs::path out = dir_ / "twice";
    const pid_t pid = start_study(cfg, out);
    stop(pid);
    ASSERT_EQ(::kill(pid, SIGINT), 0);
    ASSERT_EQ(::kill(pid, SIGTERM), 0);
    ASSERT_EQ(::kill(pid, SIGCONT), 0);
    const int code = wait_for(pid);
    EXPECT_TRUE(code == 128 + SIGINT || code == 128 + SIGTERM) << code << ": " << slurp(out.string() + ".log");
    EXPECT_EQ(nlohmann::json::parse(slurp(out / "study.json"))["status"], "interrupted");
    EXPECT_EQ(run(cfg.string() + " --out " + out.string() + " --resume").code, 0);
    EXPECT_TRUE(slurp(out / "samples.csv") == full) << "samples.csv differs from the uninterrupted run";
  }
}

TEST_F(Study, BareNumberInVariabilityIsAFixedValue) {
  std::string t = tiny_study();
  const auto a = t.find("speed_jitter_kmh"), b = t.find("[vehicle]");
  t.replace(a, b - a, "speed_jitter_kmh = 5.0\nbridge_stiffness = 0.8\n");
  const fs::path cfg = write("bare.toml", t);
  const fs::path out = dir_ / "bare";
  const CommandResult r = run(cfg.string() + " --out " + out.string() + " --threads 2");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(slurp(out / "study.json"));
  EXPECT_EQ(j["variability"]["speed_jitter_kmh"], "fixed(5)");
  EXPECT_EQ(j["variability"]["bridge_stiffness"], "fixed(0.8)");
  // The same study as the table form, so the same hash.
  t.replace(t.find("speed_jitter_kmh = 5.0"), 22, "speed_jitter_kmh = { distribution = \"fixed\", value = 5.0 }");
  const fs::path cfg2 = write("table.toml", t);
  const CommandResult r2 = run(cfg2.string() + " --out " + (dir_ / "table").string() + " --threads 2");
  ASSERT_EQ(r2.code, 0) << r2.err;
  EXPECT_EQ(nlohmann::json::parse(slurp(dir_ / "table" / "study.json"))["study_hash"], j["study_hash"]);
}
