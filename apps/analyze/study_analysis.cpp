// analyze_study (apps/analyze/study_analysis.hpp): the study's samples
// mapped to stats records, stats::analyze, and the tables, report.json and
// printed summary of `driveby analyze`, in memory; write_analysis puts them
// in their folder. The command line (apps/cli/cmd_analyze.cpp, which then
// draws the figures) and the Python module call the same two functions.
#include "apps/analyze/study_analysis.hpp"

#include "apps/analyze/analysis_report.hpp"
#include "apps/analyze/condition_tail.hpp"
#include "apps/analyze/study_results.hpp"
#include "apps/common/csv_table.hpp"
#include "apps/common/directory_lock.hpp"
#include "apps/common/input_error.hpp"
#include "stats/analysis.hpp"
#include "stats/zscore.hpp"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace driveby::app {

namespace fs = std::filesystem;
namespace st = driveby::stats;

namespace {

struct SummaryParsed {
  st::SummaryRule rule;
  bool zmax = false;  ///< standardised per frame by the healthy samples (stats/zscore)
  std::string text, axis;
};

SummaryParsed parse_summary(const std::string& s) {
  SummaryParsed p;
  p.text = s;
  if (s == "max") {
    p.rule.kind = st::SummaryKind::max;
    p.axis = "max over frames";
  } else if (s == "zmax") {
    p.zmax = true;  // the DI maximum still gives the `max` localisation beside it
    p.axis = "max z over frames";
  } else if (s == "mean") {
    p.rule.kind = st::SummaryKind::mean;
    p.axis = "mean over the span";
  } else if (s.rfind("at:", 0) == 0) {
    const std::string v = s.substr(3);
    double x = 0.0;
    const auto r = std::from_chars(v.data(), v.data() + v.size(), x);
    if (v.empty() || r.ec != std::errc() || r.ptr != v.data() + v.size() || !std::isfinite(x))
      throw InputError("--summary " + s + ": at:POS needs a position in metres from the left support, e.g. at:22.5");
    p.rule.kind = st::SummaryKind::at_position;
    p.rule.position = x;
    p.axis = "at x = " + format_number(x) + " m";
  } else {
    throw InputError("--summary " + s + ": unknown summary rule; allowed: max, mean, zmax, at:POS (POS in m, e.g. at:22.5)");
  }
  return p;
}

/// A statistics message without the name of the function that said it
/// (they read "function: what").
std::string stats_reason(const std::exception& e) {
  const std::string why = e.what();
  const std::size_t colon = why.find(": ");
  return colon == std::string::npos ? why : why.substr(colon + 2);
}

/// The study's assessments as stats records of one score (`values`:
/// samples x frames, the DI or a score column): one summary per assessment.
st::AnalysisInput records_of(const StudyResults& s, const std::vector<double>& values, const SummaryParsed& summary,
                             const AnalyzeRequest& a, const fs::path& dir, std::vector<std::string>* warnings) {
  st::AnalysisInput in;
  in.conditions = s.conditions.size();
  for (const auto& c : s.conditions) in.condition_names.push_back(c.text());
  for (std::size_t k = 0; k < s.scenarios.size(); ++k)
    in.scenarios.push_back({s.condition_of[k], s.scenarios[k].severity, s.scenarios[k].position});
  in.frames = s.frames;
  in.frame_position = s.position;
  in.frame_di = values;
  in.features = s.features;
  in.records.reserve(s.samples());
  std::size_t n_healthy = 0;
  for (std::size_t i = 0; i < s.samples(); ++i) {
    const std::span<const double> x(s.position.data() + i * s.frames, s.frames);
    const std::span<const double> di(values.data() + i * s.frames, s.frames);
    st::CrossingStatistic c;
    try {
      c = st::summarise_crossing(x, di, summary.rule);
    } catch (const std::invalid_argument& e) {
      if (summary.rule.kind == st::SummaryKind::at_position)
        throw InputError("--summary " + a.summary + ": position " + format_number(summary.rule.position) +
                         " m lies outside the frames [" + format_number(x.front()) + ", " + format_number(x.back()) +
                         "] m");
      throw InputError(dir.string() + ": sample " + std::to_string(s.sample_id[i]) + " of scenario " +
                       std::to_string(s.sample_scenario[i]) + ": " + stats_reason(e));
    }
    st::AssessmentRecord rec{s.sample_scenario[i], s.sample_id[i], c.value, c.peak_position};
    rec.feature = s.sample_feature[i];
    rec.crossings = s.sample_crossings[i];
    in.records.push_back(rec);
    n_healthy += s.scenarios[s.sample_scenario[i]].healthy() ? 1 : 0;
  }
  if (n_healthy == 0)
    throw InputError(dir.string() + ": the study has no healthy samples, so there is no null distribution to set a "
                                    "threshold or an ROC against: add a damage case without regions (e.g. "
                                    "[[grid.damage]] name = \"healthy\") to the study");

  if (summary.zmax) {
    st::ZmaxResult z;
    try {
      z = st::zmax_statistics(in);
    } catch (const std::invalid_argument& e) {
      throw InputError("--summary zmax: " + dir.string() + ": " + stats_reason(e) +
                       ": use --summary max, or a study with more healthy samples per condition");
    }
    for (std::size_t i = 0; i < in.records.size(); ++i) {
      auto& r = in.records[i];
      r.max_peak_position = r.peak_position;
      r.di = z.records[i].value;
      r.peak_position = z.records[i].peak_position;
    }
    if (z.skipped_frames > 0)
      warnings->push_back("--summary zmax: " + std::to_string(z.skipped_frames) +
                          " (sample, frame) pairs left out: the healthy DI does not vary there (sd 0)");
  }
  return in;
}

/// The statistics options of a request; InputError naming the flag.
st::AnalysisOptions analysis_options(const AnalyzeRequest& a) {
  st::AnalysisOptions opt;
  opt.far = a.far;
  opt.confidence = a.confidence;
  if (a.tolerance) opt.tolerance = *a.tolerance;
  opt.bootstrap_replicates = a.bootstrap;
  opt.frontier_pod = a.pod;
  if (!st::parse_pod_link(a.pod_link, &opt.pod_link))
    throw InputError("--pod-link " + a.pod_link + ": unknown link; allowed: logit, probit, cloglog");
  if (Problem p; !opt.IsValid(&p)) fail_flag(p);
  return opt;
}

/// The values (samples x frames) of the score asked for; InputError listing
/// the scores the study has.
const std::vector<double>& chosen_values(const StudyResults& s, const AnalyzeRequest& a, const fs::path& dir) {
  const std::vector<double>* chosen = s.values(a.score);
  if (!chosen) {
    std::string have = "di";
    for (const auto& n : s.score_names) have += ", " + n;
    throw InputError("--score " + a.score + ": " + dir.string() + " has no such score (it has: " + have +
                     (s.score_names.empty() ? "; the other scores need a [scores] table in the study" : "") + ")");
  }
  return *chosen;
}

/// [scores]: frontier.csv lists every score, each analysed like the chosen
/// one (`result`; the others without the AUC bootstrap, which frontier.csv
/// does not use, kept in `others`). Empty without [scores].
std::vector<std::pair<std::string, const st::AnalysisResult*>> score_analyses(
    const StudyResults& s, const SummaryParsed& summary, const AnalyzeRequest& a, const fs::path& dir,
    const st::AnalysisOptions& opt, const st::AnalysisResult& result, std::vector<st::AnalysisResult>* others) {
  std::vector<std::pair<std::string, const st::AnalysisResult*>> frontier_scores;
  if (s.score_names.empty()) return frontier_scores;
  std::vector<std::string> names{"di"};
  names.insert(names.end(), s.score_names.begin(), s.score_names.end());
  others->reserve(names.size());  // no reallocation: frontier_scores points into it
  for (const std::string& name : names) {
    if (name == a.score) {
      frontier_scores.emplace_back(name, &result);
      continue;
    }
    std::vector<std::string> ignored;  // the same frames and samples as the chosen score's
    st::AnalysisOptions o = opt;
    o.bootstrap_replicates = 0;
    others->push_back(st::analyze(records_of(s, *s.values(name), summary, a, dir, &ignored), o));
    frontier_scores.emplace_back(name, &others->back());
  }
  return frontier_scores;
}

/// Damage drawn per sample: POD, a-hat and localisation against the draws
/// (no groups when the study has no random damage case).
RandomDamageContext drawn_damage(const StudyResults& s, const st::AnalysisInput& in, const st::AnalysisResult& result,
                                 const st::AnalysisOptions& opt, const fs::path& dir) {
  RandomDamageContext drawn;
  if (!s.random_damage()) return drawn;
  drawn.severity = s.sample_damage_severity;
  drawn.position = s.sample_damage_position;
  try {
    drawn.groups = st::analyze_random_damage(in, result, drawn.severity, drawn.position, opt);
  } catch (const std::invalid_argument& e) {
    throw InputError(dir.string() + ": random damage: " + e.what());
  }
  return drawn;
}

}  // namespace

// ---------------------------------------------------------------- the analysis
AnalyzeOutcome analyze_study(const AnalyzeRequest& a) {
  st::AnalysisOptions opt = analysis_options(a);
  const SummaryParsed summary = parse_summary(a.summary);
  const fs::path dir = a.dir;
  const StudyResults s = read_study(dir);
  opt.seed = *s.record.seed;  // read_study checked it is there (montecarlo::analysable)
  const std::vector<double>& chosen = chosen_values(s, a, dir);
  std::vector<std::string> extra_warnings;
  const st::AnalysisInput in = records_of(s, chosen, summary, a, dir, &extra_warnings);

  const fs::path out = analysis_folder(a);
  const st::AnalysisResult result = st::analyze(in, opt);
  std::vector<st::AnalysisResult> others;
  const auto frontier_scores = score_analyses(s, summary, a, dir, opt, result, &others);
  const std::string axis = a.score == "di" ? summary.axis : a.score + ", " + summary.axis;
  const AnalysisContext ctx{s,          in,          opt,           dir.string(), summary.text, axis, a.no_figures,
                            extra_warnings, a.score, frontier_scores};
  auto files = analysis_tables(ctx, result);
  const RandomDamageContext drawn = drawn_damage(s, in, result, opt, dir);
  if (s.random_damage()) {  // its tables, header only when no record has a drawn damage
    const auto more = random_damage_tables(ctx, result, drawn);
    files.insert(files.end(), more.begin(), more.end());
  }
  const ConditionTail tail = condition_tail(s, in, result);
  files.emplace_back("condition_tail.csv", tail.csv);
  std::vector<std::string> outputs;
  for (const auto& f : files) outputs.push_back(f.first);
  outputs.push_back("report.json");
  const std::vector<std::string> warnings = analysis_warnings(ctx, result);
  nlohmann::json report = analysis_report(ctx, result, outputs, warnings);
  if (!drawn.groups.empty()) report["random_damage"] = random_damage_report(ctx, result, drawn);
  report["condition_tail"] = tail.report;
  files.emplace_back("report.json", report.dump(2) + "\n");  // last: a report.json marks a complete set
  std::string printed = analysis_summary(ctx, result, warnings);
  if (!drawn.groups.empty()) printed += random_damage_summary(ctx, result, drawn);
  printed += tail.printed;
  printed += written_line(out.string(), outputs);
  return {std::move(files), std::move(report), std::move(printed), out};
}

fs::path analysis_folder(const AnalyzeRequest& a) {
  if (!a.out.empty()) return a.out;
  const SummaryParsed summary = parse_summary(a.summary);
  // at:POS by its number as the tables print it: at:22.50 and at:22.5 are one analysis.
  const std::string rule = summary.rule.kind == st::SummaryKind::at_position
                               ? "at" + format_number(summary.rule.position)
                               : summary.text;
  return fs::path(a.dir) / "analysis" / (rule + "-" + a.score);
}

std::unique_ptr<DirectoryLock> write_analysis(const AnalyzeOutcome& o) {
  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec) throw InputError(o.out.string() + ": cannot create the output directory: " + ec.message());
  // Two analyses writing one folder at once would leave a mix of their files.
  auto lock = std::make_unique<DirectoryLock>(o.out, kAnalysisOutputBusy);
  write_files_atomically(o.out, o.files);
  return lock;
}

}  // namespace driveby::app
