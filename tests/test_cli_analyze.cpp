// `driveby analyze`: a tiny study (one car on the bare bridge, healthy and two
// damage cases) run once, then analysed: every output file with its documented
// columns, AUC in [0, 1] and well above 0.5 for the clearly damaged case, the
// AUC equal to stats::auc_mann_whitney recomputed from samples.csv, figures
// (PNG) made by /usr/bin/python3, and bad input refused with exit code 2.
#include "apps/common/csv_table.hpp"
#include "stats/roc.hpp"

#include "analysis_by_hand.hpp"
#include "cli_harness.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <regex>
#include <string>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;

namespace {

using driveby::test::CommandResult;
using driveby::test::read_rows;
using driveby::test::slurp;

std::string first_line(const fs::path& p) {
  std::ifstream in(p);
  std::string l;
  std::getline(in, l);
  return l;
}

/// Healthy, 10 % and 30 % stiffness loss at mid-span; one car on the bare
/// bridge, baseline reference, the test crossing on the baseline's profile at
/// the nominal speed and payload, 0.2 % noise: the healthy DI is noise only,
/// so the 30 % case separates completely and the 10 % case hardly at all
/// (under a second on one core).
const char* kStudy =
    "[study]\nseed = 11\nsamples = 12\n"
    "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
    "[[grid.damage]]\nname = \"healthy\"\n"
    "[[grid.damage]]\nname = \"d10\"\nregions = [{ position = 22.5, severity = 0.10 }]\n"
    "[[grid.damage]]\nname = \"d30\"\nregions = [{ position = 22.5, severity = 0.30 }]\n"
    "[features]\nnoise = 0.002\n"
    "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n";

class Analyze : public ::testing::Test {
 protected:
  static fs::path root_, study_;
  static int study_rc_;

  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() /
            ("driveby_analyze_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
             std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    const fs::path cfg = root_ / "tiny.toml";
    std::ofstream(cfg) << kStudy;
    study_ = root_ / "study";
    const std::string cmd = std::string(DRIVEBY_BINARY) + " study " + cfg.string() + " --out " + study_.string() +
                            " --quiet > /dev/null 2> " + (root_ / "study_err.txt").string();
    study_rc_ = WEXITSTATUS(std::system(cmd.c_str()));
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  void SetUp() override { ASSERT_EQ(study_rc_, 0) << slurp(root_ / "study_err.txt"); }

  static CommandResult analyze(const std::string& args, const std::string& env = "") {
    return driveby::test::run_driveby("analyze " + args, root_, env);
  }
  static void expect_refused(const std::string& args, const std::string& what) {
    const CommandResult r = analyze(args);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.out << r.err;
    EXPECT_NE(r.err.find("driveby analyze: error: "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << "expected '" << what << "' in: " << r.err;
  }
  /// A copy of the study directory to damage.
  static fs::path copy_study(const std::string& name) {
    const fs::path d = root_ / name;
    fs::remove_all(d);
    fs::copy(study_, d, fs::copy_options::recursive);
    return d;
  }
};
fs::path Analyze::root_, Analyze::study_;
int Analyze::study_rc_ = -1;

}  // namespace

TEST_F(Analyze, WritesEveryFileWithTheDocumentedColumns) {
  const fs::path out = root_ / "a1";
  const CommandResult r = analyze(study_.string() + " --out " + out.string() + " --no-figures");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const std::map<std::string, std::string> headers{
      {"roc.csv", "scenario,damage,speed_kmh,track_class,severity,point,threshold,fpr,tpr"},
      {"auc.csv",
       "scenario,damage,speed_kmh,track_class,severity,position,n_damaged,n_healthy,auc,delong_se,delong_lower,"
       "delong_upper,delong_interval,hanley_mcneil_se,bootstrap_replicates,bootstrap_se,bootstrap_lower,"
       "bootstrap_upper,far,tpr_at_far,fpr_at_far,roc_threshold_at_far,tpr_at_far_interpolated,null_threshold,"
       "detection_rate,detection_lower,detection_upper,di_mean,di_sd,null_mean,warnings"},
      {"thresholds.csv",
       "speed_kmh,track_class,n_null,far,confidence,threshold,source,resolved,far_status,rank,in_sample_far,"
       "expected_far,far_upper_bound,n_for_expected_far,n_for_far_bound,empirical_quantile,bound_available,"
       "bound_rank,upper_bound,bound_coverage,min_n_for_bound,gpd_status,gpd_u,gpd_exceedances,gpd_xi,gpd_se_xi,"
       "gpd_sigma,gpd_se_sigma,gpd_anderson_darling,gpd_ks_p_value,gpd_poor_fit,gpd_few_exceedances,"
       "gpd_shape_at_bound,gpd_threshold,gpd_se,gpd_upper_bound,gpd_extrapolated,null_mean,null_sd,null_max,warnings"},
      {"pod.csv",
       "speed_kmh,track_class,threshold,n,n_hits,severities,status,link,beta0,beta1,mu,sigma,cov_beta0,cov_beta01,"
       "cov_beta1,log_likelihood,iterations,log_likelihood_null,slope_p_value,severity_min_fraction,"
       "severity_max_fraction,a90_status,a90_fraction,se_log_a90,a90_95_method,a90_95_fraction,a90_95_wald_fraction,"
       "a90_95_band_fraction,separation_fraction,largest_severity_fraction,n_at_largest,hits_at_largest,"
       "hit_rate_at_largest,hit_rate_at_largest_lower,hit_rate_at_largest_upper,warnings"},
      {"pod_curve.csv", "speed_kmh,track_class,severity,pod,lower,upper"},
      {"pod_data.csv", "speed_kmh,track_class,severity,n,hits,hit_rate,wilson_lower,wilson_upper"},
      {"localisation.csv",
       "scenario,damage,speed_kmh,track_class,severity,true_position,tolerance,n,mean_error,sd_error,median_error,"
       "rmse,max_abs_error,abs_error_q50,abs_error_q90,abs_error_q95,within,p_within,wilson_lower,wilson_upper,"
       "exact_lower,exact_upper,detected_n,detected_within,detected_p_within,detected_wilson_lower,"
       "detected_wilson_upper"},
      {"assessments.csv", "scenario,sample,severity,di,peak_position"},
      {"distributions.csv", "scenario,x,density,bandwidth"},
      {"span.csv", "scenario,frame,position,n,mean,sd,q05,q25,q50,q75,q95"}};
  for (const auto& [file, header] : headers) {
    ASSERT_TRUE(fs::exists(out / file)) << file;
    EXPECT_EQ(first_line(out / file), header) << file;
  }
  // Per damaged scenario: AUC in [0, 1], CIs around it; the 30 % case clearly separated.
  const auto auc = read_rows(out / "auc.csv");
  ASSERT_EQ(auc.size(), 2u);
  for (const auto& row : auc) {
    const double a = std::stod(row.at("auc"));
    EXPECT_GE(a, 0.0);
    EXPECT_LE(a, 1.0);
    EXPECT_LE(std::stod(row.at("delong_lower")), a);
    EXPECT_GE(std::stod(row.at("delong_upper")), a);
    EXPECT_LE(std::stod(row.at("bootstrap_lower")), std::stod(row.at("bootstrap_upper")));
    EXPECT_EQ(row.at("n_healthy"), "12");
    EXPECT_EQ(row.at("n_damaged"), "12");
  }
  EXPECT_EQ(auc[1].at("damage"), "d30");
  EXPECT_GT(std::stod(auc[1].at("auc")), 0.8);
  const auto thr = read_rows(out / "thresholds.csv");
  ASSERT_EQ(thr.size(), 1u);
  EXPECT_EQ(thr[0].at("n_null"), "12");
  EXPECT_EQ(thr[0].at("source"), "sample_max");  // FAR 0.01 < 1/12 and too few exceedances for a GPD
  // The sample maximum itself (not a quantile interpolated below it), flagged as not certifying 0.01:
  // its expected FAR is 1/13, its 0.95 upper bound 1 - 0.05^(1/12).
  EXPECT_EQ(thr[0].at("threshold"), thr[0].at("null_max"));
  EXPECT_EQ(thr[0].at("far_status"), "not_certified");
  EXPECT_EQ(std::stod(thr[0].at("in_sample_far")), 0.0);
  EXPECT_NEAR(std::stod(thr[0].at("expected_far")), 1.0 / 13.0, 1e-12);
  EXPECT_NEAR(std::stod(thr[0].at("far_upper_bound")), 1.0 - std::pow(0.05, 1.0 / 12.0), 1e-12);
  EXPECT_EQ(thr[0].at("n_for_expected_far"), "99");
  EXPECT_EQ(thr[0].at("n_for_far_bound"), "299");
  EXPECT_NE(r.out.find("FAR 0.01 NOT certified: expected FAR 1/13"), std::string::npos) << r.out;
  const auto loc = read_rows(out / "localisation.csv");
  ASSERT_EQ(loc.size(), 2u);
  const double p = std::stod(loc[1].at("p_within"));
  EXPECT_GE(p, std::stod(loc[1].at("wilson_lower")));
  EXPECT_LE(p, std::stod(loc[1].at("wilson_upper")));
  const auto pod = read_rows(out / "pod.csv");
  ASSERT_EQ(pod.size(), 1u);
  EXPECT_EQ(pod[0].at("status"), "complete_separation");  // d10 never detected, d30 always
  EXPECT_EQ(pod[0].at("a90_fraction"), "");
  // The bound the data do support instead: the observed hit rate at the largest severity (d30: 12 of 12).
  EXPECT_EQ(pod[0].at("a90_status"), "complete_separation");
  EXPECT_EQ(pod[0].at("hits_at_largest"), pod[0].at("n_at_largest"));
  EXPECT_NE(r.out.find("observed hit rate at 0.3: 12/12 = 1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("POD: no a90: complete_separation"), std::string::npos) << r.out;
  // report.json: the inputs and the same numbers.
  const auto rep = nlohmann::json::parse(slurp(out / "report.json"));
  const auto sj = nlohmann::json::parse(slurp(study_ / "study.json"));
  EXPECT_EQ(rep["inputs"]["study_hash"], sj["study_hash"]);
  EXPECT_EQ(rep["inputs"]["far"], 0.01);
  EXPECT_EQ(rep["inputs"]["summary"], "max");
  EXPECT_EQ(rep["auc"].size(), 2u);
  EXPECT_EQ(rep["figures"]["status"], "skipped");
  // The closing line names exactly the files written (report.json's outputs), each of which exists.
  std::string csv;
  for (const auto& f : rep["outputs"]) {
    const std::string name = f.get<std::string>();
    EXPECT_TRUE(fs::exists(out / name)) << name;
    if (name != "report.json") csv += (csv.empty() ? "" : ",") + name.substr(0, name.size() - 4);
  }
  EXPECT_NE(r.out.find("wrote " + out.string() + "/{" + csv + "}.csv and report.json\n"), std::string::npos) << r.out;
  EXPECT_NE(csv.find("assessments"), std::string::npos);
  // Printed summary.
  EXPECT_NE(r.out.find("AUC"), std::string::npos) << r.out;
  // The ROC's TPR is named for what it is: at an in-sample FPR, not the threshold's detection rate.
  EXPECT_NE(r.out.find("ROC TPR at in-sample FPR <= 0.01: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("] (0.95 Wilson), median error "), std::string::npos) << "localisation interval named: " << r.out;
  // The detection rate with its count and its interval's method named (the
  // POD line's interval beside it is Clopper-Pearson: a reader must tell them apart).
  EXPECT_TRUE(std::regex_search(r.out, std::regex(R"(detected above the threshold \S+: \d+/\d+ = \S+ \[\S+, \S+\] \(0\.95 Wilson\))")))
      << r.out;
  EXPECT_NE(r.out.find("threshold"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("POD"), std::string::npos) << r.out;
  // Same inputs, same bytes (the bootstrap is seeded from the study seed).
  const fs::path out2 = root_ / "a1b";
  ASSERT_EQ(analyze(study_.string() + " --out " + out2.string() + " --no-figures").code, 0);
  EXPECT_EQ(slurp(out / "auc.csv"), slurp(out2 / "auc.csv"));
}

TEST_F(Analyze, AucEqualsMannWhitneyRecomputedFromSamples) {
  const fs::path out = root_ / "a2";
  ASSERT_EQ(analyze(study_.string() + " --out " + out.string() + " --no-figures --bootstrap 0").code, 0);
  const auto t = driveby::app::CsvTable::read(study_ / "samples.csv");
  std::map<int, std::vector<double>> di;  // scenario -> di_max per sample (frame 0 rows)
  for (std::size_t i = 0; i < t.rows(); ++i)
    if (t.column("frame")[i] == 0.0) di[static_cast<int>(t.column("scenario")[i])].push_back(t.column("di_max")[i]);
  ASSERT_EQ(di.size(), 3u);
  const auto auc = read_rows(out / "auc.csv");
  ASSERT_EQ(auc.size(), 2u);
  for (const auto& row : auc) {
    const int s = std::stoi(row.at("scenario"));
    EXPECT_DOUBLE_EQ(std::stod(row.at("auc")), driveby::stats::auc_mann_whitney(di.at(s), di.at(0))) << s;
    EXPECT_EQ(row.at("bootstrap_lower"), "");  // --bootstrap 0: no bootstrap interval
  }
}

TEST_F(Analyze, OtherSummaryRules) {
  for (const std::string rule : {"mean", "at:22.5"}) {
    const fs::path out = root_ / ("a3_" + std::string(rule == "mean" ? "mean" : "at"));
    const CommandResult r =
        analyze(study_.string() + " --out " + out.string() + " --no-figures --summary " + rule + " --far 0.1");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto rep = nlohmann::json::parse(slurp(out / "report.json"));
    EXPECT_EQ(rep["inputs"]["summary"], rule);
    for (const auto& row : read_rows(out / "auc.csv")) {
      const double a = std::stod(row.at("auc"));
      EXPECT_TRUE(a >= 0.0 && a <= 1.0);
    }
  }
}

TEST_F(Analyze, MakesFigures) {
  if (std::system("/usr/bin/python3 -c 'import matplotlib, numpy' > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 has no matplotlib (apt-get install python3-matplotlib)";
  const fs::path out = root_ / "a4";
  const CommandResult r = analyze(study_.string() + " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  for (const char* f : {"di_distributions_144kmh_low.png", "roc_144kmh_low.png", "pod_144kmh_low.png",
                        "di_span_144kmh_low.png"}) {
    const fs::path p = out / "figures" / f;
    ASSERT_TRUE(fs::exists(p)) << p;
    EXPECT_EQ(slurp(p).substr(1, 3), "PNG") << p;
    EXPECT_NE(r.out.find(p.string()), std::string::npos) << "the summary lists the figure: " << r.out;
  }
  const auto rep = nlohmann::json::parse(slurp(out / "report.json"));
  EXPECT_EQ(rep["figures"]["status"], "ok");
  EXPECT_EQ(rep["figures"]["files"].size(), 4u);
}

TEST_F(Analyze, MissingPythonFailsClearlyAfterWritingTheCsvs) {
  const fs::path out = root_ / "a5";
  const CommandResult r = analyze(study_.string() + " --out " + out.string(), "DRIVEBY_PYTHON=/nonexistent/python3");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("matplotlib"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(out / "auc.csv"));
  EXPECT_TRUE(fs::exists(out / "report.json"));
  EXPECT_EQ(nlohmann::json::parse(slurp(out / "report.json"))["figures"]["status"], "failed");
}

TEST_F(Analyze, RefusesBadInput) {
  const fs::path empty = root_ / "empty";
  fs::create_directories(empty);
  expect_refused(empty.string(), "not a study's output directory: no study.json");
  expect_refused((root_ / "absent").string(), "not a directory");
  {
    const fs::path d = copy_study("no_samples");
    fs::remove(d / "samples.csv");
    expect_refused(d.string() + " --no-figures", "no samples.csv");
  }
  {
    const fs::path d = copy_study("bad_json");
    std::ofstream(d / "study.json") << "{ not json";
    expect_refused(d.string() + " --no-figures", "malformed study.json");
  }
  {
    const fs::path d = copy_study("foreign_json");
    std::ofstream(d / "study.json") << "{\"hello\": 1}";
    expect_refused(d.string() + " --no-figures", "not a driveby study.json");
  }
  {
    const fs::path d = copy_study("bad_samples");
    std::ofstream(d / "samples.csv") << "a,b,c\n1,2,3\n";
    expect_refused(d.string() + " --no-figures", "no column 'scenario'");
  }
  {
    // Drop every healthy sample (scenario 0): no null distribution.
    const fs::path d = copy_study("no_healthy");
    std::ifstream in(study_ / "samples.csv");
    std::ofstream o(d / "samples.csv");
    std::string line;
    bool header = true;
    while (std::getline(in, line)) {
      if (header || line.rfind("0,", 0) != 0) o << line << "\n";
      header = false;
    }
    o.close();
    expect_refused(d.string() + " --no-figures", "no healthy samples");
  }
  const std::string s = study_.string() + " --no-figures --out " + (root_ / "bad_out").string();
  expect_refused(s + " --summary median", "unknown summary rule");
  expect_refused(s + " --summary at:x", "at:POS needs a position");
  expect_refused(s + " --summary at:100", "outside the frames");
  expect_refused(s + " --far 0", "--far 0: the false-alarm rate must lie in (0, 1)");
  expect_refused(s + " --far 1", "must lie in (0, 1)");
  expect_refused(s + " --far 1.5", "must lie in (0, 1)");
  expect_refused(s + " --confidence 1", "--confidence 1: must lie in (0, 1)");
  expect_refused(s + " --pod-link loglog", "--pod-link loglog: unknown link; allowed: logit, probit, cloglog");
}

namespace {

std::vector<std::string> lines_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::vector<std::string> v;
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}
void write_lines(const fs::path& p, const std::vector<std::string>& v) {
  std::ofstream o(p, std::ios::binary | std::ios::trunc);
  for (const auto& l : v) o << l << "\n";
}
/// Replaces cell `col` (0-based) of data line `row` (1-based: 1 = first row after the header).
void set_cell(const fs::path& p, std::size_t row, std::size_t col, const std::string& value) {
  auto v = lines_of(p);
  std::vector<std::string> cells;
  std::stringstream ss(v.at(row));
  for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
  if (!v.at(row).empty() && v.at(row).back() == ',') cells.push_back("");
  cells.at(col) = value;
  std::string l;
  for (std::size_t i = 0; i < cells.size(); ++i) l += (i ? "," : "") + cells[i];
  v.at(row) = l;
  write_lines(p, v);
}

}  // namespace

// Each bad input: how the study directory is damaged (or the options), the
// exit code and the phrases the one message must hold (what and where).
TEST_F(Analyze, RefusesBadSamplesAndOptionsTable) {
  struct Case {
    const char* name;
    std::function<void(const fs::path&)> damage;  // applied to a fresh copy of the study
    std::string options;
    int code;
    std::vector<std::string> phrases;
  };
  const std::size_t frames = 22;  // the tiny study's frames (study.json)
  const std::vector<Case> cases{
      {"duplicated_samples",
       [](const fs::path& d) {  // (cat S; tail -n +2 S) > S
         auto v = lines_of(d / "samples.csv");
         const std::vector<std::string> rows(v.begin() + 1, v.end());
         v.insert(v.end(), rows.begin(), rows.end());
         write_lines(d / "samples.csv", v);
       },
       "", 2, {"samples.csv:", "duplicate", "sample 0 of scenario 0"}},
      {"duplicated_adjacent_sample",
       [&](const fs::path& d) {
         auto v = lines_of(d / "samples.csv");
         v.insert(v.begin() + 1 + frames, v.begin() + 1, v.begin() + 1 + frames);
         write_lines(d / "samples.csv", v);
       },
       "", 2, {"samples.csv:" + std::to_string(frames + 2), "duplicate", "sample 0 of scenario 0"}},
      {"out_of_order",
       [&](const fs::path& d) {  // sample 1 of scenario 0 before sample 0
         auto v = lines_of(d / "samples.csv");
         std::rotate(v.begin() + 1, v.begin() + 1 + frames, v.begin() + 1 + 2 * frames);
         write_lines(d / "samples.csv", v);
       },
       "", 2, {"out of order", "sample 0 of scenario 0 comes after sample 1 of scenario 0"}},
      {"more_samples_than_declared",
       [](const fs::path& d) {
         auto j = nlohmann::json::parse(slurp(d / "study.json"));
         j["samples_per_scenario"] = 6;
         std::ofstream(d / "study.json") << j.dump(2);
       },
       "", 2, {"sample 6 of scenario 0", "more samples than study.json declares (6 per scenario"}},
      {"negative_di", [](const fs::path& d) { set_cell(d / "samples.csv", 3, 17, "-0.5"); }, "", 2,
       {"samples.csv:4", "column 'di'", ">= 0"}},
      {"nan_di", [](const fs::path& d) { set_cell(d / "samples.csv", 3, 17, "nan"); }, "", 2,
       {"samples.csv:4", "column 'di'", "finite"}},
      {"tolerance_nan", nullptr, "--tolerance nan", 2, {"--tolerance nan", ">= 0"}},
      {"tolerance_inf", nullptr, "--tolerance inf", 2, {"--tolerance inf", ">= 0"}},
      {"far_nan", nullptr, "--far nan", 2, {"--far nan: the false-alarm rate must lie in (0, 1)"}},
      {"confidence_nan", nullptr, "--confidence nan", 2, {"--confidence nan: must lie in (0, 1)"}},
      {"bootstrap_too_many", nullptr, "--bootstrap 100001", 2, {"--bootstrap 100001", "[0, 100000]"}},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path d = c.damage ? copy_study(std::string("bad_") + c.name) : study_;
    if (c.damage) c.damage(d);
    const fs::path out = root_ / (std::string("out_") + c.name);
    const CommandResult r = analyze(d.string() + " --no-figures --out " + out.string() + " " + c.options);
    EXPECT_EQ(r.code, c.code) << r.out << r.err;
    EXPECT_NE(r.err.find("driveby analyze: error: "), std::string::npos) << r.err;
    for (const auto& p : c.phrases) EXPECT_NE(r.err.find(p), std::string::npos) << "expected '" << p << "' in: " << r.err;
    EXPECT_FALSE(fs::exists(out / "report.json"));
  }
}

TEST_F(Analyze, AcceptsAByteOrderMark) {
  const fs::path d = copy_study("bom");
  for (const char* f : {"samples.csv", "scenarios.csv"}) {
    const std::string text = slurp(d / f);
    std::ofstream(d / f, std::ios::binary | std::ios::trunc) << "\xEF\xBB\xBF" << text;
  }
  const fs::path out = root_ / "bom_out", ref = root_ / "bom_ref";
  ASSERT_EQ(analyze(study_.string() + " --no-figures --bootstrap 0 --out " + ref.string()).code, 0);
  const CommandResult r = analyze(d.string() + " --no-figures --bootstrap 0 --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(slurp(out / "auc.csv"), slurp(ref / "auc.csv"));
}

// Without --out each analysis goes to DIR/analysis/<summary>-<score>/, named
// in the closing line: a second analysis with another summary rule leaves
// the first one's files as they were, and the study's own files alone.
TEST_F(Analyze, EachAnalysisHasItsOwnDefaultFolder) {
  const fs::path d = copy_study("default_out");
  const CommandResult first = analyze(d.string() + " --no-figures --bootstrap 0");
  ASSERT_EQ(first.code, 0) << first.err;
  const fs::path max_di = d / "analysis" / "max-di";
  EXPECT_NE(first.out.find("wrote " + max_di.string() + "/{roc,auc,"), std::string::npos) << first.out;
  const std::string report = slurp(max_di / "report.json"), auc = slurp(max_di / "auc.csv");
  const CommandResult second = analyze(d.string() + " --no-figures --bootstrap 0 --summary mean --far 0.1");
  ASSERT_EQ(second.code, 0) << second.err;
  const fs::path mean_di = d / "analysis" / "mean-di";
  EXPECT_NE(second.out.find("wrote " + mean_di.string() + "/{roc,auc,"), std::string::npos) << second.out;
  EXPECT_EQ(slurp(max_di / "report.json"), report) << "the first analysis must stay intact";
  EXPECT_EQ(slurp(max_di / "auc.csv"), auc);
  EXPECT_EQ(nlohmann::json::parse(report)["inputs"]["summary"], "max");
  const auto mean_report = nlohmann::json::parse(slurp(mean_di / "report.json"));
  EXPECT_EQ(mean_report["inputs"]["summary"], "mean");
  EXPECT_EQ(mean_report["inputs"]["far"], 0.1);
  // at:POS is named by its number: at:22.50 and at:22.5 are one folder.
  const CommandResult at = analyze(d.string() + " --no-figures --bootstrap 0 --summary at:22.50");
  ASSERT_EQ(at.code, 0) << at.err;
  EXPECT_TRUE(fs::exists(d / "analysis" / "at22.5-di" / "report.json")) << at.out;
  // The study's folder gains analysis/ and nothing else.
  std::vector<std::string> top, expected;
  for (const auto& e : fs::directory_iterator(d)) top.push_back(e.path().filename().string());
  for (const auto& e : fs::directory_iterator(study_)) expected.push_back(e.path().filename().string());
  expected.push_back("analysis");
  std::sort(top.begin(), top.end());
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(top, expected);
  EXPECT_EQ(slurp(d / "samples.csv"), slurp(study_ / "samples.csv"));
}

// A failed run leaves the previous complete set (or nothing), never a mix.
TEST_F(Analyze, WritesAllOutputsOrNone) {
  const fs::path out = root_ / "atomic";
  ASSERT_EQ(analyze(study_.string() + " --no-figures --out " + out.string()).code, 0);
  const std::string auc = slurp(out / "auc.csv"), report = slurp(out / "report.json");
  // Something that is not a file sits where pod.csv must go (chmod does not stop root).
  fs::remove(out / "pod.csv");
  fs::create_directories(out / "pod.csv" / "x");
  const CommandResult r = analyze(study_.string() + " --no-figures --far 0.1 --out " + out.string());
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("pod.csv"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(out / "auc.csv"), auc);  // the previous set, untouched
  EXPECT_EQ(slurp(out / "report.json"), report);
  for (const auto& e : fs::directory_iterator(out))
    EXPECT_EQ(e.path().filename().string().find(".driveby-"), std::string::npos) << "temporary left: " << e.path();

  const fs::path fresh = root_ / "atomic_fresh";
  fs::create_directories(fresh / "span.csv" / "x");
  const CommandResult f = analyze(study_.string() + " --no-figures --out " + fresh.string());
  EXPECT_EQ(f.code, 2) << f.out << f.err;
  EXPECT_NE(f.err.find("span.csv"), std::string::npos) << f.err;
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(fresh)) left.push_back(e.path().filename().string());
  EXPECT_EQ(left, std::vector<std::string>{"span.csv"}) << "nothing but what was there";
}
