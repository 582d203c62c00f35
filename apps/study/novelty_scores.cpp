#include "apps/study/novelty_scores.hpp"

#include "stats/novelty.hpp"

#include <memory>

namespace driveby::app {

namespace mc = driveby::montecarlo;
namespace nv = driveby::stats::novelty;

namespace {

template <class Model>
class Scorer final : public mc::FrameScorer {
 public:
  explicit Scorer(Model m) : model_(std::move(m)) {}
  double score(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& z) const override {
    if constexpr (std::is_same_v<Model, nv::RegressionModel>) return nv::score(model_, x, z);
    else return nv::score(model_, x);
  }

 private:
  Model model_;
};

class JointScorer final : public mc::AssessmentScorer {
 public:
  explicit JointScorer(nv::JointModel m) : model_(std::move(m)) {}
  double score(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::MatrixXd>& z) const override {
    return nv::score(model_, x, z);
  }

 private:
  nv::JointModel model_;
};

nv::Shrinkage shrinkage_of(mc::ShrinkageKind k) {
  switch (k) {
    case mc::ShrinkageKind::none: return nv::Shrinkage::none;
    case mc::ShrinkageKind::identity: return nv::Shrinkage::identity;
    case mc::ShrinkageKind::diagonal: break;
  }
  return nv::Shrinkage::diagonal;
}

}  // namespace

nv::MahalanobisOptions mahalanobis_options(const mc::Scores& scores) {
  nv::MahalanobisOptions o;
  o.shrinkage = shrinkage_of(scores.shrinkage);
  return o;
}

mc::ScoreLearner novelty_learner() {
  return [](mc::ScoreKind kind, const Eigen::MatrixXd& x, const Eigen::MatrixXd& z,
            const mc::Scores& scores) -> std::unique_ptr<const mc::FrameScorer> {
    switch (kind) {
      case mc::ScoreKind::mahalanobis:
        return std::make_unique<Scorer<nv::MahalanobisModel>>(nv::learn_mahalanobis(x, mahalanobis_options(scores)));
      case mc::ScoreKind::pca:
        return std::make_unique<Scorer<nv::PcaModel>>(nv::learn_pca(x, nv::PcaOptions{scores.pca_variance}));
      case mc::ScoreKind::regressed: {
        nv::RegressionOptions o;
        o.residual = mahalanobis_options(scores);
        return std::make_unique<Scorer<nv::RegressionModel>>(nv::learn_regressed(x, z, o));
      }
      case mc::ScoreKind::joint: break;
    }
    throw std::invalid_argument(std::string("score kind ") + mc::to_string(kind) + " is not learned per frame");
  };
}

mc::JointLearner joint_learner() {
  return [](const Eigen::MatrixXd& x, const Eigen::MatrixXd& z,
            const mc::Scores& scores) -> std::unique_ptr<const mc::AssessmentScorer> {
    nv::JointOptions o;
    o.residual = mahalanobis_options(scores);
    o.order = scores.joint_order;
    return std::make_unique<JointScorer>(nv::learn_joint(x, z, o));
  };
}

}  // namespace driveby::app
