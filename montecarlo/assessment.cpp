#include "montecarlo/assessment.hpp"

#include "kernels/signal/feature_pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace driveby::montecarlo::detail {

namespace {

using Clock = std::chrono::steady_clock;

/// The mean of crossings' MFCC (or mel energies) of one variant (summed in
/// crossing order, so the result does not depend on scheduling), turned into
/// MFCC for an energy average. A mean of one crossing is that crossing's own.
class Mean {
 public:
  void add(const Crossing& c, std::size_t v) {
    if (count_ == 0) {
      sum_ = c.mfcc_or_energies[v];
      window_ = c.window[v];
    } else {
      sum_ += c.mfcc_or_energies[v];
    }
    ++count_;
  }
  std::size_t count() const { return count_; }
  /// Coefficients of the mean so far.
  /// (The cepstral transform depends on the bank's size only, so the first
  /// crossing's window picks the extractor even when speeds differ.)
  void coefficients(const Study& st, const signal::FeaturePipeline& p, Eigen::MatrixXd& out) const {
    if (count_ == 1 && st.assessment.average == AverageKind::mfcc) {
      out = sum_;
      return;
    }
    mean_ = sum_ / static_cast<double>(count_);
    if (st.assessment.average == AverageKind::energy) {
      signal::FeatureWorkspace ws;
      p.cepstrum(window_, mean_, ws, out);
    } else {
      out = mean_;
    }
  }

 private:
  Eigen::MatrixXd sum_;
  mutable Eigen::MatrixXd mean_;
  std::size_t count_ = 0, window_ = 0;
};

/// Covariates of one crossing: speed (km/h) and measured payload.
Eigen::Vector2d covariates(const Crossing& c) { return {c.draw.speed_kmh, c.draw.measured_payload}; }

/// Mean covariates of an assessment's crossings, summed in crossing order.
Eigen::Vector2d covariates(std::span<const Crossing* const> cs) {
  Eigen::Vector2d z = Eigen::Vector2d::Zero();
  for (const Crossing* c : cs) z += covariates(*c);
  return z / static_cast<double>(cs.size());
}

/// An F x K coefficient matrix as one frame-major vector (index j K + k).
void flatten(const Eigen::MatrixXd& m, Eigen::Ref<Eigen::VectorXd, 0, Eigen::InnerStride<>> out) {
  for (Eigen::Index j = 0; j < m.rows(); ++j)
    for (Eigen::Index k = 0; k < m.cols(); ++k) out[j * m.cols() + k] = m(j, k);
}

/// Every score of one assessment (coefficients F x K of the crossings `cs`
/// it averages); false with `why` when a model is missing or a score not finite.
bool score_assessment(const Study& st, const Trained& t, const Eigen::MatrixXd& test,
                      std::span<const Crossing* const> cs, std::vector<std::vector<double>>& out, std::string& why) {
  if (!t.ok) {
    why = t.message;
    return false;
  }
  const Eigen::Vector2d z = covariates(cs);
  out.assign(st.scores.kinds.size(), std::vector<double>(static_cast<std::size_t>(test.rows())));
  for (std::size_t k = 0; k < out.size(); ++k) {
    if (!per_frame(st.scores.kinds[k])) {
      Eigen::VectorXd x(test.size());
      flatten(test, x);
      Eigen::MatrixXd zs(static_cast<Eigen::Index>(cs.size()), 2);
      for (std::size_t i = 0; i < cs.size(); ++i) zs.row(static_cast<Eigen::Index>(i)) = covariates(*cs[i]).transpose();
      const double s = t.joint->score(x, zs);
      if (!std::isfinite(s)) {
        why = std::string("score ") + to_string(st.scores.kinds[k]) + " is not finite";
        out.clear();
        return false;
      }
      std::fill(out[k].begin(), out[k].end(), s);
      continue;
    }
    for (Eigen::Index j = 0; j < test.rows(); ++j) {
      const double s = t.models[k].at(static_cast<std::size_t>(j))->score(test.row(j).transpose(), z);
      if (!std::isfinite(s)) {
        why = std::string("score ") + to_string(st.scores.kinds[k]) + " is not finite at frame " + std::to_string(j);
        out.clear();
        return false;
      }
      out[k][static_cast<std::size_t>(j)] = s;
    }
  }
  return true;
}

}  // namespace

Reference make_reference(const Study& st, const Context& ctx, std::span<const Crossing> refs) {
  Reference r;
  for (std::size_t j = 0; j < refs.size(); ++j)
    if (!refs[j].ok) {
      r.ok = false;
      r.message = (refs.size() > 1 ? "reference crossing " + std::to_string(j) + ": " : "reference crossing: ") +
                  refs[j].message;
      return r;
    }
  const std::size_t V = ctx.variants().size();
  r.coefficients.resize(V);
  try {
    for (std::size_t v = 0; v < V; ++v) {
      Mean m;
      for (const Crossing& c : refs) m.add(c, v);
      m.coefficients(st, ctx.pipeline(v), r.coefficients[v]);
    }
  } catch (const std::exception& e) {
    r.ok = false;
    r.message = std::string("reference: ") + e.what();
  }
  return r;
}

Trained train(const Study& st, const Context& ctx, const ScoreLearner& learner, std::span<const Crossing* const> set,
              std::size_t v, std::uint64_t n) {
  Trained t;
  if (st.scores.min_vectors() == 0) return t;  // no per-frame kind
  const std::uint64_t groups = set.size() / n;
  std::vector<Eigen::MatrixXd> vectors;
  std::vector<Eigen::Vector2d> z;
  std::string failed;
  try {
    for (std::uint64_t i = 0; i < groups; ++i) {
      const std::span<const Crossing* const> g = set.subspan(i * n, n);
      const auto bad = std::find_if(g.begin(), g.end(), [](const Crossing* c) { return !c->ok; });
      if (bad != g.end()) {
        if (failed.empty()) failed = (*bad)->message;
        continue;
      }
      Mean m;
      for (const Crossing* c : g) m.add(*c, v);
      vectors.emplace_back();
      m.coefficients(st, ctx.pipeline(v), vectors.back());
      z.push_back(covariates(g));
    }
  } catch (const std::exception& e) {
    t.ok = false;
    t.message = std::string("training: ") + e.what();
    return t;
  }
  if (vectors.size() < st.scores.min_vectors()) {
    t.ok = false;
    t.message = "training: " + std::to_string(vectors.size()) + " of " + std::to_string(groups) +
                " training vectors at n = " + std::to_string(n) + ", the scores need " +
                std::to_string(st.scores.min_vectors()) + (failed.empty() ? "" : " (a training crossing: " + failed + ")");
    return t;
  }
  const Eigen::Index F = vectors.front().rows(), K = vectors.front().cols();
  const Eigen::Index m = static_cast<Eigen::Index>(vectors.size());
  Eigen::MatrixXd zs(m, 2), x(m, K);
  for (Eigen::Index i = 0; i < m; ++i) zs.row(i) = z[static_cast<std::size_t>(i)].transpose();
  t.models.resize(st.scores.kinds.size());
  for (std::size_t k = 0; k < st.scores.kinds.size(); ++k) {
    if (!per_frame(st.scores.kinds[k])) continue;
    for (Eigen::Index j = 0; j < F; ++j) {
      for (Eigen::Index i = 0; i < m; ++i) x.row(i) = vectors[static_cast<std::size_t>(i)].row(j);
      try {
        t.models[k].push_back(learner(st.scores.kinds[k], x, zs, st.scores));
      } catch (const std::exception& e) {
        t.ok = false;
        t.message = std::string("training ") + to_string(st.scores.kinds[k]) + ", frame " + std::to_string(j) + ": " +
                    e.what();
        t.models.clear();
        return t;
      }
    }
  }
  return t;
}

Trained train_joint(const Study& st, const JointLearner& learner, std::span<const Crossing* const> set,
                    std::size_t v) {
  Trained t;
  std::vector<const Crossing*> ok;
  std::string failed;
  for (const Crossing* c : set) {
    if (c->ok) ok.push_back(c);
    else if (failed.empty()) failed = c->message;
  }
  if (ok.size() < st.scores.min_joint_crossings()) {
    t.ok = false;
    t.message = "training joint: " + std::to_string(ok.size()) + " of " + std::to_string(set.size()) +
                " kept training crossings succeeded, joint_order " + std::to_string(st.scores.joint_order) +
                " needs " + std::to_string(st.scores.min_joint_crossings()) +
                (failed.empty() ? "" : " (a training crossing: " + failed + ")");
    return t;
  }
  const Eigen::MatrixXd& f0 = ok.front()->mfcc_or_energies[v];
  const Eigen::Index p = f0.rows() * f0.cols();
  Eigen::MatrixXd x(static_cast<Eigen::Index>(ok.size()), p), z(x.rows(), 2);
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    // a crossing's own row: its MFCC (joint needs average = "mfcc": Scores::IsValid)
    flatten(ok[static_cast<std::size_t>(i)]->mfcc_or_energies[v], x.row(i).transpose());
    z.row(i) = covariates(*ok[static_cast<std::size_t>(i)]).transpose();
  }
  try {
    t.joint = learner(x, z, st.scores);
  } catch (const std::exception& e) {
    t.ok = false;
    t.message = std::string("training joint: ") + e.what();
  }
  return t;
}

SampleResult assess(const Study& st, const Context& ctx, std::uint64_t index, const SampleDraw& d,
                    const Reference& ref, std::span<const Crossing> tests, const Trained* trained,
                    std::atomic<std::int64_t>* scoring_ns, bool keep_crossing_mfcc) {
  SampleResult r;
  r.index = index;
  r.draw = d;
  if (keep_crossing_mfcc) {  // each crossing's own coefficients: a mean of one (an energy mean's cepstrum)
    const std::size_t T = tests.size();
    r.crossing_mfcc.resize(ctx.variants().size() * T);
    r.crossing_windows.assign(r.crossing_mfcc.size(), 0);
    for (std::size_t v = 0; v < ctx.variants().size(); ++v)
      for (std::size_t k = 0; k < T; ++k) {
        if (!tests[k].ok) continue;
        Eigen::MatrixXd& out = r.crossing_mfcc[v * T + k];
        try {
          Mean m;
          m.add(tests[k], v);
          m.coefficients(st, ctx.pipeline(v), out);
          r.crossing_windows[v * T + k] = tests[k].window[v];
        } catch (const std::exception&) {
          out.resize(0, 0);
        }
      }
  }
  const std::vector<std::uint64_t>& ns = st.assessment.crossings;
  const std::size_t V = ctx.variants().size();
  const bool single = V == 1 && ns.size() == 1 && ns.front() == 1;
  const double grid_kmh = st.speeds_kmh[scenario(st, d.scenario).speed];
  for (std::size_t v = 0; v < V; ++v) {
    Mean m;
    std::string failed;  // the first failed test crossing fails every n that needs it
    std::vector<const Crossing*> used;  // the kept crossings averaged so far
    std::size_t k = 0;
    for (std::size_t ni = 0; ni < ns.size(); ++ni) {
      const std::uint64_t n = ns[ni];
      AssessmentResult a;
      a.variant = v;
      a.crossings = n;
      if (!ref.ok) failed = ref.message;
      for (; failed.empty() && k < n; ++k) {
        const Crossing& t = tests[k];
        // A gated-out crossing is dropped whether or not it succeeded: its
        // measured conditions are known without its record.
        if (!st.assessment.keeps(t.draw.speed_kmh, grid_kmh, t.draw.measured_payload)) continue;
        if (!t.ok) failed = (single ? "test crossing: " : "test crossing " + std::to_string(k) + ": ") + t.message;
        else {
          m.add(t, v);
          used.push_back(&t);
        }
      }
      if (!failed.empty() || used.empty()) {  // none kept so far: a larger n may keep some
        a.ok = false;
        a.message = !failed.empty() ? failed
                                    : "gates: none of the " + std::to_string(n) +
                                          " test crossings is within assessment.speed_window_kmh / payload_window";
      } else {
        try {
          Eigen::MatrixXd test;
          m.coefficients(st, ctx.pipeline(v), test);
          const Eigen::VectorXd di = signal::FeaturePipeline::damage_index(ref.coefficients[v], test);
          a.di.assign(di.data(), di.data() + di.size());
          a.position = used.front()->position[v];
          if (trained) {
            const auto t0 = Clock::now();
            std::string why;
            if (!score_assessment(st, trained[v * ns.size() + ni], test, used, a.scores, why)) {
              a.ok = false;
              a.message = why;
            }
            if (scoring_ns)
              scoring_ns->fetch_add(std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0).count());
          }
        } catch (const std::exception& e) {
          a.ok = false;
          a.message = std::string("damage index: ") + e.what();
        }
      }
      r.assessments.push_back(std::move(a));
    }
  }
  for (const auto& a : r.assessments)
    if (!a.ok) {
      r.ok = false;
      r.message = a.message;
      break;
    }
  if (single) {  // the paper's pairing: the one assessment is the sample's
    AssessmentResult& a = r.assessments.front();
    r.di = std::move(a.di);
    r.position = std::move(a.position);
    r.scores = std::move(a.scores);
    r.assessments.clear();
  }
  return r;
}

}  // namespace driveby::montecarlo::detail
