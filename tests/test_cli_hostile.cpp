// Hostile files and unlucky timing around `driveby study` and `driveby
// analyze` (issue 29): a study whose samples all fail, a locked or running
// directory, damaged, foreign or edited results, planted symlinks, a full
// disk (a file-size limit), SIGHUP and a closed stderr, a kill before the
// first study.json, and what --resume says and refuses. Each test fails on
// the code before its fix; none leaves a file outside its scratch directory.
#include "cli_harness.hpp"
#include "hdf5_reader.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
namespace h5 = driveby::test::h5;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

/// Two scenarios (healthy, 25 %) of one car on the bare bridge, 6 frames.
std::string small_study(const std::string& samples = "4", const std::string& extra = "", const std::string& seed = "7") {
  return "[study]\nseed = " + seed + "\nsamples = " + samples +
         "\n[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 22.5, severity = 0.25 }]\n"
         "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
         "[features]\nnoise = 0.02\nframes = 6\n"
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n" + extra;
}

nlohmann::json json_of(const fs::path& p) { return nlohmann::json::parse(slurp(p)); }

struct Spawn {
  int gate = -1;                        ///< the child waits for a byte on this fd before exec
  rlim_t max_file_bytes = RLIM_INFINITY;  ///< RLIMIT_FSIZE of the child
  bool stderr_to_closed_pipe = false;   ///< stderr a pipe nobody reads (`2>&1 | head` after head left)
};

/// `driveby ARGS` in the background, stdout and stderr into `log`.
pid_t spawn(const std::vector<std::string>& args, const fs::path& log, const Spawn& o = {}) {
  int broken[2] = {-1, -1};
  if (o.stderr_to_closed_pipe && ::pipe(broken) != 0) return -1;
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (o.gate >= 0) {
      char c = 0;
      while (::read(o.gate, &c, 1) < 0 && errno == EINTR) {
      }
    }
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    if (o.stderr_to_closed_pipe) {
      ::close(broken[0]);
      ::dup2(broken[1], 2);
    }
    if (o.max_file_bytes != RLIM_INFINITY) {
      const rlimit r{o.max_file_bytes, o.max_file_bytes};
      ::setrlimit(RLIMIT_FSIZE, &r);
    }
    std::vector<std::string> all{DRIVEBY_BINARY};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  if (o.stderr_to_closed_pipe) {
    ::close(broken[0]);
    ::close(broken[1]);
  }
  return pid;
}

/// Exit code, or 128 + signal for a process killed by a signal.
int wait_for(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

/// An exclusive flock on a directory, held by this test process (as a
/// running study or analyze holds it).
class HeldLock {
 public:
  explicit HeldLock(const fs::path& dir) : fd_(::open(dir.c_str(), O_RDONLY | O_DIRECTORY)) {
    EXPECT_GE(fd_, 0);
    EXPECT_EQ(::flock(fd_, LOCK_EX | LOCK_NB), 0);
  }
  ~HeldLock() { ::close(fd_); }
  HeldLock(const HeldLock&) = delete;
  HeldLock& operator=(const HeldLock&) = delete;

 private:
  int fd_;
};

class CliHostile : public driveby::test::ScratchDirTest {
 protected:
  CliHostile() : ScratchDirTest("cli_hostile_") {}
  CommandResult study(const std::string& args, const std::string& env = "") {
    return driveby::test::run_driveby("study " + args + " --quiet --threads 2", dir_, env);
  }
  /// A finished study of `text` in dir_/NAME.
  fs::path finished(const std::string& text, const std::string& name, const std::string& opts = "") {
    const fs::path cfg = write(name + ".toml", text), out = dir_ / name;
    const CommandResult r = study(cfg.string() + " --out " + out.string() + " " + opts);
    EXPECT_EQ(r.code, 0) << r.err;
    return out;
  }
  CommandResult analyze(const fs::path& dir, const fs::path& out) {
    return driveby::test::run_driveby("analyze " + dir.string() + " --out " + out.string() + " --no-figures --bootstrap 0",
                                      dir_);
  }
};

}  // namespace

// Every crossing fails (21,602 rail DOFs, beyond the fast solver's bound): the
// study must not end `complete` with exit 0.
TEST_F(CliHostile, AStudyWhoseSamplesAllFailIsNotComplete) {
  const fs::path cfg = write("f.toml",
                             "[study]\nseed = 1\nsamples = 2\n[grid]\nspeeds_kmh = [144]\n[[grid.damage]]\nname = "
                             "\"healthy\"\n[vehicle]\ncars = 1\n[track]\nmodel = \"ballasted\"\napproach = 2000\n"
                             "exit = 100\n");
  const fs::path out = dir_ / "f";
  const CommandResult r = study(cfg.string() + " --out " + out.string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("every one of the 2 samples failed"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("8192 DOFs"), std::string::npos) << "must say why: " << r.err;
  EXPECT_EQ(json_of(out / "study.json")["status"], "failed");
}

// A resumed run is judged with the samples of the earlier runs: a study
// whose every sample failed ends `failed` however many runs made it (the
// check used to skip resumed runs: `complete`, exit 0), and so does a resumed
// run whose every sample failed after earlier ok ones (a machine, build or
// device that fails every crossing). Some failed samples among ok ones in one
// run: `complete`, exit 0, a warning counting the study's failed samples.
TEST_F(CliHostile, AResumedRunWhoseSamplesAllFailIsNotComplete) {
  const std::string failing = "[study]\nseed = 1\nsamples = 4\n[grid]\nspeeds_kmh = [144]\n[[grid.damage]]\nname = "
                              "\"healthy\"\n[features]\nframes = 6\n[vehicle]\ncars = 1\n[track]\nmodel = \"ballasted\"\n"
                              "approach = 2000\nexit = 100\n";
  const fs::path cfg = write("f.toml", failing), out = dir_ / "f";
  ASSERT_EQ(study(cfg.string() + " --out " + out.string(), "DRIVEBY_STUDY_STOP_AFTER=2").code, 130);
  const std::string half = slurp(out / "samples.csv"), meta = slurp(out / "study.json");
  CommandResult r = study(cfg.string() + " --out " + out.string() + " --resume");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("every one of the 4 samples failed"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("2 of them in earlier runs"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("8192 DOFs"), std::string::npos) << "must say why: " << r.err;
  EXPECT_EQ(json_of(out / "study.json")["status"], "failed");

  // The same study with its first two samples ok (rows of the same layout
  // from a study that runs): the resumed run's two fail.
  const std::string runs = std::string(failing).replace(failing.find("\"ballasted\""), 11, "\"none\"");
  const fs::path good = finished(runs, "good");
  const std::string ok_csv = slurp(good / "samples.csv");
  ASSERT_EQ(ok_csv.substr(0, ok_csv.find('\n')), half.substr(0, half.find('\n'))) << "one header";
  const std::size_t third = ok_csv.find("\n0,2,") + 1;
  ASSERT_GT(third, 0u);
  std::ofstream(out / "samples.csv", std::ios::binary | std::ios::trunc) << ok_csv.substr(0, third);
  std::ofstream(out / "study.json", std::ios::binary | std::ios::trunc) << meta;
  r = study(cfg.string() + " --out " + out.string() + " --resume");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("every one of the 2 samples this run computed (2 to 3) failed, while 2 of the 2 samples of "
                       "the earlier runs are ok"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(json_of(out / "study.json")["status"], "failed");
}

TEST_F(CliHostile, AnalyzeLocksItsOutputFolder) {
  const fs::path s = finished(small_study(), "s");
  const fs::path out = dir_ / "a";
  fs::create_directories(out);
  {
    const HeldLock other(out);  // another analyze writing there
    const CommandResult r = analyze(s, out);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(out.string()), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("lock"), std::string::npos) << r.err;
    EXPECT_TRUE(fs::is_empty(out)) << "nothing may be written under another's lock";
  }
  EXPECT_EQ(analyze(s, out).code, 0);
  EXPECT_TRUE(fs::exists(out / "report.json"));
}

// Without --out the lock is on the analysis's own folder,
// DIR/analysis/<summary>-<score>, not on the study's (a running study holds that one).
TEST_F(CliHostile, AnalyzeLocksItsDefaultOutputFolder) {
  const fs::path s = finished(small_study(), "s");
  const fs::path out = s / "analysis" / "max-di";
  fs::create_directories(out);
  const auto run = [&] {
    return driveby::test::run_driveby("analyze " + s.string() + " --no-figures --bootstrap 0", dir_);
  };
  {
    const HeldLock other(out);
    const CommandResult r = run();
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(out.string()), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("lock"), std::string::npos) << r.err;
    EXPECT_TRUE(fs::is_empty(out)) << "nothing may be written under another's lock";
  }
  const CommandResult r = run();
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(out / "report.json"));
}

TEST_F(CliHostile, AnalyzeTellsARunningHdf5StudyFromADamagedFile) {
  const fs::path s = finished(small_study(), "s", "--format hdf5");
  const std::string whole = slurp(s / "samples.h5");
  {
    const HeldLock running(s);  // the study's own lock: it is still writing
    CommandResult r = analyze(s, dir_ / "a1");
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("still running"), std::string::npos) << r.out;
    std::ofstream(s / "samples.h5", std::ios::binary | std::ios::trunc) << whole.substr(0, whole.size() / 2);
    r = analyze(s, dir_ / "a2");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("still running"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("not damaged"), std::string::npos) << r.err;
  }
  const CommandResult r = analyze(s, dir_ / "a3");  // no study holds the lock: damaged
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(r.err.find("still running"), std::string::npos) << r.err;
}

TEST_F(CliHostile, ResumeReadsTheFeaturesChunkItAppendsToBeforeChangingAnything) {
  const std::string text = small_study("6", "[output]\nformat = \"hdf5\"\nfeatures = true\n");
  const fs::path cfg = write("s.toml", text), out = dir_ / "s";
  ASSERT_EQ(study(cfg.string() + " --out " + out.string(), "DRIVEBY_STUDY_STOP_AFTER=3").code, 130);
  std::string bytes = slurp(out / "samples.h5");
  const auto [at, size] = h5::first_chunk(h5::File(out / "samples.h5"), "/features/mfcc");
  ASSERT_GT(size, 8u);
  for (std::size_t i = at + size / 2; i < at + size / 2 + 4; ++i) bytes[i] = static_cast<char>(~bytes[i]);
  std::ofstream(out / "samples.h5", std::ios::binary | std::ios::trunc) << bytes;
  const std::string meta = slurp(out / "study.json");
  const CommandResult r = study(cfg.string() + " --out " + out.string() + " --resume");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("/features/mfcc"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(out / "study.json"), meta) << "study.json must not be touched";
  EXPECT_TRUE(slurp(out / "samples.h5") == bytes) << "samples.h5 must not be touched";
}

// Symlinks planted where the resuming process will put its temporaries
// (NAME.tmp.PID): nothing outside the study may change.
TEST_F(CliHostile, TemporaryFilesDoNotFollowPlantedSymlinks) {
  const fs::path cfg = write("s.toml", small_study("6")), out = dir_ / "s";
  ASSERT_EQ(study(cfg.string() + " --out " + out.string(), "DRIVEBY_STUDY_STOP_AFTER=3").code, 130);
  const fs::path victim = write("victim.txt", "precious\n");
  int gate[2];
  ASSERT_EQ(::pipe(gate), 0);
  const pid_t pid = spawn({"study", cfg.string(), "--out", out.string(), "--resume", "--quiet", "--threads", "2"},
                          dir_ / "resume.log", Spawn{gate[0]});
  ::close(gate[0]);
  const std::string tag = std::to_string(pid);
  for (const std::string name : {"study.json.tmp.", "scenarios.csv.tmp.", "samples.csv.tmp.", "crossings.csv.tmp.",
                                 "study.json.killed."})
    fs::create_symlink(victim, out / (name + tag));
  ASSERT_EQ(::write(gate[1], "x", 1), 1);
  ::close(gate[1]);
  EXPECT_EQ(wait_for(pid), 0) << slurp(dir_ / "resume.log");
  EXPECT_EQ(slurp(victim), "precious\n") << "a file outside the study was overwritten";
  EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(out / "study.json")));
  EXPECT_TRUE(fs::is_regular_file(fs::symlink_status(out / "scenarios.csv")));
  EXPECT_EQ(json_of(out / "study.json")["status"], "complete");
}

// A file-size limit fails writes as a full disk does (EFBIG instead of
// ENOSPC): exit 2 naming the file and errno, study.json interrupted, and the
// resumed study equals the uninterrupted one.
TEST_F(CliHostile, AFullDiskInterruptsTheStudy) {
  const std::string text = small_study("40");
  const fs::path whole = finished(text, "whole");
  const fs::path cfg = write("s.toml", text), out = dir_ / "s";
  const std::uintmax_t limit = 48 * 1024;
  ASSERT_GT(fs::file_size(whole / "samples.csv"), limit);
  ASSERT_LT(fs::file_size(whole / "study.json") * 2, limit);
  const pid_t pid = spawn({"study", cfg.string(), "--out", out.string(), "--quiet", "--threads", "2"},
                          dir_ / "full.log", Spawn{-1, limit});
  const int code = wait_for(pid);
  const std::string log = slurp(dir_ / "full.log");
  EXPECT_EQ(code, 2) << log;
  EXPECT_NE(log.find("errno " + std::to_string(EFBIG)), std::string::npos) << log;
  EXPECT_TRUE(log.find((out / "samples.csv").string()) != std::string::npos ||
              log.find((out / "crossings.csv").string()) != std::string::npos)
      << "must name the file: " << log;
  EXPECT_EQ(log.find("internal error"), std::string::npos) << log;
  EXPECT_EQ(json_of(out / "study.json")["status"], "interrupted");
  EXPECT_EQ(study(cfg.string() + " --out " + out.string() + " --resume").code, 0);
  EXPECT_TRUE(slurp(out / "samples.csv") == slurp(whole / "samples.csv")) << "the resumed study differs";
}

TEST_F(CliHostile, SighupAndAClosedStderrStopTheStudyLikeSigterm) {
  const fs::path cfg = write("s.toml", small_study("200"));
  {
    const fs::path out = dir_ / "hup";
    const pid_t pid = spawn({"study", cfg.string(), "--out", out.string(), "--quiet", "--threads", "1"}, dir_ / "hup.log");
    for (int i = 0; i < 30000 && slurp(out / "samples.csv").find("\n0,1,") == std::string::npos; ++i) ::usleep(2000);
    ASSERT_EQ(::kill(pid, SIGHUP), 0);
    EXPECT_EQ(wait_for(pid), 128 + SIGHUP) << slurp(dir_ / "hup.log");
    EXPECT_EQ(json_of(out / "study.json")["status"], "interrupted") << slurp(dir_ / "hup.log");
  }
  {
    // Not --quiet: its first progress line meets the closed pipe.
    const fs::path out = dir_ / "pipe";
    const pid_t pid =
        spawn({"study", cfg.string(), "--out", out.string(), "--threads", "1"}, dir_ / "pipe.log", Spawn{-1, RLIM_INFINITY, true});
    EXPECT_EQ(wait_for(pid), 128 + SIGPIPE);
    EXPECT_EQ(json_of(out / "study.json")["status"], "interrupted");
    EXPECT_EQ(study(cfg.string() + " --out " + out.string() + " --resume").code, 0);
  }
}

TEST_F(CliHostile, AnalyzeChecksTheSamplesAgainstStudyJson) {
  const fs::path s = finished(small_study(), "s");
  const std::string csv = slurp(s / "samples.csv");
  // A gap: every row of global sample 1 (scenario 0, sample 1) removed.
  std::istringstream in(csv);
  std::string line, gap;
  std::getline(in, line);
  gap = line + "\n";
  while (std::getline(in, line))
    if (line.rfind("0,1,", 0) != 0) gap += line + "\n";
  ASSERT_LT(gap.size(), csv.size());
  std::ofstream(s / "samples.csv", std::ios::binary | std::ios::trunc) << gap;
  CommandResult r = analyze(s, dir_ / "gap");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("1 missing, the first: global sample 1"), std::string::npos) << r.out;
  EXPECT_NE(slurp(dir_ / "gap" / "report.json").find("1 missing"), std::string::npos);
  // The cell `column` of the first row of sample (0, 0) set to `value`.
  auto edited = [&](const std::string& column, const std::string& value, std::size_t skip_rows = 0) {
    std::string t = csv;
    std::size_t at = t.find("\n0,0,") + 1;
    for (std::size_t k = 0; k < skip_rows; ++k) at = t.find('\n', at) + 1;
    std::istringstream header(csv.substr(0, csv.find('\n')));
    std::size_t index = 0;
    for (std::string name; std::getline(header, name, ',') && name != column;) ++index;
    for (std::size_t c = 0; c < index; ++c) at = t.find(',', at) + 1;
    t.replace(at, t.find_first_of(",\n", at) - at, value);
    std::ofstream(s / "samples.csv", std::ios::binary | std::ios::trunc) << t;
  };
  // Frame positions out of order: the message names the sample, not a function of the statistics.
  edited("position", "1000", 0);
  r = analyze(s, dir_ / "order");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("sample 0 of scenario 0"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("summarise_crossing"), std::string::npos) << r.err;
  // A DI beyond 1e100 (up to DBL_MAX was accepted and overflowed the statistics).
  edited("di", "1e300");
  r = analyze(s, dir_ / "huge");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("'di'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("1e+100"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "huge" / "report.json"));
}

TEST_F(CliHostile, AnalyzeRefusesAnotherStudysSamplesH5) {
  const fs::path a = finished(small_study(), "a", "--format hdf5");
  const fs::path b = finished(small_study("4", "", "8"), "b", "--format hdf5");
  fs::copy_file(b / "samples.h5", a / "samples.h5", fs::copy_options::overwrite_existing);
  const CommandResult r = analyze(a, dir_ / "out");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("study_hash"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(json_of(a / "study.json")["study_hash"].get<std::string>()), std::string::npos) << r.err;
}

TEST_F(CliHostile, ResumeNamesAWronglyTypedStudyJsonField) {
  const fs::path cfg = write("s.toml", small_study()), out = dir_ / "s";
  ASSERT_EQ(study(cfg.string() + " --out " + out.string(), "DRIVEBY_STUDY_STOP_AFTER=2").code, 130);
  const nlohmann::json good = json_of(out / "study.json");
  auto expect_named = [&](nlohmann::json bad, const std::string& field) {
    const std::string text = bad.dump(2);
    std::ofstream(out / "study.json", std::ios::binary | std::ios::trunc) << text;
    const CommandResult r = study(cfg.string() + " --out " + out.string() + " --resume");
    EXPECT_EQ(r.code, 2) << field << ": " << r.err;
    EXPECT_NE(r.err.find("'" + field + "'"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
    EXPECT_EQ(slurp(out / "study.json"), text) << "nothing may change";
  };
  nlohmann::json bad = good;
  bad["study_hash"] = 5;
  expect_named(bad, "study_hash");
  bad = good;
  bad["runs"][0]["arithmetic_revision"] = "two";
  expect_named(bad, "runs[0].arithmetic_revision");
  bad = good;
  bad["runs"] = {"x"};
  expect_named(bad, "runs[0]");
}

// kill -9 right after the directory was made can leave only study.json's temporary.
TEST_F(CliHostile, AFreshRunClearsTheTemporariesOfARunKilledBeforeItsFirstStudyJson) {
  const fs::path cfg = write("s.toml", small_study()), out = dir_ / "s";
  fs::create_directories(out);
  write("s/study.json.tmp.4194000", "{\"driveby_version\": ");
  const CommandResult r = study(cfg.string() + " --out " + out.string());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(fs::exists(out / "study.json.tmp.4194000"));
  EXPECT_EQ(json_of(out / "study.json")["status"], "complete");
}

TEST_F(CliHostile, ResumeSaysWhatItDoesAndRefusesAMissingSamplesFile) {
  const fs::path cfg = write("s.toml", small_study("6"));
  // The printed command can be pasted back into a shell.
  const fs::path spaced = dir_ / "with space's";
  CommandResult r = driveby::test::run_driveby("study " + cfg.string() + " --out \"" + spaced.string() + "\" --threads 2",
                                               dir_, "DRIVEBY_STUDY_STOP_AFTER=3");
  ASSERT_EQ(r.code, 130) << r.err;
  const std::string quoted = "--out '" + dir_.string() + "/with space'\\''s' --resume";
  EXPECT_NE(r.err.find(quoted), std::string::npos) << r.err;
  const std::size_t cmd = r.err.find("`driveby study ");
  ASSERT_NE(cmd, std::string::npos) << r.err;
  const std::string pasted = r.err.substr(cmd + 9, r.err.find('`', cmd + 1) - cmd - 9);
  EXPECT_EQ(std::system(("'" + std::string(DRIVEBY_BINARY) + "' " + pasted + " --quiet > /dev/null 2>&1").c_str()), 0)
      << pasted;
  EXPECT_EQ(json_of(spaced / "study.json")["status"], "complete");

  // samples.csv gone after samples were recorded: refused, not restarted at sample 0.
  const fs::path out = dir_ / "s";
  ASSERT_EQ(study(cfg.string() + " --out " + out.string(), "DRIVEBY_STUDY_STOP_AFTER=3").code, 130);
  fs::remove(out / "samples.csv");
  const std::string meta = slurp(out / "study.json");
  r = study(cfg.string() + " --out " + out.string() + " --resume");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("samples.csv is missing"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(out / "study.json"), meta);
  EXPECT_FALSE(fs::exists(out / "samples.csv"));

  // Rows past rows_committed (what a kill -9 leaves) are counted among those dropped.
  const fs::path h = dir_ / "h";
  ASSERT_EQ(study(cfg.string() + " --out " + h.string() + " --format hdf5", "DRIVEBY_STUDY_STOP_AFTER=4").code, 130);
  const std::uint64_t rows = h5::dims(h5::File(h / "samples.h5"), "/samples/di").at(0);
  const std::uint64_t per_sample = 6, kept = 2 * per_sample, claimed = kept + 1;  // 6 frames, one assessment
  ASSERT_GT(rows, claimed);
  {
    h5::File f(h / "samples.h5", true);
    for (const auto& [name, value] : {std::pair{"rows_committed", claimed}, std::pair{"samples_committed", kept / per_sample}}) {
      const hid_t a = H5Aopen(f.id(), name, H5P_DEFAULT);
      ASSERT_GE(a, 0) << name;
      EXPECT_GE(H5Awrite(a, H5T_NATIVE_UINT64, &value), 0);
      H5Aclose(a);
    }
  }
  r = driveby::test::run_driveby("study " + cfg.string() + " --out " + h.string() + " --resume --format hdf5 --threads 2",
                                 dir_);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("dropping " + std::to_string(rows - kept) + " rows"), std::string::npos) << r.err;
}
