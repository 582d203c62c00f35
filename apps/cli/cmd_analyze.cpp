// `driveby analyze DIR [--far 0.01] [--summary max|at:POS|mean|zmax] [--score di|mahalanobis|pca|regressed|joint] [--tolerance M]
// [--confidence 0.95] [--bootstrap B] [--pod 0.9] [--pod-link logit|probit|cloglog] [--out DIR2] [--no-figures]`: detection
// statistics of a finished (or interrupted) study (docs/analysis.md). The
// command line only: the analysis itself is apps/analyze/study_analysis.cpp
// (analyze_study, the tables and report.json in memory); this file writes
// them all or nothing under the output folder's lock, then, through
// /usr/bin/python3 with matplotlib, PNG figures in figures/.
#include "apps/analyze/study_analysis.hpp"
#include "apps/cli/commands.hpp"
#include "apps/cli/plot_script.hpp"  // generated from python/driveby/plot.py
#include "apps/common/csv_table.hpp"
#include "apps/common/directory_lock.hpp"
#include "apps/common/input_error.hpp"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace driveby::app {

namespace fs = std::filesystem;

namespace {

/// The command line's view of an AnalyzeRequest.
struct Args {
  AnalyzeRequest request;
  double tolerance = 0.0;
  const CLI::Option* tolerance_option = nullptr;  ///< given or not: no value stands for "default"
};

// ---------------------------------------------------------------- figures
std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

struct FigureResult {
  bool ok = false;
  std::string error;
  std::vector<std::string> files;
};

FigureResult make_figures(const fs::path& out) {
  FigureResult fr;
  const char* env = std::getenv("DRIVEBY_PYTHON");
  const std::string python = env && *env ? env : "/usr/bin/python3";
  if (::access(python.c_str(), X_OK) != 0) {
    fr.error = python + " not found: the figures need Debian's python3 with python3-matplotlib "
                        "(apt-get install python3-matplotlib), or pass --no-figures";
    return fr;
  }
  char tmpl[] = "/tmp/driveby_plot_XXXXXX";
  const int fd = ::mkstemp(tmpl);
  if (fd < 0) {
    fr.error = "cannot create a temporary file for the plotting script";
    return fr;
  }
  const std::string script(kPlotScript);
  const bool wrote = ::write(fd, script.data(), script.size()) == static_cast<ssize_t>(script.size());
  ::close(fd);
  if (!wrote) {
    ::unlink(tmpl);
    fr.error = "cannot write the plotting script to /tmp";
    return fr;
  }
  const std::string cmd = shell_quote(python) + " " + shell_quote(tmpl) + " " + shell_quote(out.string());
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) {
    ::unlink(tmpl);
    fr.error = "cannot start " + python;
    return fr;
  }
  char line[4096];
  std::string other;
  while (std::fgets(line, sizeof line, p)) {
    std::string l(line);
    while (!l.empty() && (l.back() == '\n' || l.back() == '\r')) l.pop_back();
    if (l.rfind("figure: ", 0) == 0) fr.files.push_back(l.substr(8));
    else if (!l.empty()) other += l + "\n";
  }
  const int status = ::pclose(p);
  ::unlink(tmpl);
  const int rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (rc == 0) {
    fr.ok = true;
  } else if (rc == 3) {
    fr.error = python + " has no matplotlib/numpy: install Debian's python3-matplotlib (apt-get install "
                        "python3-matplotlib), or pass --no-figures";
  } else {
    fr.error = "the plotting script failed (" + python + ", exit code " + std::to_string(rc) + ")" +
               (other.empty() ? "" : ": " + other);
  }
  return fr;
}

// ---------------------------------------------------------------- the analysis
int run_analyze(const Args& args) {
  AnalyzeRequest a = args.request;
  if (args.tolerance_option && args.tolerance_option->count() > 0) a.tolerance = args.tolerance;
  AnalyzeOutcome outcome = analyze_study(a);
  const fs::path& out = outcome.out;
  const auto lock = write_analysis(outcome);  // held until the figures and report.json are in

  FigureResult fr;
  if (!a.no_figures) {
    fr = make_figures(out);
    nlohmann::json& report = outcome.report;
    report["figures"] = {{"status", fr.ok ? "ok" : "failed"}, {"files", fr.files}};
    if (!fr.ok) report["figures"]["error"] = fr.error;
    write_text_atomically(out / "report.json", report.dump(2) + "\n");
  }

  std::cout << outcome.summary;
  if (!a.no_figures) {
    for (const auto& f : fr.files) std::cout << "figure: " << f << "\n";
    if (!fr.ok) {
      std::cerr << "driveby analyze: error: figures not made: " << fr.error << " (the CSV files and report.json are written)\n";
      return 1;
    }
  }
  return 0;
}

}  // namespace

void register_analyze_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "analyze", "Detection statistics of a study: thresholds, ROC/AUC, POD (a90, a90/95), localisation, figures");
  auto args = std::make_shared<Args>();
  AnalyzeRequest* a = &args->request;
  cmd->add_option("dir", a->dir, "Output directory of `driveby study` (study.json, scenarios.csv, samples.csv)")
      ->required();
  cmd->add_option("--far", a->far, "False-alarm rate of the detection threshold, in (0, 1) (default 0.01)");
  cmd->add_option("--summary", a->summary,
                  "Per-crossing DI statistic: max (over frames, default), mean (over the span), at:POS (DI at POS m), "
                  "zmax (largest DI standardised per frame by the healthy samples, leave-one-out)");
  cmd->add_option("--score", a->score,
                  "Which per-frame score is summarised: di (Eq. 9, default) or a score column of a study with [scores] "
                  "(mahalanobis, pca, regressed, joint; joint is one number per assessment, the same in every frame); "
                  "frontier.csv lists every score either way");
  args->tolerance_option = cmd->add_option(
      "--tolerance", args->tolerance,
      "Localisation tolerance, m: |peak - true position| <= M counts as located (default: frame spacing)");
  cmd->add_option("--confidence", a->confidence, "Confidence level of every interval and bound, in (0, 1) (default 0.95)");
  cmd->add_option("--bootstrap", a->bootstrap, "Bootstrap replicates of the AUC interval, 0 to 100000 (default 2000, 0 = none)");
  cmd->add_option("--pod", a->pod,
                  "Detection rate whose lower confidence bound sets crossings_needed in frontier.csv, in (0, 1) "
                  "(default 0.9)");
  cmd->add_option("--pod-link", a->pod_link,
                  "Link of the hit/miss POD model on log severity: logit (default), probit or cloglog");
  cmd->add_option("--out", a->out,
                  "Write the results here instead of DIR/analysis/<summary>-<score>/ (e.g. DIR/analysis/max-di)");
  cmd->add_flag("--no-figures", a->no_figures, "Skip the PNG figures (no Python needed)");
  cmd->callback([args] { run_guarded("analyze", [&] { return run_analyze(*args); }); });
}

}  // namespace driveby::app
