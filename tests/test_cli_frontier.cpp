// `driveby analyze` on study directories written by hand here (study.json,
// scenarios.csv, samples.csv): frontier.csv against hand-computed AUCs
// (pair counts) and Clopper-Pearson bounds (a bisection on the binomial
// tail), crossings_needed, the feature/crossings columns, --summary zmax
// against a naive leave-one-out computation, and bad options refused with
// exit code 2 naming the option.
#include "analysis_by_hand.hpp"
#include "cli_harness.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace fs = std::filesystem;

namespace {

using driveby::test::CommandResult;
using driveby::test::read_rows;
using driveby::test::slurp;
constexpr auto cp_lower = driveby::test::clopper_pearson_lower;

struct Variant {
  std::string feature;
  std::uint64_t crossings;
};

/// DI of (scenario, sample, variant index, frame).
using DiFn = std::function<double(std::size_t, std::size_t, std::size_t, std::size_t)>;

/// A study directory by hand: scenario 0 healthy, 1 (10 %) and 2 (30 %) at
/// 20 m, one condition (144 km/h, track low), `per` samples a scenario,
/// `frames` frames at x = 10 f. With `labelled`, samples.csv carries the
/// feature and crossings columns, rows by sample, then variant, then frame.
fs::path write_study(const fs::path& dir, std::size_t per, std::size_t frames, const std::vector<Variant>& variants,
                     bool labelled, const DiFn& di) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  nlohmann::json meta = {{"study_hash", "0123456789abcdef"}, {"seed", 5},         {"frames", frames},
                         {"samples_per_scenario", per},      {"status", "complete"}};
  if (labelled) {  // as `driveby study` declares its variants and n
    std::vector<std::string> names;
    std::vector<std::uint64_t> ns;
    for (const auto& v : variants) {
      if (std::find(names.begin(), names.end(), v.feature) == names.end()) names.push_back(v.feature);
      if (std::find(ns.begin(), ns.end(), v.crossings) == ns.end()) ns.push_back(v.crossings);
    }
    meta["feature_variants"] = names;
    meta["assessment"] = {{"crossings", ns}, {"reference_crossings", 1}, {"average", "mfcc"}};
  }
  std::ofstream(dir / "study.json") << meta.dump(2) << "\n";
  std::ofstream(dir / "scenarios.csv")
      << "scenario,speed_kmh,track_class,damage,regions,severity,position,length,samples\n"
      << "0,144,low,healthy,0,0,,," << per << "\n"
      << "1,144,low,d10,1,0.1,20,4.5," << per << "\n"
      << "2,144,low,d30,1,0.3,20,4.5," << per << "\n";
  std::ofstream s(dir / "samples.csv");
  s << "scenario,sample," << (labelled ? "feature,crossings," : "")
    << "speed_kmh,payload,ei_factor,profile_scenario,profile_sample,profile_substream,ref_speed_kmh,ref_payload,"
       "ref_ei_factor,ref_profile_scenario,ref_profile_sample,ref_profile_substream,ok,frame,position,di,di_max,"
       "di_max_position\n";
  for (std::size_t sc = 0; sc < 3; ++sc)
    for (std::size_t k = 0; k < per; ++k)
      for (std::size_t v = 0; v < variants.size(); ++v) {
        double mx = -1, at = 0;
        for (std::size_t f = 0; f < frames; ++f)
          if (di(sc, k, v, f) > mx) mx = di(sc, k, v, f), at = 10.0 * f;
        for (std::size_t f = 0; f < frames; ++f) {
          s << sc << "," << k << ",";
          if (labelled) s << variants[v].feature << "," << variants[v].crossings << ",";
          s << "144,1,1,0,18446744073709551615,0,144,1,1,0,18446744073709551615,0,1," << f << "," << 10.0 * f << ","
            << nlohmann::json(di(sc, k, v, f)).dump() << "," << nlohmann::json(mx).dump() << "," << at << "\n";
        }
      }
  return dir;
}

class Frontier : public ::testing::Test {
 protected:
  fs::path root_ = driveby::test::fresh_scratch_dir("frontier");
  void TearDown() override { fs::remove_all(root_); }
  CommandResult analyze(const std::string& args) { return driveby::test::run_driveby("analyze " + args, root_); }
  void expect_refused(const std::string& args, const std::string& what) {
    const CommandResult r = analyze(args);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.out << r.err;
    EXPECT_NE(r.err.find("driveby analyze: error: " + what), std::string::npos) << "expected '" << what << "' in: " << r.err;
  }
};

/// Hits (DI above every healthy one) of each damaged (scenario, variant) out of 40.
struct Design {
  std::vector<Variant> variants;
  std::map<std::pair<std::size_t, std::size_t>, std::size_t> hits;
  DiFn di() const {
    return [this](std::size_t sc, std::size_t k, std::size_t v, std::size_t f) {
      if (sc == 0) return 0.1 + 0.001 * k + 0.0001 * f + 0.01 * v;  // healthy: [0.1, 0.2)
      const bool hit = k < hits.at({sc, v});
      return f == 1 ? (hit ? 1.0 + 0.01 * k : 0.01 + 0.0001 * k) : 0.001;
    };
  }
};

void check_frontier(const fs::path& out, const Design& d, std::size_t per,
                    const std::map<std::pair<std::size_t, std::string>, std::string>& needed) {
  const auto rows = read_rows(out / "frontier.csv");
  ASSERT_EQ(rows.size(), 2 * d.variants.size());
  for (const auto& r : rows) {
    std::size_t v = 0;
    while (v < d.variants.size() && !(d.variants[v].feature == r.at("feature") &&
                                      std::to_string(d.variants[v].crossings) == r.at("crossings")))
      ++v;
    ASSERT_LT(v, d.variants.size()) << r.at("feature") << " " << r.at("crossings");
    const std::size_t sc = std::stoul(r.at("scenario"));
    const std::size_t h = d.hits.at({sc, v});
    SCOPED_TRACE(r.at("feature") + " n=" + r.at("crossings") + " scenario " + r.at("scenario"));
    EXPECT_EQ(r.at("speed_kmh"), "144");
    EXPECT_EQ(r.at("track_class"), "low");
    EXPECT_EQ(r.at("n_damaged"), std::to_string(per));
    EXPECT_EQ(r.at("n_healthy"), std::to_string(per));
    EXPECT_EQ(r.at("detected"), std::to_string(h));
    EXPECT_NEAR(std::stod(r.at("detection_rate")), static_cast<double>(h) / per, 1e-15);
    EXPECT_NEAR(std::stod(r.at("detection_lower")), cp_lower(h, per, 0.95), 1e-9);
    // Every hit is above and every miss below every healthy DI: AUC = hits / per exactly.
    EXPECT_NEAR(std::stod(r.at("auc")), static_cast<double>(h) / per, 1e-15);
    EXPECT_EQ(r.at("pod"), "0.9");
    EXPECT_EQ(r.at("crossings_needed"), needed.at({sc, r.at("feature")}));
  }
}

}  // namespace

TEST_F(Frontier, DefaultStudyFrontierCsv) {
  const std::size_t per = 40;
  Design d{{{"default", 1}}, {{{1, 0}, 20}, {{2, 0}, 40}}};
  const fs::path s = write_study(root_ / "s", per, 3, d.variants, false, d.di());
  const CommandResult r = analyze(s.string() + " --out " + (root_ / "a").string() + " --no-figures --bootstrap 0");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_EQ(slurp(root_ / "a" / "frontier.csv").substr(0, slurp(root_ / "a" / "frontier.csv").find('\n')),
            "speed_kmh,track_class,feature,scenario,damage,severity,position,crossings,n_damaged,n_healthy,auc,"
            "auc_lower,auc_upper,far,null_threshold,detected,detection_rate,detection_lower,detection_upper,"
            "confidence,pod,crossings_needed");
  // 20/40: lower bound 0.34, none; 40/40: 0.912 >= 0.9 at n = 1.
  check_frontier(root_ / "a", d, per, {{{1, "default"}, ""}, {{2, "default"}, "1"}});
  // A default study's other tables carry no feature/crossings columns.
  EXPECT_EQ(slurp(root_ / "a" / "assessments.csv").substr(0, 34), "scenario,sample,severity,di,peak_p");
  // --pod 0.95: 40/40 no longer suffices.
  ASSERT_EQ(analyze(s.string() + " --out " + (root_ / "b").string() + " --no-figures --bootstrap 0 --pod 0.95").code, 0);
  const auto rows = read_rows(root_ / "b" / "frontier.csv");
  for (const auto& x : rows) EXPECT_EQ(x.at("crossings_needed"), "");
}

TEST_F(Frontier, ZmaxMatchesLeaveOneOutByHand) {
  const std::size_t per = 6, F = 4;
  auto di = [](std::size_t sc, std::size_t k, std::size_t, std::size_t f) {
    const double base = 0.1 + 0.05 * std::fmod(0.37 * (k + 1) * (f + 2) + 0.11 * f * f, 1.0);
    return base + (sc > 0 && f == 2 ? 0.02 * sc : 0.0) + (sc > 0 && f == 0 ? 0.03 : 0.0);
  };
  const fs::path s = write_study(root_ / "s", per, F, {{"default", 1}}, false, di);
  const CommandResult r =
      analyze(s.string() + " --out " + (root_ / "a").string() + " --no-figures --bootstrap 0 --summary zmax");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const auto rows = read_rows(root_ / "a" / "assessments.csv");
  ASSERT_EQ(rows.size(), 3 * per);
  for (const auto& row : rows) {
    const std::size_t sc = std::stoul(row.at("scenario")), k = std::stoul(row.at("sample"));
    double best = -1e300, at = -1;
    for (std::size_t f = 0; f < F; ++f) {
      std::vector<double> ref;
      for (std::size_t j = 0; j < per; ++j)
        if (!(sc == 0 && j == k)) ref.push_back(di(0, j, 0, f));
      double mu = 0, ss = 0;
      for (double x : ref) mu += x / ref.size();
      for (double x : ref) ss += (x - mu) * (x - mu);
      const double z = (di(sc, k, 0, f) - mu) / std::sqrt(ss / (ref.size() - 1));
      if (z > best) best = z, at = 10.0 * f;
    }
    SCOPED_TRACE(row.at("scenario") + "/" + row.at("sample"));
    EXPECT_NEAR(std::stod(row.at("di")), best, 1e-9 * std::max(1.0, std::fabs(best)));
    EXPECT_EQ(std::stod(row.at("peak_position")), at);
  }
  // Localisation for zmax and for the DI maximum, side by side.
  const auto loc = read_rows(root_ / "a" / "localisation.csv");
  ASSERT_EQ(loc.size(), 4u);
  EXPECT_EQ(loc[0].at("summary"), "zmax");
  EXPECT_EQ(loc[1].at("summary"), "max");
  EXPECT_EQ(loc[0].at("scenario"), loc[1].at("scenario"));
  for (const auto& x : loc) EXPECT_EQ(x.at("tolerance"), "10");
  const std::string text = slurp(root_ / "a" / "localisation.csv");
  EXPECT_EQ(text.find("nan"), std::string::npos) << text;
  // The default summary keeps localisation.csv as it was: no summary column.
  ASSERT_EQ(analyze(s.string() + " --out " + (root_ / "m").string() + " --no-figures --bootstrap 0").code, 0);
  EXPECT_EQ(slurp(root_ / "m" / "localisation.csv").rfind("scenario,damage,", 0), 0u);
}

TEST_F(Frontier, BadOptionsExit2NamingTheOption) {
  const std::size_t per = 3;
  auto di = [](std::size_t sc, std::size_t k, std::size_t, std::size_t f) { return 0.1 + 0.01 * k + 0.001 * f + sc; };
  const fs::path s = write_study(root_ / "s", per, 3, {{"default", 1}}, false, di);
  for (const char* v : {"0", "1", "1.5", "-0.1", "nan"})
    expect_refused(s.string() + " --no-figures --pod " + v, std::string("--pod ") + v + ": ");
  // 3 healthy samples: 2 left after leaving one out.
  expect_refused(s.string() + " --no-figures --out " + (root_ / "z").string() + " --summary zmax",
                 "--summary zmax: ");
  const CommandResult r = analyze(s.string() + " --no-figures --out " + (root_ / "z").string() + " --summary zmax");
  EXPECT_NE(r.err.find("144 km/h, track low, feature default, crossings 1 has 3 healthy records; zmax needs at least 4"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(root_ / "z" / "report.json"));
  // One more healthy sample and it runs.
  const fs::path s4 = write_study(root_ / "s4", 4, 3, {{"default", 1}}, false, di);
  EXPECT_EQ(analyze(s4.string() + " --no-figures --bootstrap 0 --out " + (root_ / "z4").string() + " --summary zmax").code, 0);
}

TEST_F(Frontier, VariantsAndCrossingsFromSamplesCsv) {
  const std::size_t per = 40;
  // paper: 30 % misses half at n = 1 and is always found from n = 4 on
  // (needed 4); 10 % never reaches 0.9 (needed: none). matched: every
  // assessment detected at every n (needed 1).
  Design d{{{"paper", 1}, {"paper", 4}, {"paper", 16}, {"matched", 1}, {"matched", 4}, {"matched", 16}}, {}};
  for (std::size_t v = 0; v < 6; ++v) {
    d.hits[{1, v}] = v < 3 ? 5 + v : 40;
    d.hits[{2, v}] = v == 0 ? 20 : 40;
  }
  const fs::path s = write_study(root_ / "s", per, 3, d.variants, true, d.di());
  const CommandResult r = analyze(s.string() + " --out " + (root_ / "a").string() + " --no-figures --bootstrap 0");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  check_frontier(root_ / "a", d, per,
                 {{{1, "paper"}, ""}, {{2, "paper"}, "4"}, {{1, "matched"}, "1"}, {{2, "matched"}, "1"}});
  // Every table leads with the variant's columns; one threshold per variant.
  for (const char* f : {"auc.csv", "thresholds.csv", "localisation.csv", "assessments.csv", "roc.csv", "span.csv"})
    EXPECT_EQ(slurp(root_ / "a" / f).rfind("feature,crossings,", 0), 0u) << f;
  const auto thr = read_rows(root_ / "a" / "thresholds.csv");
  ASSERT_EQ(thr.size(), 6u);
  for (const auto& t : thr) EXPECT_EQ(t.at("n_null"), std::to_string(per));
  EXPECT_EQ(read_rows(root_ / "a" / "assessments.csv").size(), 3 * per * 6);
  const auto rep = nlohmann::json::parse(slurp(root_ / "a" / "report.json"));
  ASSERT_EQ(rep["frontier"].size(), 4u);
  EXPECT_EQ(rep["frontier"][1]["crossings_needed"], 4);
  EXPECT_TRUE(rep["frontier"][0]["crossings_needed"].is_null());
  EXPECT_EQ(rep["auc"][0]["feature"], "paper");
  EXPECT_NE(r.out.find("feature paper, n = 4"), std::string::npos) << r.out;
}
