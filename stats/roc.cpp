#include "stats/roc.hpp"

#include "kernels/random/streams.hpp"
#include "stats/distribution.hpp"
#include "stats/special.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace driveby::stats {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Midranks (1-based, ties share the average rank), in the input order.
std::vector<double> midranks(std::span<const double> x) {
  std::vector<std::size_t> idx(x.size());
  std::iota(idx.begin(), idx.end(), std::size_t{0});
  std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return x[a] < x[b]; });
  std::vector<double> r(x.size());
  for (std::size_t i = 0; i < idx.size();) {
    std::size_t j = i;
    while (j + 1 < idx.size() && x[idx[j + 1]] == x[idx[i]]) ++j;
    const double mid = 0.5 * static_cast<double>(i + j) + 1.0;
    for (std::size_t k = i; k <= j; ++k) r[idx[k]] = mid;
    i = j + 1;
  }
  return r;
}

// Mann-Whitney AUC with negatives already sorted.
double auc_sorted_neg(std::span<const double> pos, std::span<const double> neg_sorted) {
  double s = 0.0;
  for (double v : pos) {
    const auto lo = std::lower_bound(neg_sorted.begin(), neg_sorted.end(), v);
    const auto hi = std::upper_bound(lo, neg_sorted.end(), v);
    s += static_cast<double>(lo - neg_sorted.begin()) + 0.5 * static_cast<double>(hi - lo);
  }
  return s / (static_cast<double>(pos.size()) * static_cast<double>(neg_sorted.size()));
}
}  // namespace

Roc roc_curve(std::span<const double> pos, std::span<const double> neg) {
  require_sample(pos, "ROC: damaged (positive) scores");
  require_sample(neg, "ROC: healthy (negative) scores");
  std::vector<std::pair<double, int>> all;
  all.reserve(pos.size() + neg.size());
  for (double v : pos) all.emplace_back(v, 1);
  for (double v : neg) all.emplace_back(v, 0);
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  Roc roc;
  roc.n_pos = pos.size();
  roc.n_neg = neg.size();
  roc.points.push_back({std::numeric_limits<double>::infinity(), 0.0, 0.0});
  std::size_t tp = 0, fp = 0;
  for (std::size_t i = 0; i < all.size();) {
    std::size_t j = i;
    for (; j < all.size() && all[j].first == all[i].first; ++j) (all[j].second ? tp : fp)++;
    roc.points.push_back({all[i].first, static_cast<double>(fp) / static_cast<double>(roc.n_neg),
                          static_cast<double>(tp) / static_cast<double>(roc.n_pos)});
    i = j;
  }
  return roc;
}

double roc_area(const Roc& roc) {
  double a = 0.0;
  for (std::size_t i = 1; i < roc.points.size(); ++i)
    a += (roc.points[i].fpr - roc.points[i - 1].fpr) * 0.5 * (roc.points[i].tpr + roc.points[i - 1].tpr);
  return a;
}

double auc_mann_whitney(std::span<const double> pos, std::span<const double> neg) {
  require_sample(pos, "AUC: damaged (positive) scores");
  const auto ns = sorted_copy(neg, "AUC: healthy (negative) scores");
  return auc_sorted_neg(pos, ns);
}

bool AucOptions::IsValid(Problem* problem) const {
  return (confidence > 0.0 && confidence < 1.0) || fail(problem, "confidence", "must lie in (0, 1)");
}

AucResult auc_with_ci(std::span<const double> pos, std::span<const double> neg, const AucOptions& o) {
  require_sample(pos, "AUC: damaged (positive) scores");
  require_sample(neg, "AUC: healthy (negative) scores");
  require_valid_phrase(o, "AUC");
  AucResult r;
  const std::size_t m = pos.size(), n = neg.size();
  const double md = static_cast<double>(m), nd = static_cast<double>(n);
  r.n_pos = m;
  r.n_neg = n;
  r.confidence = o.confidence;
  // Pooled and within-sample midranks give the DeLong placement values
  // V10_i = (R_i - R^X_i)/n, V01_j = 1 - (R_j - R^Y_j)/m.
  std::vector<double> pooled(pos.begin(), pos.end());
  pooled.insert(pooled.end(), neg.begin(), neg.end());
  const auto rp = midranks(pooled);
  const auto rx = midranks(pos);
  const auto ry = midranks(neg);
  double sum_rx = 0.0;
  for (std::size_t i = 0; i < m; ++i) sum_rx += rp[i];
  r.auc = (sum_rx - md * (md + 1.0) / 2.0) / (md * nd);
  const double a = r.auc;
  const double z = normal_quantile(0.5 + o.confidence / 2.0);
  if (m >= 2 && n >= 2) {
    double s10 = 0.0, s01 = 0.0;
    for (std::size_t i = 0; i < m; ++i) {
      const double v = (rp[i] - rx[i]) / nd - a;
      s10 += v * v;
    }
    for (std::size_t j = 0; j < n; ++j) {
      const double v = 1.0 - (rp[m + j] - ry[j]) / md - a;
      s01 += v * v;
    }
    s10 /= md - 1.0;
    s01 /= nd - 1.0;
    r.delong_se = std::sqrt(s10 / md + s01 / nd);
  } else {
    r.delong_se = kNaN;
    r.warnings.push_back("DeLong variance needs at least 2 scores in each class");
  }
  r.interval = o.interval;
  if (o.interval == AucInterval::logit && (a <= 0.0 || a >= 1.0 || !(r.delong_se > 0.0))) {
    r.interval = AucInterval::clamp;
    r.warnings.push_back("AUC at 0 or 1 (complete separation) or zero variance: logit interval undefined, "
                         "clamped Wald interval reported (degenerate)");
  }
  if (r.interval == AucInterval::logit) {
    const double l = std::log(a / (1.0 - a));
    const double sl = r.delong_se / (a * (1.0 - a));
    r.delong_lower = 1.0 / (1.0 + std::exp(-(l - z * sl)));
    r.delong_upper = 1.0 / (1.0 + std::exp(-(l + z * sl)));
  } else {
    r.delong_lower = std::clamp(a - z * r.delong_se, 0.0, 1.0);
    r.delong_upper = std::clamp(a + z * r.delong_se, 0.0, 1.0);
  }
  {
    const double q1 = a / (2.0 - a), q2 = 2.0 * a * a / (1.0 + a);
    const double v = (a * (1.0 - a) + (md - 1.0) * (q1 - a * a) + (nd - 1.0) * (q2 - a * a)) / (md * nd);
    r.hanley_mcneil_se = std::sqrt(std::max(0.0, v));
  }
  r.bootstrap_replicates = o.bootstrap_replicates;
  r.bootstrap_se = r.bootstrap_lower = r.bootstrap_upper = kNaN;
  if (o.bootstrap_replicates > 0) {
    // Stratified bootstrap: damaged and healthy resampled separately, sizes kept.
    std::vector<double> reps(o.bootstrap_replicates), bp(m), bn(n);
    for (std::size_t b = 0; b < o.bootstrap_replicates; ++b) {
      const random::Stream s(random::StreamId{o.seed, random::Purpose::bootstrap, o.stream_scenario, b, 0});
      for (std::size_t i = 0; i < m; ++i)
        bp[i] = pos[std::min(m - 1, static_cast<std::size_t>(s.uniform_open(i) * md))];
      for (std::size_t j = 0; j < n; ++j)
        bn[j] = neg[std::min(n - 1, static_cast<std::size_t>(s.uniform_open(m + j) * nd))];
      std::sort(bn.begin(), bn.end());
      reps[b] = auc_sorted_neg(bp, bn);
    }
    const auto mo = moments(reps);
    r.bootstrap_se = mo.sd;
    std::sort(reps.begin(), reps.end());
    r.bootstrap_lower = quantile_sorted(reps, (1.0 - o.confidence) / 2.0);
    r.bootstrap_upper = quantile_sorted(reps, (1.0 + o.confidence) / 2.0);
  }
  return r;
}

OperatingPoint tpr_at_fpr(const Roc& roc, double f) {
  if (!(f >= 0.0 && f <= 1.0)) throw std::invalid_argument("tpr_at_fpr: target FPR must lie in [0, 1]");
  if (roc.points.empty()) throw std::invalid_argument("tpr_at_fpr: empty ROC");
  OperatingPoint op;
  op.target_fpr = f;
  const auto& p = roc.points;
  std::size_t best = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    // Among vertices of equal best TPR the one of lowest FPR: the same
    // detections for fewer false alarms.
    if (p[i].fpr <= f && (p[i].tpr > p[best].tpr || (p[i].tpr == p[best].tpr && p[i].fpr < p[best].fpr))) best = i;
  op.threshold = p[best].threshold;
  op.fpr = p[best].fpr;
  op.tpr = p[best].tpr;
  op.tpr_interpolated = op.tpr;
  for (std::size_t i = 1; i < p.size(); ++i) {
    if (p[i - 1].fpr < f && p[i].fpr > f) {
      const double w = (f - p[i - 1].fpr) / (p[i].fpr - p[i - 1].fpr);
      op.tpr_interpolated = p[i - 1].tpr + w * (p[i].tpr - p[i - 1].tpr);
    }
  }
  return op;
}

Proportion detection_rate(std::span<const double> scores, double threshold, double confidence) {
  require_sample(scores, "detection_rate: scores");
  std::size_t hits = 0;
  for (double v : scores) hits += v > threshold ? 1 : 0;
  return proportion_interval(hits, scores.size(), confidence);
}

}  // namespace driveby::stats
