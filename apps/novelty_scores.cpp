#include "apps/novelty_scores.hpp"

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

}  // namespace

mc::ScoreLearner novelty_learner() {
  return [](mc::ScoreKind kind, const Eigen::MatrixXd& x, const Eigen::MatrixXd& z,
            const mc::Scores& scores) -> std::unique_ptr<const mc::FrameScorer> {
    switch (kind) {
      case mc::ScoreKind::mahalanobis:
        return std::make_unique<Scorer<nv::MahalanobisModel>>(nv::learn_mahalanobis(x));
      case mc::ScoreKind::pca:
        return std::make_unique<Scorer<nv::PcaModel>>(nv::learn_pca(x, nv::PcaOptions{scores.pca_variance}));
      case mc::ScoreKind::regressed:
        return std::make_unique<Scorer<nv::RegressionModel>>(nv::learn_regressed(x, z));
    }
    throw std::invalid_argument("unknown score kind");
  };
}

}  // namespace driveby::app
