// `driveby study` with [scores]: the novelty score columns beside the DI do
// not change the DI, are byte-identical across threads/lanes and after an
// interruption + --resume, bad [scores] keys exit 2 naming the key, and
// `driveby analyze --score` summarises the chosen score with every score in
// frontier.csv.
#include "cli_harness.hpp"

#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

/// One car on a short bare bridge, four frames, speed and payload
/// variability, two variants, n = 1 and 2: a crossing takes milliseconds.
std::string study(const std::string& extra, int samples = 4, const std::string& study_extra = "") {
  return "[study]\nseed = 11\nsamples = " + std::to_string(samples) + "\n" + study_extra +
         "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"none\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 7.5, severity = 0.25 }]\n"
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n[bridge]\nspan = 15\n"
         "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
         "payload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n"
         "[[features]]\nname = \"paper\"\nframes = 4\nnoise = 0.05\n"
         "[[features]]\nname = \"low\"\nframes = 4\nfilters = 20\nfmax = 15\nnoise = 0.05\n"
         "[assessment]\ncrossings = [1, 2]\n" +
         extra;
}

const std::string kScores =
    "[scores]\ntraining_crossings = 24\nkinds = [\"di\", \"mahalanobis\", \"pca\", \"regressed\"]\n"
    "payload_error_sd = 0.01\n";

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream l(line);
  while (std::getline(l, cell, ',')) cells.push_back(cell);
  if (!line.empty() && line.back() == ',') cells.emplace_back();
  return cells;
}

/// The text with the named columns removed from every row.
std::string without_columns(const std::string& text, const std::vector<std::string>& names) {
  std::istringstream in(text);
  std::string line, out;
  std::vector<bool> keep;
  while (std::getline(in, line)) {
    const auto cells = split(line);
    if (keep.empty())
      for (const auto& c : cells) keep.push_back(std::find(names.begin(), names.end(), c) == names.end());
    std::string row;
    for (std::size_t i = 0; i < cells.size(); ++i)
      if (keep.at(i)) row += (row.empty() ? "" : ",") + cells[i];
    out += row + "\n";
  }
  return out;
}

class StudyScores : public driveby::test::StudyCliTest {
 protected:
  StudyScores() : StudyCliTest("scores_") {}
};

}  // namespace

// The training crossings come from their own streams: adding [scores] adds
// columns and changes nothing else of samples.csv; kinds = ["di"] alone
// writes exactly the file of a study without [scores].
TEST_F(StudyScores, ScoresLeaveTheDiUnchanged) {
  const std::string plain = samples(study(""), "plain");
  const std::string scored = samples(study(kScores), "scored");
  ASSERT_FALSE(plain.empty());
  const std::string header = scored.substr(0, scored.find('\n'));
  EXPECT_NE(header.find(",di_max_position,mahalanobis,pca,regressed"), std::string::npos) << header;
  EXPECT_EQ(without_columns(scored, {"mahalanobis", "pca", "regressed"}), plain);
  EXPECT_EQ(samples(study("[scores]\nkinds = [\"di\"]\n"), "di_only"), plain);
  // Only the kinds listed get a column, in the fixed order.
  const std::string one = samples(study("[scores]\ntraining_crossings = 12\nkinds = [\"pca\"]\n"), "pca_only");
  EXPECT_EQ(one.substr(0, one.find('\n')), header.substr(0, header.find(",mahalanobis")) + ",pca");
  // Every score of every ok row is finite and >= 0 (the reader checks it).
  std::istringstream in(scored);
  std::string line;
  std::getline(in, line);
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    const auto c = split(line);
    for (std::size_t k = c.size() - 3; k < c.size(); ++k) {
      ASSERT_FALSE(c[k].empty()) << line;
      EXPECT_GE(std::stod(c[k]), 0.0) << line;
    }
    ++rows;
  }
  EXPECT_EQ(rows, 8u * 2 * 2 * 4);
  // crossings.csv lists the training crossings after the baseline.
  const std::string crossings = slurp(dir_ / "scored" / "crossings.csv");
  EXPECT_EQ(std::count(crossings.begin(), crossings.end(), '\n'), 1 + 1 + 24 + 8 * 2);
  EXPECT_NE(crossings.find("\ntraining,0,,,0,"), std::string::npos);
  // The scores do depend on the training set.
  const std::string other = samples(study("[scores]\ntraining_crossings = 26\n"), "other");
  EXPECT_EQ(without_columns(other, {"mahalanobis", "pca", "regressed"}), plain);
  EXPECT_NE(other, scored);
}

TEST_F(StudyScores, ThreadsLanesAndResumeGiveIdenticalBytes) {
  for (const std::string reference : {"baseline", "fresh"}) {
    SCOPED_TRACE(reference);
    const std::string text = study(kScores, 4, "reference = \"" + reference + "\"\nprofile = \"independent\"\n");
    const std::string a = samples(text, "a" + reference, "--threads 1 --lanes 1");
    const std::string b = samples(text, "b" + reference, "--threads 2 --lanes 4");
    ASSERT_FALSE(a.empty());
    EXPECT_EQ(a, b);
    const fs::path cfg = write("cut" + reference + ".toml", text);
    const fs::path out = dir_ / ("cut" + reference);
    CommandResult r =
        run(cfg.string() + " --out " + out.string() + " --threads 2 --lanes 2", "DRIVEBY_STUDY_STOP_AFTER=3");
    EXPECT_EQ(r.code, 130) << r.err;
    const std::string part = slurp(out / "samples.csv");
    ASSERT_LT(part.size(), a.size());
    ASSERT_EQ(a.compare(0, part.size(), part), 0);
    // Resume refuses another [scores].
    std::string changed = text;
    changed.replace(changed.find("payload_error_sd = 0.01"), 23, "payload_error_sd = 0.02");
    r = run(write("changed.toml", changed).string() + " --out " + out.string() + " --resume");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("another study"), std::string::npos) << r.err;
    r = run(cfg.string() + " --out " + out.string() + " --resume --threads 1 --lanes 3");
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(slurp(out / "samples.csv"), a);
    EXPECT_EQ(slurp(out / "crossings.csv"), slurp(dir_ / ("a" + reference) / "crossings.csv"));
  }
}

TEST_F(StudyScores, ASignalDuringTrainingEndsItAtTheNextBatch) {
  // 4,096 training crossings on one thread take seconds; Ctrl-C 0.3 s in
  // stops the training at its next batch (before, the whole training ran
  // first): exit 130, the study interrupted with no sample, and fewer
  // training crossings simulated than asked for.
  const fs::path cfg = write("long.toml", study("[scores]\ntraining_crossings = 4096\nkinds = [\"mahalanobis\"]\n"));
  const fs::path out = dir_ / "long";
  const pid_t pid = driveby::test::spawn_logged(
      {DRIVEBY_BINARY, "study", cfg.string(), "--out", out.string(), "--threads", "1", "--quiet"}, dir_ / "long.log");
  ::usleep(300000);
  ASSERT_EQ(::kill(pid, SIGINT), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << driveby::test::slurp(dir_ / "long.log");
  EXPECT_EQ(WEXITSTATUS(status), 130) << driveby::test::slurp(dir_ / "long.log");
  const auto meta = nlohmann::json::parse(driveby::test::slurp(out / "study.json"));
  EXPECT_EQ(meta["status"], "interrupted");
  ASSERT_EQ(meta["runs"].size(), 1u);
  EXPECT_EQ(meta["runs"][0]["samples"], 0);
  EXPECT_LT(meta["runs"][0]["training_crossings"].get<long>(), 4096);
  EXPECT_FALSE(meta["runs"][0].contains("training_failures"));
}

TEST_F(StudyScores, BadKeysExitTwoNamingTheKey) {
  expect_bad(study("[scores]\nkinds = [\"mahalanobis\", \"svd\"]\n"), "scores.kinds", "unknown score 'svd'");
  expect_bad(study("[scores]\nkinds = []\n"), "scores.kinds", "non-empty");
  expect_bad(study("[scores]\nkinds = [\"pca\", \"pca\"]\n"), "scores.kinds", "twice");
  expect_bad(study("[scores]\npca_variance = 0.0\n"), "scores.pca_variance", "");
  expect_bad(study("[scores]\npca_variance = 1.5\n"), "scores.pca_variance", "");
  expect_bad(study("[scores]\npayload_error_sd = -0.1\n"), "scores.payload_error_sd", "");
  expect_bad(study("[scores]\nspread = 1\n"), "spread", "");
  // n = 2 with 10 crossings: 5 training vectors; regressed needs 6.
  expect_bad(study("[scores]\ntraining_crossings = 10\n"), "scores.training_crossings", "at least 6");
  expect_bad(study("[scores]\ntraining_crossings = 5\nkinds = [\"mahalanobis\"]\n"), "scores.training_crossings",
             "at least 3");
  expect_bad(study("[scores]\ntraining_crossings = 5000\n"), "scores.training_crossings", "4096");
}

// Noise-free crossings under nominal conditions are all equal: no covariance
// to learn. A study whose requested scores cannot be learned has no result
// for them: it is refused right after the training, before any sample runs
// (exit 2, the reasons printed and in study.json, status `failed`), rather
// than run to a `complete` study whose every assessment has ok = 0.
TEST_F(StudyScores, UnlearnableDetectorsRefuseTheStudyBeforeItsSamples) {
  std::string text = study("[scores]\ntraining_crossings = 8\nkinds = [\"mahalanobis\"]\n");
  text.replace(text.find("[variability]"), text.find("[[features]]") - text.find("[variability]"), "");
  for (std::size_t at = text.find("noise = 0.05"); at != std::string::npos; at = text.find("noise = 0.05"))
    text.replace(at, 12, "noise = 0.0");
  const fs::path cfg = write("flat.toml", text);
  const fs::path out = dir_ / "flat";
  const CommandResult r = driveby::test::run_driveby("study " + cfg.string() + " --out " + out.string(), dir_);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find(cfg.string() + ": [scores]: 4 of the detectors could not be learned, so no sample was run"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("all equal"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("[features] noise"), std::string::npos) << "must say what to change: " << r.err;
  const std::string csv = slurp(out / "samples.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1) << "the header only: " << csv;
  const auto meta = nlohmann::json::parse(slurp(out / "study.json"));
  EXPECT_EQ(meta["status"], "failed");
  EXPECT_EQ(meta["runs"][0]["training_failures"].size(), 4u);  // 2 variants x 2 n
  EXPECT_EQ(meta["runs"][0]["samples"], 0);
}

TEST_F(StudyScores, AnalyzeChoosesTheScore) {
  const std::string text = study(kScores, 6);
  (void)samples(text, "s");
  const fs::path s = dir_ / "s";
  auto analyze = [&](const std::string& args) {
    return driveby::test::run_driveby("analyze " + s.string() + " --no-figures --bootstrap 0 " + args, dir_);
  };
  CommandResult r = analyze("--score pca --out " + (dir_ / "pca").string());
  ASSERT_EQ(r.code, 0) << r.err;
  r = analyze("--out " + (dir_ / "di").string());
  ASSERT_EQ(r.code, 0) << r.err;
  // The chosen score is the one in auc.csv; frontier.csv lists all four.
  EXPECT_NE(slurp(dir_ / "pca" / "auc.csv"), slurp(dir_ / "di" / "auc.csv"));
  const std::string front = slurp(dir_ / "pca" / "frontier.csv");
  EXPECT_EQ(front.rfind("score,speed_kmh,", 0), 0u) << front;
  for (const std::string k : {"\ndi,", "\nmahalanobis,", "\npca,", "\nregressed,"})
    EXPECT_NE(front.find(k), std::string::npos) << k;
  EXPECT_EQ(front, slurp(dir_ / "di" / "frontier.csv"));
  const auto report = nlohmann::json::parse(slurp(dir_ / "pca" / "report.json"));
  EXPECT_EQ(report["inputs"]["score"], "pca");
  r = analyze("--score svd --out " + (dir_ / "svd").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--score svd"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("mahalanobis, pca, regressed"), std::string::npos) << r.err;
  // A study without [scores] has only the DI, and no score column in frontier.csv.
  (void)samples(study(""), "plain");
  r = driveby::test::run_driveby("analyze " + (dir_ / "plain").string() + " --no-figures --bootstrap 0 --score pca",
                                 dir_);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("[scores]"), std::string::npos) << r.err;
}
