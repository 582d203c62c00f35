// The joint score and the condition gates through the engine, against an
// independent Eigen computation on the features the engine exports: the
// training crossings' rows (captured from the learner's input), each test
// crossing's MFCC (EngineOptions::keep_crossing_mfcc, what samples.h5 /features
// holds) and the crossings' drawn conditions. The reference rebuilds the
// gate, the per-crossing covariates, the regression (least squares on raw
// monomials), Ledoit-Wolf on standardised residuals by its definition, the
// N / (N - rank) and the / n, and must give the engine's score.
#include "apps/study/novelty_scores.hpp"
#include "apps/config/study_config.hpp"
#include "montecarlo/engine.hpp"
#include "novelty_reference.hpp"

#include <Eigen/LU>
#include <Eigen/QR>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <unistd.h>

namespace mc = driveby::montecarlo;
namespace fs = std::filesystem;

namespace {

using driveby::test::lw_by_definition;

/// Raw monomials of (v, w) up to total degree 2, in any order (the fitted
/// values do not depend on the basis of the same space).
Eigen::VectorXd raw_design(double v, double w) {
  Eigen::VectorXd d(6);
  d << 1.0, v, w, v * v, v * w, w * w;
  return d;
}

}  // namespace

TEST(JointEngine, ScoresAgreeWithAnIndependentComputationOnExportedFeatures) {
  const fs::path dir = fs::temp_directory_path() / ("driveby_joint_engine_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path cfg = dir / "joint.toml";
  std::ofstream(cfg) << "[study]\nseed = 5\nsamples = 3\n"
                        "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"none\"]\n"
                        "[[grid.damage]]\nname = \"healthy\"\n"
                        "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 7.5, severity = 0.25 }]\n"
                        "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n[bridge]\nspan = 15\n"
                        "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
                        "payload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n"
                        "[features]\nframes = 3\nfilters = 12\nfmax = 15\nnoise = 0.05\ndct = \"ortho\"\n"
                        "[assessment]\ncrossings = [1, 3]\nspeed_window_kmh = 1.2\n"
                        "[scores]\ntraining_crossings = 80\nkinds = [\"di\", \"joint\"]\npayload_error_sd = 0.01\n"
                        "shrinkage = \"diagonal\"\njoint_order = 2\n";
  const mc::Study st = driveby::app::load_study_config(cfg).study;
  fs::remove_all(dir);

  Eigen::MatrixXd train_x, train_z;
  const mc::JointLearner real = driveby::app::joint_learner();
  mc::EngineOptions eo;
  eo.threads = 1;
  eo.keep_crossing_mfcc = true;
  eo.learner = driveby::app::novelty_learner();
  eo.joint_learner = [&](const Eigen::MatrixXd& x, const Eigen::MatrixXd& z, const mc::Scores& s) {
    train_x = x;
    train_z = z;
    return real(x, z, s);
  };
  std::vector<mc::SampleResult> results;
  const mc::EngineSummary sum =
      mc::run_study(st, eo, [&](std::span<const mc::SampleResult> r) { results.insert(results.end(), r.begin(), r.end()); });
  ASSERT_EQ(sum.training_failures.size(), 0u) << sum.training_failures.front();
  ASSERT_EQ(results.size(), 6u);

  // The training rows: every training crossing within the gate, one row each.
  std::vector<Eigen::Vector2d> kept_z;
  for (std::uint32_t j = 0; j < 80; ++j) {
    const mc::CrossingDraw d = mc::training_crossing(st, 0, 0, j);
    if (std::abs(d.speed_kmh - 144.0) <= 1.2) kept_z.emplace_back(d.speed_kmh, d.measured_payload);
  }
  ASSERT_GT(kept_z.size(), 40u);
  ASSERT_LT(kept_z.size(), 80u);  // the gate dropped some
  ASSERT_EQ(static_cast<std::size_t>(train_x.rows()), kept_z.size());
  for (std::size_t i = 0; i < kept_z.size(); ++i) {
    EXPECT_EQ(train_z(static_cast<Eigen::Index>(i), 0), kept_z[i][0]);
    EXPECT_EQ(train_z(static_cast<Eigen::Index>(i), 1), kept_z[i][1]);
  }

  // The reference model.
  const Eigen::Index N = train_x.rows(), p = train_x.cols();
  Eigen::MatrixXd design(N, 6);
  for (Eigen::Index i = 0; i < N; ++i) design.row(i) = raw_design(train_z(i, 0), train_z(i, 1)).transpose();
  const Eigen::MatrixXd beta = design.colPivHouseholderQr().solve(train_x);
  const Eigen::MatrixXd res = train_x - design * beta;
  const Eigen::VectorXd r0 = res.colwise().mean().transpose();
  const Eigen::MatrixXd y = res.rowwise() - r0.transpose();
  // `diagonal`: Ledoit-Wolf on standardised residuals, mapped back (the
  // orthonormal DCT: the paper's has a zero coefficient, which `diagonal`
  // refuses).
  const Eigen::VectorXd sd = (y.colwise().squaredNorm().transpose() / static_cast<double>(N)).cwiseSqrt();
  const Eigen::MatrixXd sigma = sd.asDiagonal() * lw_by_definition(y * sd.cwiseInverse().asDiagonal()) *
                                sd.asDiagonal() * (static_cast<double>(N) / static_cast<double>(N - 6));
  const Eigen::MatrixXd inv = sigma.fullPivLu().inverse();

  std::size_t scored = 0, gated_out = 0;
  for (const mc::SampleResult& r : results) {
    ASSERT_EQ(r.crossing_mfcc.size(), 3u);
    for (const mc::AssessmentResult& a : r.assessments) {
      // The kept crossings among the first n, by the test's own gate.
      std::vector<std::uint32_t> kept;
      for (std::uint32_t k = 0; k < a.crossings; ++k) {
        const mc::CrossingDraw d = mc::draw_crossing(st, r.draw.scenario, r.draw.sample, mc::Role::test, k);
        if (std::abs(d.speed_kmh - 144.0) <= 1.2) kept.push_back(k);
      }
      if (kept.empty()) {
        EXPECT_FALSE(a.ok);
        EXPECT_NE(a.message.find("gates"), std::string::npos) << a.message;
        ++gated_out;
        continue;
      }
      ASSERT_TRUE(a.ok) << a.message << " (sample " << r.index << ", n = " << a.crossings << ")";
      Eigen::VectorXd xbar = Eigen::VectorXd::Zero(p), pred = Eigen::VectorXd::Zero(p);
      for (std::uint32_t k : kept) {
        const Eigen::MatrixXd& f = r.crossing_mfcc[k];  // F x K, flattened frame by frame
        ASSERT_EQ(f.size(), p);
        for (Eigen::Index j = 0; j < f.rows(); ++j) xbar.segment(j * f.cols(), f.cols()) += f.row(j).transpose();
        const mc::CrossingDraw d = mc::draw_crossing(st, r.draw.scenario, r.draw.sample, mc::Role::test, k);
        pred += beta.transpose() * raw_design(d.speed_kmh, d.measured_payload);
      }
      const double n = static_cast<double>(kept.size());
      const Eigen::VectorXd rbar = (xbar - pred) / n - r0;
      const double expected = n * rbar.dot(inv * rbar);
      ASSERT_EQ(a.scores.size(), 1u);
      for (double s : a.scores[0]) EXPECT_NEAR(s, expected, 1e-7 * expected);  // the same in every frame
      ++scored;
    }
  }
  EXPECT_GT(scored, 6u);
}
