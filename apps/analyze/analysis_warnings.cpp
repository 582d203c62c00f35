// analysis_warnings (every warning, in a fixed order) and the printed
// summary's collapsed form of them.
#include "apps/analyze/analysis_internal.hpp"

#include <algorithm>

namespace driveby::app {

using namespace report_detail;  // st, json and the helpers (analysis_internal.hpp)

std::vector<std::string> analysis_warnings(const AnalysisContext& c, const st::AnalysisResult& r) {
  std::vector<std::string> w = c.study.warnings;
  const auto& scen = c.study.scenarios;
  for (std::size_t s = 0; s < r.scenarios.size(); ++s)
    if (r.scenarios[s].records.empty())
      w.push_back(cell_text(c, r, s) + " (" + scen[r.cell_scenario(s)].damage + ") has no samples");
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    const auto& cr = r.conditions[k];
    if (!cr.threshold) {
      if (cr.has_damaged)
        w.push_back("no healthy samples at " + group_text(c, r, k) + ": no threshold, ROC or POD for its scenarios");
      continue;
    }
    for (const auto& x : cr.threshold->warnings) w.push_back(group_text(c, r, k) + ": threshold: " + x);
  }
  for (const auto& d : r.damaged)
    if (d.detection)
      for (const auto& x : d.detection->auc.warnings) w.push_back(cell_text(c, r, d.scenario) + ": AUC: " + x);
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    const auto& cr = r.conditions[k];
    if (!cr.pod) continue;
    // A fit without an estimate says why in its own warnings.
    if (cr.pod->fit.status == st::PodStatus::ok && cr.pod->fit.a_p_status != st::PodApStatus::ok)
      w.push_back(group_text(c, r, k) + ": POD: " + st::reported_status(cr.pod->fit));
    for (const auto& x : cr.pod->warnings) w.push_back(group_text(c, r, k) + ": POD: " + x);
  }
  for (const auto& x : c.extra_warnings) w.push_back(x);
  return w;
}

// One line per kind of warning: a warning that starts with a group's or a
// cell's text (the longest that fits) is filed under it, and warnings with
// the same rest share one line listing them; report.json keeps the full list.
std::string report_detail::collapsed_warnings(const AnalysisContext& c, const st::AnalysisResult& r,
                               const std::vector<std::string>& warnings) {
  std::vector<std::string> known;
  for (std::size_t k = 0; k < r.conditions.size(); ++k) known.push_back(group_text(c, r, k));
  for (std::size_t s = 0; s < r.scenarios.size(); ++s) known.push_back(cell_text(c, r, s));
  std::vector<std::pair<std::string, std::vector<std::string>>> kinds;  // message -> groups, first-seen order
  for (const auto& w : warnings) {
    std::string where, what = w;
    for (const auto& g : known)
      if (w.size() > g.size() + 2 && w.compare(0, g.size() + 2, g + ": ") == 0 && g.size() > where.size()) {
        where = g;
        what = w.substr(g.size() + 2);
      }
    auto it = std::find_if(kinds.begin(), kinds.end(), [&](const auto& k) { return k.first == what; });
    if (it == kinds.end()) it = kinds.insert(kinds.end(), {what, {}});
    if (!where.empty()) it->second.push_back(where);
  }
  std::string t;
  for (const auto& [what, where] : kinds) {
    if (where.size() == 1) t += "warning: " + where[0] + ": " + what + "\n";
    else if (where.empty()) t += "warning: " + what + "\n";
    else t += "warning: " + what + " [" + std::to_string(where.size()) + " groups: " + join(where) + "]\n";
  }
  if (kinds.size() < warnings.size())
    t += '(' + std::to_string(warnings.size()) + " warnings in all, each listed in report.json)\n";
  return t;
}

}  // namespace driveby::app
