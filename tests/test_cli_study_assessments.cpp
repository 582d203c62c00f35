// `driveby study` with several crossings per assessment, feature variants on
// the same crossings and noise pairing: the n = 1 rows are the paper's
// single-crossing DI, a variant gives the same rows alone or beside others,
// identical noise pairing of a healthy crossing under the reference's own
// conditions gives DI = 0, outputs do not depend on threads/lanes or on an
// interruption, and bad [assessment]/[[features]] keys exit 2 naming the key.
#include "cli_harness.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

/// One car on a short bare bridge, few frames: a crossing takes milliseconds.
std::string study(const std::string& study_extra, const std::string& rest, int samples = 3) {
  return "[study]\nseed = 11\nsamples = " + std::to_string(samples) + "\n" + study_extra +
         "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"none\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 7.5, severity = 0.25 }]\n"
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n[bridge]\nspan = 15\n" + rest;
}

const std::string kJitter =
    "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
    "payload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n";
const std::string kTwoVariants =
    "[[features]]\nname = \"paper\"\nframes = 4\n"
    "[[features]]\nname = \"low\"\nframes = 4\nfilters = 20\nfmax = 15\n";

/// samples.csv as rows of cells.
std::vector<std::vector<std::string>> table(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream l(line);
    while (std::getline(l, cell, ',')) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    rows.push_back(cells);
  }
  return rows;
}

std::size_t column(const std::vector<std::vector<std::string>>& t, const std::string& name) {
  const auto it = std::find(t.front().begin(), t.front().end(), name);
  EXPECT_NE(it, t.front().end()) << name;
  return static_cast<std::size_t>(it - t.front().begin());
}

/// The rows of one (feature, n), without the feature and crossings cells.
std::vector<std::vector<std::string>> rows_of(const std::vector<std::vector<std::string>>& t, const std::string& feature,
                                              const std::string& n) {
  const std::size_t f = column(t, "feature"), c = column(t, "crossings");
  std::vector<std::vector<std::string>> out;
  for (std::size_t i = 1; i < t.size(); ++i)
    if (t[i][f] == feature && t[i][c] == n) {
      std::vector<std::string> r = t[i];
      r.erase(r.begin() + static_cast<std::ptrdiff_t>(std::max(f, c)));
      r.erase(r.begin() + static_cast<std::ptrdiff_t>(std::min(f, c)));
      out.push_back(r);
    }
  return out;
}

class StudyAssessments : public driveby::test::StudyCliTest {
 protected:
  StudyAssessments() : StudyCliTest("assess_") {}
};

}  // namespace

TEST_F(StudyAssessments, ExplicitDefaultsWriteTheSameBytes) {
  const std::string plain = samples(study("", kJitter + "[features]\nframes = 4\n"), "plain");
  const std::string spelled = samples(
      study("", kJitter + "[features]\nframes = 4\nnoise_pairing = \"independent\"\n"
                          "[assessment]\ncrossings = [1]\nreference_crossings = 1\naverage = \"mfcc\"\n"),
      "spelled");
  ASSERT_FALSE(plain.empty());
  EXPECT_EQ(plain, spelled);
  EXPECT_EQ(plain.find("feature"), std::string::npos) << "no assessment columns for the paper's pairing";
  // Baseline references: listed once, at the head of crossings.csv.
  const std::string c = slurp(dir_ / "plain" / "crossings.csv");
  EXPECT_EQ(c.find("baseline,0,,,0,144,1,1,-1,"), c.find('\n') + 1) << c.substr(0, 400);
  EXPECT_EQ(std::count(c.begin(), c.end(), '\n'), 1 + 1 + 6);
}

// Nested: the n = 1 rows of a study with n = 1, 2, 4 are the rows of the
// single-crossing study (same seed: the same first crossing), for both
// averages; the larger n differ.
TEST_F(StudyAssessments, TheFirstCrossingGivesTheSingleCrossingDi) {
  for (const std::string avg : {"mfcc", "energy"}) {
    for (const std::string ref : {"baseline", "fresh"}) {
      const std::string head = "reference = \"" + ref + "\"\n";
      const auto single = table(samples(study(head, kJitter + "[features]\nframes = 4\n"), "one_" + avg + ref));
      const auto nested = table(samples(study(head, kJitter + "[features]\nframes = 4\n[assessment]\ncrossings = [1, 2, 4]\n"
                                                         "average = \"" + avg + "\"\n"),
                                        "nested_" + avg + ref));
      std::vector<std::vector<std::string>> body(single.begin() + 1, single.end());
      EXPECT_EQ(rows_of(nested, "default", "1"), body) << avg << " " << ref;
      const auto four = rows_of(nested, "default", "4");
      ASSERT_EQ(four.size(), body.size());
      const std::size_t di = column(single, "di");
      EXPECT_NE(four[0][di], body[0][di]) << "n = 4 must average other crossings";
    }
  }
}

// Crossings are simulated once and every variant is computed from them: a
// variant alone gives the rows it gives beside another.
TEST_F(StudyAssessments, AVariantAloneEqualsItselfBesideAnother) {
  const std::string assess = "[assessment]\ncrossings = [1, 3]\nreference_crossings = 2\n";
  const auto both = table(samples(study("", kJitter + kTwoVariants + assess), "both"));
  const auto alone = table(samples(study("", kJitter + "[[features]]\nname = \"low\"\nframes = 4\nfilters = 20\nfmax = 15\n" +
                                                assess),
                                   "alone"));
  for (const std::string n : {"1", "3"}) {
    const auto a = rows_of(alone, "low", n);
    ASSERT_FALSE(a.empty());
    EXPECT_EQ(rows_of(both, "low", n), a) << "n = " << n;
  }
  EXPECT_NE(rows_of(both, "paper", "1"), rows_of(both, "low", "1"));
  // Row order: per sample, variants in study order, n ascending.
  const std::size_t f = column(both, "feature"), c = column(both, "crossings");
  std::vector<std::string> order;
  for (std::size_t i = 1; i < both.size() && order.size() < 4; ++i) {
    const std::string k = both[i][f] + "/" + both[i][c];
    if (order.empty() || order.back() != k) order.push_back(k);
  }
  EXPECT_EQ(order, (std::vector<std::string>{"paper/1", "paper/3", "low/1", "low/3"}));
}

// Identical noise pairing: healthy test crossing k under the conditions of
// reference crossing k (fresh reference, conditions and profile shared) is
// the same noisy record, so with n = reference_crossings the DI is 0; with
// independent noise it is not.
TEST_F(StudyAssessments, IdenticalPairingOfAHealthyTwinGivesZero) {
  const std::string head = "reference = \"fresh\"\nconditions = \"shared\"\nprofile = \"shared\"\n";
  auto healthy_di = [&](const std::string& pairing, const std::string& name) {
    const auto t = table(samples(study(head, kJitter + "[features]\nframes = 4\nnoise = 0.05\nnoise_pairing = \"" +
                                                 pairing + "\"\n[assessment]\ncrossings = [1, 2]\nreference_crossings = 2\n"),
                                 name));
    const std::size_t sc = column(t, "scenario"), n = column(t, "crossings"), di = column(t, "di");
    std::vector<double> out;
    for (std::size_t i = 1; i < t.size(); ++i)
      if (t[i][sc] == "0" && t[i][n] == "2") out.push_back(std::stod(t[i][di]));
    return out;
  };
  const auto same = healthy_di("identical", "identical");
  const auto own = healthy_di("independent", "independent");
  ASSERT_FALSE(same.empty());
  for (double d : same) EXPECT_EQ(d, 0.0);
  EXPECT_GT(*std::max_element(own.begin(), own.end()), 0.0);
}

TEST_F(StudyAssessments, ThreadsLanesAndResumeGiveIdenticalBytes) {
  const std::string text = study("reference = \"fresh\"\nprofile = \"independent\"\n",
                                 kJitter + kTwoVariants + "[assessment]\ncrossings = [1, 2, 3]\nreference_crossings = 2\n", 4);
  const std::string a = samples(text, "a", "--threads 1 --lanes 1");
  const std::string b = samples(text, "b", "--threads 2 --lanes 4");
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(a, b);
  // 8 samples x 2 variants x 3 n x 4 frames + header.
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), 8 * 2 * 3 * 4 + 1);
  const fs::path cfg = write("cut.toml", text);
  const fs::path out = dir_ / "cut";
  CommandResult r = run(cfg.string() + " --out " + out.string() + " --threads 2 --lanes 2", "DRIVEBY_STUDY_STOP_AFTER=3");
  EXPECT_EQ(r.code, 130) << r.err;
  // A crash mid-sample: the first two blocks of the next sample and half a row.
  {
    const std::string part = slurp(out / "samples.csv");
    ASSERT_EQ(a.compare(0, part.size(), part), 0);
    const std::string tail = a.substr(part.size());
    std::size_t cut = 0;
    for (int i = 0; i < 8; ++i) cut = tail.find('\n', cut) + 1;
    std::ofstream(out / "samples.csv", std::ios::app) << tail.substr(0, cut + 20);
  }
  // Resume refuses changed assessments or variants.
  std::string changed = text;
  changed.replace(changed.find("crossings = [1, 2, 3]"), 21, "crossings = [1, 2, 4]");
  const fs::path cfg2 = write("changed.toml", changed);
  r = run(cfg2.string() + " --out " + out.string() + " --resume");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("another study"), std::string::npos) << r.err;
  std::string renamed = text;
  renamed.replace(renamed.find("name = \"low\""), 12, "name = \"lo\"");
  r = run(write("renamed.toml", renamed).string() + " --out " + out.string() + " --resume");
  EXPECT_EQ(r.code, 2) << r.err;
  r = run(cfg.string() + " --out " + out.string() + " --resume --threads 1 --lanes 4");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(slurp(out / "samples.csv"), a);
  // crossings.csv: one row per simulated crossing, the same prefix kept on resume.
  const std::string crossings = slurp(dir_ / "a" / "crossings.csv");
  EXPECT_EQ(std::count(crossings.begin(), crossings.end(), '\n'), 8 * (2 + 3) + 1);
  EXPECT_EQ(slurp(dir_ / "b" / "crossings.csv"), crossings);
  EXPECT_EQ(slurp(out / "crossings.csv"), crossings);
  const auto rows = table(crossings);
  const std::size_t role = column(rows, "role"), index = column(rows, "index"), nc = column(rows, "noise_crossing"),
                    ns = column(rows, "noise_substream");
  EXPECT_EQ(rows[1][role], "reference");
  EXPECT_EQ(rows[5][role], "test");
  EXPECT_EQ(rows[5][index], "2");
  EXPECT_EQ(rows[5][nc], "2");
  EXPECT_EQ(rows[5][ns], "1");
  const auto j = nlohmann::json::parse(slurp(out / "study.json"));
  EXPECT_EQ(j["feature_variants"], nlohmann::json({"paper", "low"}));
  EXPECT_EQ(j["assessment"]["crossings"], nlohmann::json({1, 2, 3}));
  EXPECT_EQ(j["assessment"]["reference_crossings"], 2);
}

TEST_F(StudyAssessments, BadAssessmentsAndVariantsAreRefused) {
  const std::string f = "[features]\nframes = 4\n";
  expect_bad(study("", f + "[assessment]\ncrossings = []\n"), "assessment.crossings", "non-empty");
  expect_bad(study("", f + "[assessment]\ncrossings = [4, 1]\n"), "assessment.crossings", "strictly ascending");
  expect_bad(study("", f + "[assessment]\ncrossings = [1, 1]\n"), "assessment.crossings", "strictly ascending");
  expect_bad(study("", f + "[assessment]\ncrossings = [0, 4]\n"), "assessment.crossings", "[1, 1024]");
  expect_bad(study("", f + "[assessment]\ncrossings = [1, 2000]\n"), "assessment.crossings", "got 2000");
  expect_bad(study("", f + "[assessment]\ncrossings = [1.5]\n"), "assessment.crossings", "integers");
  expect_bad(study("", f + "[assessment]\nreference_crossings = 0\n"), "assessment.reference_crossings", "0");
  expect_bad(study("", f + "[assessment]\naverage = \"median\"\n"), "assessment.average", "median");
  expect_bad(study("", f + "[assessment]\nlanes = 3\n"), "assessment.lanes", "unknown key");
  expect_bad(study("", "[[features]]\nname = \"a\"\nframes = 4\n[[features]]\nname = \"a\"\nframes = 4\n"), "features[2].name",
             "'a' names two feature variants");
  expect_bad(study("", "[[features]]\nname = \"a\"\nframes = 4\n[[features]]\nframes = 4\n"), "features[2].name",
             "needs a name");
  expect_bad(study("", "[[features]]\nname = \"a,b\"\nframes = 4\n"), "features[1].name", "letters, digits");
  expect_bad(study("", f + "noise_pairing = \"sometimes\"\n"), "features.noise_pairing", "'independent' or 'identical'");
  expect_bad(study("", "[[features]]\nname = \"a\"\nframes = 4\n[[features]]\nname = \"b\"\nframes = 4\nfilters = 1\n"),
             "features[2].filters", "1");
  expect_bad(study("", "[[features]]\nname = \"a\"\nframes = 4\n[[features]]\nname = \"b\"\nframes = 5\n"),
             "features[2].frames", "same number of frames");
  expect_bad(study("", "[[features]]\nname = \"a\"\nframes = 4\n[[features]]\nname = \"b\"\nframes = 4\nchannel = \"nope\"\n"),
             "features.b.channel", "nope");
  expect_bad(study("", f + "name = \"x\"\n"), "features.name", "only [[features]]");
}
