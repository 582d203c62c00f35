// `driveby study` with a random damage case: the drawn damage in
// samples.csv and crossings.csv, bytes independent of threads, lanes and
// resume, the study hash following the random definition, bad
// distributions refused naming their key before anything is written, and
// `driveby analyze` writing the tables against the drawn damage.
#include "analysis_by_hand.hpp"
#include "cli_harness.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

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
  // The random case's scenario row holds the draws' bounds, not a damage: the
  // summary says so instead of localising against it or fitting a POD on it.
  EXPECT_NE(an.out.find("scenario 1 random (damage drawn per sample, n = 4):"), std::string::npos) << an.out;
  EXPECT_EQ(an.out.find("localisation: P("), std::string::npos) << an.out;
  EXPECT_NE(an.out.find("POD: against the drawn severities"), std::string::npos) << an.out;
  EXPECT_EQ(an.out.find("observed hit rate at"), std::string::npos) << an.out;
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

// ahat.csv, report.json and the summary give a-hat's a90 and a90/95 only
// where the drawn severities support them, with hit/miss's statuses. The
// study's scores are replaced by ln score = b0 + b1 ln a + e (a the drawn
// severity, e a fixed pattern; the flat case a slope 0.05 under ten times
// the scatter) and the healthy ones by 1.00 ... 1.29 (the
// threshold, their maximum, is the decision 1.29); each case is checked
// against least squares and Student's t by hand (t_0.95 on 28 df = 1.7011,
// from the tables).
TEST_F(RandomDamageStudy, AhatA90OnlyInsideTheDrawnSeverities) {
  std::string text = random_study();
  text.replace(text.find("samples = 4"), 11, "samples = 30");
  const fs::path cfg = write("s.toml", text), base = dir_ / "base";
  ASSERT_EQ(run(cfg.string() + " --out " + base.string() + " --threads 2").code, 0);
  const std::string original = slurp(base / "samples.csv");
  const double dec = 1.29, tau = 0.05, z90 = 1.2815515655446004;
  // Pseudo-noise in [-tau, tau], not tied to the draws.
  auto e = [&](std::size_t k) { return tau * (static_cast<double>((k * 37) % 17) - 8.0) / 8.0; };
  struct Case {
    const char* name;
    double b0, b1, noise;  // noise: a multiple of the pattern e
    const char* status;
  };
  const double b_inside = std::log(dec) + z90 * tau - 2.0 * std::log(0.15);  // a90 ~ 0.15
  const double b_beyond = std::log(dec) + z90 * 4.0 * tau - 2.0 * std::log(0.40);  // a90 ~ 0.40, 4x the scatter
  for (const Case& c : {Case{"inside", b_inside, 2.0, 1.0, "ok"}, Case{"beyond", b_beyond, 2.0, 4.0, "a90_above_data"},
                        Case{"flat", 0.4, 0.05, 10.0, "slope_not_significant"}}) {
    SCOPED_TRACE(c.name);
    const fs::path d = dir_ / c.name;
    fs::create_directories(d);
    for (const char* f : {"study.json", "scenarios.csv", "crossings.csv"}) fs::copy_file(base / f, d / f);
    // samples.csv with the scores replaced (every frame of an assessment the same value).
    std::istringstream in(original);
    std::ofstream out(d / "samples.csv");
    std::string line;
    std::getline(in, line);
    out << line << "\n";
    std::vector<std::string> names;
    {
      std::stringstream ss(line);
      for (std::string x; std::getline(ss, x, ',');) names.push_back(x);
    }
    const auto col = [&](const char* n) { return std::find(names.begin(), names.end(), n) - names.begin(); };
    const auto i_sc = col("scenario"), i_k = col("sample"), i_sev = col("damage_severity"), i_di = col("di"),
               i_max = col("di_max");
    std::vector<double> a, y;  // the random case's (severity, score), once per sample
    while (std::getline(in, line)) {
      std::vector<std::string> cells;
      std::stringstream ss(line);
      for (std::string x; std::getline(ss, x, ',');) cells.push_back(x);
      if (line.back() == ',') cells.push_back("");
      const std::size_t k = std::stoul(cells[i_k]);
      double v = 1.0 + 0.01 * static_cast<double>(k);
      if (cells[i_sc] == "1") {
        const double sev = std::stod(cells[i_sev]);
        v = std::exp(c.b0 + c.b1 * std::log(sev) + c.noise * e(k));
        if (a.size() == k) a.push_back(sev), y.push_back(std::log(v));
      }
      cells[i_di] = cells[i_max] = nlohmann::json(v).dump();
      for (std::size_t j = 0; j < cells.size(); ++j) out << (j ? "," : "") << cells[j];
      out << "\n";
    }
    out.close();
    ASSERT_EQ(a.size(), 30u);
    const fs::path an = dir_ / (std::string(c.name) + "_an");
    const CommandResult r =
        driveby::test::run_driveby("analyze " + d.string() + " --no-figures --bootstrap 0 --out " + an.string(), dir_);
    ASSERT_EQ(r.code, 0) << r.err;

    // By hand: least squares of ln score on ln a, the t of the slope, a90 and POD at the largest severity.
    double xm = 0, ym = 0, lo = a[0], hi = a[0];
    for (std::size_t i = 0; i < a.size(); ++i) xm += std::log(a[i]) / 30.0, ym += y[i] / 30.0, lo = std::min(lo, a[i]),
                                                hi = std::max(hi, a[i]);
    double sxx = 0, sxy = 0, sse = 0;
    for (std::size_t i = 0; i < a.size(); ++i) sxx += std::pow(std::log(a[i]) - xm, 2), sxy += (std::log(a[i]) - xm) * (y[i] - ym);
    const double b1 = sxy / sxx, b0 = ym - b1 * xm;
    for (std::size_t i = 0; i < a.size(); ++i) sse += std::pow(y[i] - b0 - b1 * std::log(a[i]), 2);
    const double t = b1 / std::sqrt(sse / 28.0 / sxx), mu = (std::log(dec) - b0) / b1, sigma = std::sqrt(sse / 30.0) / b1;
    const double a90 = std::exp(mu + z90 * sigma);
    const std::string expected = !(t > 1.7011) ? "slope_not_significant"
                                 : a90 > hi    ? "a90_above_data"
                                 : a90 < lo    ? "a90_below_data"
                                               : "ok";
    ASSERT_EQ(expected, c.status) << "the case does not make the status it is meant to (t = " << t << ", a90 = " << a90 << ")";

    const auto rows = driveby::test::read_rows(an / "ahat.csv");
    ASSERT_EQ(rows.size(), 1u);
    const auto& row = rows[0];
    EXPECT_EQ(row.at("status"), "ok");
    EXPECT_EQ(row.at("a90_status"), c.status);
    EXPECT_EQ(row.at("a90_95_method"), "wald");
    EXPECT_NEAR(std::stod(row.at("b1")), b1, 1e-9 * (1 + std::fabs(b1)));
    const auto report = nlohmann::json::parse(slurp(an / "report.json"))["random_damage"][0]["ahat"];
    EXPECT_EQ(report["a90_status"], c.status);
    const std::string summary = r.out.substr(r.out.find("random damage"));
    if (std::string(c.status) == "ok") {
      EXPECT_NEAR(std::stod(row.at("a90_fraction")), a90, 1e-9 * a90);
      const double a9095 = std::stod(row.at("a90_95_fraction"));
      EXPECT_GT(a9095, a90);
      EXPECT_LE(a9095, hi);
      EXPECT_NEAR(report["a90"].get<double>(), a90, 1e-9 * a90);
      EXPECT_NE(summary.find("a-hat a90 "), std::string::npos) << summary;
    } else {
      EXPECT_EQ(row.at("a90_fraction"), "") << "no a90 off the data";
      EXPECT_EQ(row.at("a90_95_fraction"), "");
      EXPECT_TRUE(report["a90"].is_null());
      EXPECT_TRUE(report["a90_95"].is_null());
      EXPECT_EQ(summary.find("a-hat a90"), std::string::npos) << summary;
      // What the data do support: the model's POD at the largest drawn severity.
      const double pod = 0.5 * std::erfc(-(std::log(hi) - mu) / sigma / std::sqrt(2.0));
      EXPECT_NEAR(std::stod(row.at("pod_at_largest")), pod, 1e-9);
      EXPECT_DOUBLE_EQ(std::stod(row.at("largest_severity_fraction")), hi);
      EXPECT_LT(std::stod(row.at("pod_at_largest_lower")), pod);
      EXPECT_NE(summary.find("POD at the largest severity fitted"), std::string::npos) << summary;
    }
  }
}
