// The shared per-lane step (kernels/vtbi/lane_step.hpp), driven on the host
// (run_portable), against the fused CPU lane kernel on the paper crossing:
// the same operations in the same order, so every recorded number must be
// identical to the bit. The CUDA backend runs this step; this is its check
// on a machine without a GPU.
#include "kernels/vtbi/portable_batch.hpp"

#include "paper_crossing.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

using namespace driveby::vtbi;
namespace irr = driveby::irregularity;
using driveby::test::high_profile;
using driveby::test::paper_two_damages;
namespace simd = driveby::simd;

namespace {

/// A fused instruction set of this CPU, if it has one.
std::optional<simd::InstructionSet> fused_isa() {
  for (simd::InstructionSet isa : {simd::InstructionSet::avx512, simd::InstructionSet::avx2})
    if (simd::supported(isa)) return isa;
  return std::nullopt;
}

/// Every channel, every row, to the bit (NaN never expected).
void expect_identical(const CrossingResult& fused, const CrossingResult& portable, const std::string& what) {
  ASSERT_TRUE(fused.status.ok) << fused.status.message;
  ASSERT_TRUE(portable.status.ok) << portable.status.message;
  ASSERT_EQ(fused.record.names, portable.record.names);
  ASSERT_EQ(fused.record.data.size(), portable.record.data.size());
  std::size_t differ = 0, first = 0;
  for (std::size_t k = 0; k < fused.record.data.size(); ++k)
    if (fused.record.data[k] != portable.record.data[k] && differ++ == 0) first = k;
  const std::size_t cols = fused.record.columns();
  EXPECT_EQ(differ, 0u) << what << ": " << differ << " values differ; the first at row " << first / cols << ", "
                        << fused.record.names[first % cols] << ": " << fused.record.data[first] << " vs "
                        << portable.record.data[first];
}

}  // namespace

// The check: the full paper crossing at both speeds, one lane.
class PortableStepEqualsFusedKernel : public ::testing::TestWithParam<double> {};

TEST_P(PortableStepEqualsFusedKernel, EveryRecordedValueToTheBit) {
  const auto isa = fused_isa();
  if (!isa) GTEST_SKIP() << "this CPU has no fused lane kernel (AVX2 or AVX-512) to compare with";
  const System s(paper_two_damages(GetParam()));
  const irr::Profile profile = high_profile(s, 0);
  CrossingOptions o;
  o.instruction_set = *isa;
  const FastCrossingBatch batch(s, o.newmark);
  const System* sp = &s;
  const irr::Profile* pp = &profile;
  const auto fused = batch.run({&sp, 1}, {&pp, 1}, o);
  const auto portable = run_portable(batch, {&sp, 1}, {&pp, 1}, o);
  ASSERT_GT(fused[0].record.rows(), 1000u);
  expect_identical(fused[0], portable[0], std::string(simd::name(*isa)) + " kernel");
}

INSTANTIATE_TEST_SUITE_P(Speeds, PortableStepEqualsFusedKernel, ::testing::Values(144.0, 288.0));

// Lanes that differ in speed, cars, payload and bridge damage (the damage
// columns of the low-rank update), against the SIMD-packed fused kernel.
TEST(PortableStep, MixedLanesEqualThePackedFusedKernel) {
  const auto isa = fused_isa();
  if (!isa) GTEST_SKIP() << "this CPU has no fused lane kernel (AVX2 or AVX-512) to compare with";
  std::vector<System> systems;
  for (int l = 0; l < 5; ++l) {
    ModelParams p = paper_two_damages(144 + 20 * l);
    p.vehicle.car.body_mass *= 1.0 + 0.05 * l;
    p.vehicle.cars = 1 + l % 3;
    if (l == 3) p.bridge.damage.clear();              // healthier than the factorised bridge
    if (l == 4) p.bridge.damage.push_back({5.0, 1.2, 0.3});  // one more damage region
    systems.emplace_back(p);
  }
  std::vector<irr::Profile> profiles;
  for (int l = 0; l < 5; ++l) profiles.push_back(high_profile(systems[l], l));
  CrossingOptions o;
  o.duration = 0.6;
  o.instruction_set = *isa;
  const FastCrossingBatch batch(systems[0], o.newmark);
  std::vector<const System*> s;
  std::vector<const irr::Profile*> p;
  for (int l = 0; l < 5; ++l) {
    s.push_back(&systems[l]);
    p.push_back(&profiles[l]);
  }
  const auto fused = batch.run(s, p, o, /*simd=*/true);
  const auto portable = run_portable(batch, s, p, o);
  for (std::size_t l = 0; l < 5; ++l) expect_identical(fused[l], portable[l], "lane " + std::to_string(l));
}

// Wheels off their profile's grid (before it begins, after it ends: the
// profile goes on flat at its end value, here not zero) and a flat profile:
// the packed kernel interpolates the grid's interior as packs and leaves
// these to interpolate(), lane by lane.
TEST(PortableStep, WheelsOffTheirProfilesGridEqualThePackedFusedKernel) {
  const auto isa = fused_isa();
  if (!isa) GTEST_SKIP() << "this CPU has no fused lane kernel (AVX2 or AVX-512) to compare with";
  const System s(paper_two_damages(144));
  auto untapered = [](double from, double to) {
    std::vector<double> x, r;
    for (double at = from; at <= to; at += 0.25) {
      x.push_back(at);
      r.push_back(2e-3 + 1e-3 * std::sin(0.7 * at));
    }
    return irr::Profile::from_samples(x, r, /*taper_length=*/0.0);
  };
  const double start = s.bridge_start();
  std::vector<irr::Profile> profiles = {untapered(start + 3.0, start + 12.0), irr::Profile{},
                                        untapered(0.0, start + 6.0), high_profile(s, 0)};
  ASSERT_NE(profiles[0].node(0).r, 0.0);
  CrossingOptions o;
  o.duration = 1.2;
  o.instruction_set = *isa;
  const FastCrossingBatch batch(s, o.newmark);
  std::vector<const System*> sp(profiles.size(), &s);
  std::vector<const irr::Profile*> pp;
  for (const irr::Profile& p : profiles) pp.push_back(&p);
  const auto fused = batch.run(sp, pp, o, /*simd=*/true);
  const auto portable = run_portable(batch, sp, pp, o);
  for (std::size_t l = 0; l < profiles.size(); ++l) expect_identical(fused[l], portable[l], "lane " + std::to_string(l));
}

TEST(PortableStep, RefusesAnObserver) {
  const System s(paper_two_damages(144));
  const irr::Profile profile;
  CrossingOptions o;
  o.observer = [](double, const Eigen::VectorXd&, const Eigen::VectorXd&, const Eigen::VectorXd&) {};
  const FastCrossingBatch batch(s, o.newmark);
  const System* sp = &s;
  const irr::Profile* pp = &profile;
  EXPECT_THROW(run_portable(batch, {&sp, 1}, {&pp, 1}, o), std::invalid_argument);
}
