// `driveby study` with a random damage case: the drawn damage in
// samples.csv and crossings.csv, bytes independent of threads, lanes and
// resume, the study hash following the random definition, bad
// distributions refused naming their key before anything is written, and
// `driveby analyze` writing the tables against the drawn damage.
#include "cli_harness.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <string>

namespace fs = std::filesystem;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

const char* kRandomRegion =
    "[[grid.damage.regions]]\n"
    "position = { distribution = \"uniform\", min = 4.5, max = 40.5 }\n"
    "length = 1.2\n"
    "severity = { distribution = \"uniform\", min = 0.05, max = 0.30 }\n";

/// One car on the bare bridge, a healthy and a random case.
std::string random_study(const std::string& region = kRandomRegion, const std::string& case_extra = "") {
  return std::string("[study]\nseed = 3\nsamples = 4\n") +
         "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[[grid.damage]]\nname = \"random\"\n" + case_extra + region +
         "[features]\nnoise = 0.02\nframes = 12\n"
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n";
}

class RandomDamageStudy : public driveby::test::ScratchDirTest {
 protected:
  RandomDamageStudy() : ScratchDirTest("random_damage_") {}
  CommandResult run(const std::string& args, const std::string& env = "") {
    return driveby::test::run_driveby("study " + args + " --quiet", dir_, env);
  }
  void expect_bad(const std::string& text, const std::string& key, const std::string& what = "") {
    driveby::test::expect_study_refused(dir_, text, key, what);
  }
};

std::string column(const std::string& csv, const std::string& name, std::size_t row) {
  auto cells = [](const std::string& line) {
    std::vector<std::string> c;
    std::size_t a = 0;
    while (true) {
      const std::size_t b = line.find(',', a);
      c.push_back(line.substr(a, b - a));
      if (b == std::string::npos) break;
      a = b + 1;
    }
    return c;
  };
  std::size_t end = csv.find('\n');
  const auto header = cells(csv.substr(0, end));
  std::size_t start = end + 1;
  for (std::size_t k = 0; k < row; ++k) start = csv.find('\n', start) + 1;
  const auto line = cells(csv.substr(start, csv.find('\n', start) - start));
  const auto at = std::find(header.begin(), header.end(), name) - header.begin();
  return static_cast<std::size_t>(at) < line.size() ? line[static_cast<std::size_t>(at)] : "<none>";
}

}  // namespace

TEST_F(RandomDamageStudy, DrawnDamageInTheOutputsIdenticalForThreadsLanesAndResume) {
  const fs::path cfg = write("s.toml", random_study());
  const fs::path a = dir_ / "a", b = dir_ / "b", cut = dir_ / "cut";
  ASSERT_EQ(run(cfg.string() + " --out " + a.string() + " --threads 1 --lanes 1").code, 0);
  ASSERT_EQ(run(cfg.string() + " --out " + b.string() + " --threads 2 --lanes 4").code, 0);
  const std::string samples = slurp(a / "samples.csv"), crossings = slurp(a / "crossings.csv");
  EXPECT_EQ(slurp(b / "samples.csv"), samples);
  EXPECT_EQ(slurp(b / "crossings.csv"), crossings);
  ASSERT_EQ(run(cfg.string() + " --out " + cut.string() + " --threads 2", "DRIVEBY_STUDY_STOP_AFTER=5").code, 130);
  ASSERT_EQ(run(cfg.string() + " --out " + cut.string() + " --resume --threads 1 --lanes 2").code, 0);
  EXPECT_EQ(slurp(cut / "samples.csv"), samples);
  EXPECT_EQ(slurp(cut / "crossings.csv"), crossings);

  // Sample 0 of the random case (scenario 1): rows 4 x 12 on; its one region.
  const std::string regions = column(samples, "damage_regions", 4 * 12);
  const std::string severity = column(samples, "damage_severity", 4 * 12);
  EXPECT_EQ(std::count(regions.begin(), regions.end(), ':'), 2) << regions;
  EXPECT_EQ(regions.substr(regions.rfind(':') + 1), severity);
  const double s = std::stod(severity), x = std::stod(column(samples, "damage_position", 4 * 12));
  EXPECT_GE(s, 0.05);
  EXPECT_LE(s, 0.30);
  EXPECT_GE(x, 4.5);
  EXPECT_LE(x, 40.5);
  EXPECT_EQ(column(samples, "damage_length", 4 * 12), "1.2");
  // The healthy case's rows: no regions, severity 0.
  EXPECT_EQ(column(samples, "damage_regions", 0), "");
  EXPECT_EQ(column(samples, "damage_severity", 0), "0");
  // Another sample draws another damage.
  EXPECT_NE(column(samples, "damage_severity", 5 * 12), severity);
  // scenarios.csv: the case by the largest severity it can draw.
  EXPECT_NE(slurp(a / "scenarios.csv").find("1,144,low,random,1,0.3,22.5,1.2,4"), std::string::npos)
      << slurp(a / "scenarios.csv");
  EXPECT_NE(crossings.find(regions), std::string::npos);

  // The hash follows the random definition: a resume with another severity range is refused.
  std::string other = random_study();
  other.replace(other.find("max = 0.30"), 10, "max = 0.31");
  const fs::path cfg2 = write("other.toml", other);
  const CommandResult r = run(cfg2.string() + " --out " + cut.string() + " --resume");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("another study"), std::string::npos) << r.err;

  // analyze: the tables against the drawn damage.
  const CommandResult an = driveby::test::run_driveby("analyze " + a.string() + " --no-figures --bootstrap 0", dir_);
  EXPECT_EQ(an.code, 0) << an.err;
  const fs::path at = a / "analysis" / "max-di";  // analyze's default folder
  for (const char* f : {"pod_severity.csv", "pod_severity_curve.csv", "ahat.csv", "localisation_position.csv",
                        "random_damage_data.csv", "frontier_severity.csv"})
    EXPECT_TRUE(fs::exists(at / f)) << f;
  const std::string data = slurp(at / "random_damage_data.csv");
  EXPECT_EQ(std::count(data.begin(), data.end(), '\n'), 1 + 4);
  EXPECT_EQ(column(data, "severity", 0), severity);
  const auto report = nlohmann::json::parse(slurp(at / "report.json"));
  EXPECT_EQ(report["random_damage"].size(), 1u);
}

TEST_F(RandomDamageStudy, BadDistributionsAreRefusedNamingTheKey) {
  auto region = [](const std::string& position, const std::string& length, const std::string& severity) {
    return "[[grid.damage.regions]]\nposition = " + position + "\nlength = " + length + "\nseverity = " + severity + "\n";
  };
  const std::string u = "{ distribution = \"uniform\", min = 0.05, max = 0.30 }";
  expect_bad(random_study(region("{ distribution = \"uniform\", min = 0.0, max = 40.0 }", "1.2", u)),
             "grid.damage[2].regions[1].position", "inside the span");
  expect_bad(random_study(region("{ distribution = \"normal\", mean = 22.5, sd = 3.0 }", "1.2", u)),
             "grid.damage[2].regions[1].position", "inside the span");
  expect_bad(random_study(region("{ distribution = \"uniform\", min = 4.5, max = 40.5 }", "0.6", u)),
             "grid.damage[2].regions[1].length", "element");
  expect_bad(random_study(region("22.5", "1.2", "{ distribution = \"uniform\", min = 0.5, max = 1.0 }")),
             "grid.damage[2].regions[1].severity", "[0, 1)");
  expect_bad(random_study(region("22.5", "1.2", "{ distribution = \"lognormal\", mean = 0.1 }")),
             "grid.damage[2].regions[1].severity.distribution", "uniform");
  expect_bad(random_study(region("22.5", "{ distribution = \"uniform\", min = 1.2, max = 1.2, spread = 1 }", u)),
             "grid.damage[2].regions[1].length.spread");
  expect_bad(random_study(kRandomRegion, "count = { distribution = \"normal\", mean = 1.0, sd = 0.5 }\n"),
             "grid.damage[2].count", ">= 0");
  expect_bad(random_study(kRandomRegion, "count = { distribution = \"uniform\", min = 0, max = 1000 }\n"),
             "grid.damage[2].count", "at most");
  expect_bad(random_study(std::string(kRandomRegion) + kRandomRegion, "count = 2\n"), "grid.damage[2].count",
             "exactly one");
}

TEST_F(RandomDamageStudy, WithNoveltyScoresBothColumnGroupsAndTheSameBytesForAnyLanes) {
  // Random damage and [scores] together: the drawn-damage columns and the
  // score columns both in samples.csv, the training crossings (healthy) in
  // crossings.csv beside the drawn damage, and the bytes independent of
  // threads and lanes; analyze reads it with another score.
  const fs::path cfg = write("s.toml", random_study() + "[scores]\ntraining_crossings = 8\n");
  const fs::path a = dir_ / "a", b = dir_ / "b";
  ASSERT_EQ(run(cfg.string() + " --out " + a.string() + " --threads 1 --lanes 1").code, 0);
  ASSERT_EQ(run(cfg.string() + " --out " + b.string() + " --threads 2 --lanes 5").code, 0);
  const std::string samples = slurp(a / "samples.csv");
  EXPECT_EQ(slurp(b / "samples.csv"), samples);
  EXPECT_EQ(slurp(b / "crossings.csv"), slurp(a / "crossings.csv"));
  const std::string header = samples.substr(0, samples.find('\n'));
  EXPECT_NE(header.find("damage_regions,damage_count,damage_severity"), std::string::npos) << header;
  EXPECT_NE(header.find("mahalanobis,pca,regressed"), std::string::npos) << header;
  EXPECT_FALSE(column(samples, "mahalanobis", 4 * 12).empty());
  EXPECT_NE(slurp(a / "crossings.csv").find("\ntraining,"), std::string::npos);
  const auto j = nlohmann::json::parse(slurp(a / "study.json"));
  EXPECT_EQ(j["runs"][0]["structures_factorised"], 1) << "random damage and training crossings on one factorisation";
  const CommandResult an =
      driveby::test::run_driveby("analyze " + a.string() + " --no-figures --bootstrap 0 --score pca", dir_);
  EXPECT_EQ(an.code, 0) << an.err;
  EXPECT_TRUE(fs::exists(a / "analysis" / "max-pca" / "ahat.csv"));
  // analyze wrote into its folder inside the study's and left the study's files alone.
  EXPECT_EQ(slurp(a / "crossings.csv"), slurp(b / "crossings.csv"));
  EXPECT_EQ(slurp(a / "samples.csv"), samples);
}
