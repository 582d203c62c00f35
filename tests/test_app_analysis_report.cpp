// The analyze writers with several (feature, crossings) variants, fed a
// study and records built here (no samples.csv): every table leads with the
// variant's columns, one block per variant; warnings and the summary name
// the variant; frontier.csv has one row per (feature, damage case, n).
#include "apps/analyze/analysis_report.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <string>
#include <vector>

namespace st = driveby::stats;
namespace app = driveby::app;

namespace {

std::string header(const std::vector<std::pair<std::string, std::string>>& files, const std::string& name) {
  for (const auto& [n, text] : files)
    if (n == name) return text.substr(0, text.find('\n'));
  return "(no " + name + ")";
}

std::size_t rows(const std::vector<std::pair<std::string, std::string>>& files, const std::string& name) {
  for (const auto& [n, text] : files)
    if (n == name) {
      std::size_t k = 0;
      for (char c : text) k += c == '\n';
      return k - 1;
    }
  return 0;
}

struct Fixture {
  app::StudyResults study;
  st::AnalysisInput in;
  std::vector<double> pos, di;
  Fixture(const std::vector<std::pair<std::string, std::uint64_t>>& variants) {
    // study.json's typed record, as read_study fills it.
    EXPECT_TRUE(driveby::montecarlo::read_study_record(
        {{"study_hash", "feedface00000000"}, {"seed", 3}, {"frames", 1}, {"samples_per_scenario", 8}}, {}, &study.record));
    driveby::montecarlo::ScenarioRow h, d;
    h.scenario = 0, h.speed_kmh = 144, h.track_class = "low", h.damage = "healthy", h.severity = 0;
    h.position = std::numeric_limits<double>::quiet_NaN();
    d = h;
    d.scenario = 1, d.damage = "d25", d.severity = 0.25, d.position = 22.5;
    study.scenarios = {h, d};
    study.condition_of = {0, 0};
    study.conditions = {{144, "low"}};
    study.frames = 1;
    in.scenarios = {{0, 0.0, h.position}, {0, 0.25, 22.5}};
    in.conditions = 1;
    in.frames = 1;
    in.features.clear();
    for (const auto& [name, n] : variants) {
      std::size_t f = 0;
      while (f < in.features.size() && in.features[f] != name) ++f;
      if (f == in.features.size()) in.features.push_back(name);
      for (std::size_t s = 0; s < 2; ++s)
        for (std::uint64_t k = 0; k < 8; ++k) {
          st::AssessmentRecord r{s, k, 0.1 * k + (s == 1 ? 0.05 * n : 0.0), 22.5};
          r.feature = f;
          r.crossings = n;
          in.records.push_back(r);
          pos.push_back(22.5);
          di.push_back(r.di);
          study.sample_id.push_back(k);
        }
    }
    in.frame_position = pos;
    in.frame_di = di;
  }
};

}  // namespace

TEST(AppAnalysisReport, VariantColumnsBlocksAndText) {
  Fixture fx({{"paper", 1}, {"paper", 4}, {"matched", 1}});
  st::AnalysisOptions o;
  o.bootstrap_replicates = 0;
  const st::AnalysisResult r = st::analyze(fx.in, o);
  const app::AnalysisContext c{fx.study, fx.in, o, "dir", "max", "max over frames", true, {}, "di", {}};
  const auto files = app::analysis_tables(c, r);
  for (const char* f : {"auc.csv", "thresholds.csv", "roc.csv", "localisation.csv", "assessments.csv",
                        "distributions.csv", "span.csv", "pod.csv", "pod_curve.csv", "pod_data.csv"})
    EXPECT_EQ(header(files, f).rfind("feature,crossings,", 0), 0u) << f << ": " << header(files, f);
  EXPECT_EQ(rows(files, "thresholds.csv"), 3u);
  EXPECT_EQ(rows(files, "auc.csv"), 3u);
  EXPECT_EQ(rows(files, "assessments.csv"), 48u);
  EXPECT_EQ(rows(files, "frontier.csv"), 3u);
  const std::string summary = app::analysis_summary(c, r, app::analysis_warnings(c, r));
  EXPECT_NE(summary.find("144 km/h, track low, feature paper, n = 4: healthy n = 8"), std::string::npos) << summary;
  EXPECT_NE(summary.find("frontier"), std::string::npos) << summary;
  const auto rep = app::analysis_report(c, r, {}, {});
  ASSERT_EQ(rep["thresholds"].size(), 3u);
  EXPECT_EQ(rep["thresholds"][1]["feature"], "paper");
  EXPECT_EQ(rep["thresholds"][1]["crossings"], 4);
  EXPECT_EQ(rep["thresholds"][2]["feature"], "matched");
  ASSERT_EQ(rep["frontier"].size(), 2u);
  EXPECT_EQ(rep["frontier"][0]["points"].size(), 2u);
}

TEST(AppAnalysisReport, OneDefaultVariantHasNoVariantColumns) {
  Fixture fx({{"default", 1}});
  st::AnalysisOptions o;
  o.bootstrap_replicates = 0;
  const st::AnalysisResult r = st::analyze(fx.in, o);
  const app::AnalysisContext c{fx.study, fx.in, o, "dir", "max", "max over frames", true, {}, "di", {}};
  const auto files = app::analysis_tables(c, r);
  EXPECT_EQ(header(files, "auc.csv").rfind("scenario,damage,", 0), 0u);
  EXPECT_EQ(header(files, "assessments.csv"), "scenario,sample,severity,di,peak_position");
  // One variant not named default, or n != 1: the columns are there.
  Fixture one({{"default", 4}});
  const st::AnalysisResult r4 = st::analyze(one.in, o);
  const app::AnalysisContext c4{one.study, one.in, o, "dir", "max", "max over frames", true, {}, "di", {}};
  EXPECT_EQ(header(app::analysis_tables(c4, r4), "assessments.csv").rfind("feature,crossings,", 0), 0u);
}
