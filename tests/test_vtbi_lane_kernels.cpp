// The fast solver's lane kernels, one per instruction set: lanes independent
// of their batch at every pack width (damage states included), damage as a
// low-rank update equal to factorising it, AVX2 = AVX-512 bit for bit (both
// fuse the same multiply-adds), SSE2 (unfused) within a stated bound of
// them, and the DRIVEBY_SIMD choice.
#include "kernels/simd/instruction_set.hpp"
#include "kernels/vtbi/fast_solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

using namespace driveby::vtbi;
namespace irr = driveby::irregularity;
namespace simd = driveby::simd;

namespace {

const simd::InstructionSet kAll[] = {simd::InstructionSet::sse2, simd::InstructionSet::avx2,
                                     simd::InstructionSet::avx512};

irr::Profile profile_for(const System& s, std::uint64_t sample) {
  return irr::Profile::from_psd(irr::GermanPsd::high_disturbance(),
                                driveby::random::Stream({5, driveby::random::Purpose::irregularity_phase, 0, sample, 0}),
                                0.0, s.crossing_end_position() + 5.0);
}

/// Bound on the relative difference of two computations of a crossing that
/// differ only by rounding: 1e-10 of the channel's peak, except the bridge's
/// acceleration, which is recovered from K u ~ 1e11 N against M a ~ 1e4 N
/// and so carries ~1e-9 of rounding in any solver (two instruction sets of one
/// factorisation differ by 3e-9 there): 1e-8.
double rounding_bound(const std::string& channel) {
  return channel.rfind("bridge_", 0) == 0 && channel.find("_acc") != std::string::npos ? 1e-8 : 1e-10;
}

double relative_difference(const CrossingRecord& a, const CrossingRecord& b, std::size_t c) {
  double peak = 0, diff = 0;
  for (std::size_t r = 0; r < a.rows(); ++r) {
    peak = std::max(peak, std::abs(a.at(r, c)));
    diff = std::max(diff, std::abs(a.at(r, c) - b.at(r, c)));
  }
  return peak > 0 ? diff / peak : diff;
}

/// Sets DRIVEBY_SIMD for one scope.
class SimdEnvironment {
 public:
  explicit SimdEnvironment(const char* value) {
    if (const char* old = std::getenv("DRIVEBY_SIMD")) old_ = old;
    if (value) ::setenv("DRIVEBY_SIMD", value, 1);
    else ::unsetenv("DRIVEBY_SIMD");
  }
  ~SimdEnvironment() {
    if (old_) ::setenv("DRIVEBY_SIMD", old_->c_str(), 1);
    else ::unsetenv("DRIVEBY_SIMD");
  }

 private:
  std::optional<std::string> old_;
};

/// Nine lanes that differ in every way a batch allows: speed, body mass, car
/// count, profile and bridge damage (none, one region, two, overlapping).
struct MixedLanes {
  std::vector<System> systems;
  std::vector<irr::Profile> profiles;
  MixedLanes() {
    const std::vector<std::vector<DamageRegion>> damage = {
        {}, {{22.5, 1.2, 0.25}}, {{11.25, 1.2, 0.15}, {30.0, 2.4, 0.3}}, {{22.5, 1.2, 0.2}, {23.1, 1.2, 0.1}}};
    for (int l = 0; l < 9; ++l) {
      ModelParams p;
      p.vehicle.speed = (144.0 + 15 * l) / 3.6;
      p.vehicle.car.body_mass *= 1.0 + 0.04 * l;
      p.vehicle.cars = 1 + l % 3;
      p.bridge.damage = damage[static_cast<std::size_t>(l) % damage.size()];
      systems.emplace_back(p);
    }
    for (int l = 0; l < 9; ++l) profiles.push_back(profile_for(systems[l], static_cast<std::uint64_t>(l)));
  }
};

}  // namespace

TEST(InstructionSet, NamesWidthsAndFusing) {
  for (simd::InstructionSet isa : kAll) EXPECT_EQ(simd::parse(simd::name(isa)), isa);
  EXPECT_FALSE(simd::parse("avx"));
  EXPECT_FALSE(simd::parse("AVX2"));
  EXPECT_EQ(simd::lane_width(simd::InstructionSet::sse2), 2);
  EXPECT_EQ(simd::lane_width(simd::InstructionSet::avx2), 4);
  EXPECT_EQ(simd::lane_width(simd::InstructionSet::avx512), 8);
  EXPECT_FALSE(simd::fused_multiply_add(simd::InstructionSet::sse2));
  EXPECT_TRUE(simd::fused_multiply_add(simd::InstructionSet::avx512));
  EXPECT_TRUE(simd::supported(simd::InstructionSet::sse2));
}

TEST(InstructionSet, ActiveFollowsTheEnvironment) {
  {
    const SimdEnvironment env(nullptr);
    EXPECT_EQ(simd::active(), simd::widest_supported());
    EXPECT_TRUE(simd::active_error().empty());
  }
  {
    const SimdEnvironment env("sse2");
    EXPECT_EQ(simd::active(), simd::InstructionSet::sse2);
    EXPECT_EQ(FastCrossingBatch::simd_width(), 2u);
  }
  {
    const SimdEnvironment env("neon");
    EXPECT_THROW(simd::active(), std::invalid_argument);
    EXPECT_NE(simd::active_error().find("DRIVEBY_SIMD=neon"), std::string::npos) << simd::active_error();
    EXPECT_NE(simd::active_error().find("sse2, avx2, avx512"), std::string::npos) << simd::active_error();
  }
  for (simd::InstructionSet isa : kAll)
    if (!simd::supported(isa)) {
      const SimdEnvironment env(std::string(simd::name(isa)).c_str());
      EXPECT_NE(simd::active_error().find("lacks"), std::string::npos) << simd::active_error();
    }
}

class LaneKernel : public ::testing::TestWithParam<simd::InstructionSet> {
 protected:
  void SetUp() override {
    if (!simd::supported(GetParam())) GTEST_SKIP() << "CPU lacks " << simd::name(GetParam());
  }
};

TEST_P(LaneKernel, LanesWithDifferentDamageEqualTheirSoloRuns) {
  // One healthy factorisation; each lane, batched with up to eight others of
  // other damage states and vehicles (one and two packs), equals its solo run
  // bit for bit.
  const MixedLanes m;
  ModelParams healthy;
  const System structure(healthy);
  CrossingOptions o;
  o.duration = 0.4;
  o.instruction_set = GetParam();
  const FastCrossingBatch batch(structure, o.newmark);
  std::vector<std::vector<double>> solo;
  for (int l = 0; l < 9; ++l) {
    const System* s = &m.systems[l];
    const irr::Profile* p = &m.profiles[l];
    const auto r = batch.run({&s, 1}, {&p, 1}, o, false);
    ASSERT_TRUE(r[0].status.ok) << r[0].status.message;
    solo.push_back(r[0].record.data);
  }
  for (std::size_t count : {3u, 8u, 9u}) {
    std::vector<const System*> s;
    std::vector<const irr::Profile*> p;
    for (std::size_t l = 0; l < count; ++l) {
      s.push_back(&m.systems[l]);
      p.push_back(&m.profiles[l]);
    }
    const auto r = batch.run(s, p, o, true);
    for (std::size_t l = 0; l < count; ++l) {
      ASSERT_TRUE(r[l].status.ok) << r[l].status.message;
      EXPECT_EQ(r[l].record.data, solo[l]) << simd::name(GetParam()) << ": lane " << l << " of " << count;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(EveryInstructionSet, LaneKernel, ::testing::ValuesIn(kAll),
                         [](const auto& info) { return std::string(simd::name(info.param)); });

TEST(LaneKernels, DamageUpdateEqualsFactorisingTheDamage) {
  // The paper crossing with two damage regions: through the healthy
  // factorisation plus the rank-2-per-element update, and through its own
  // factorisation. Both are exact to rounding: measured 6e-11 on the
  // displacements, 3e-11 on the car body, 3e-9 on the bridge acceleration
  // (its rounding floor, rounding_bound).
  ModelParams damaged;
  damaged.bridge.damage = {{11.25, 1.2, 0.15}, {22.5, 1.2, 0.25}};
  const System lane(damaged);
  const System healthy{ModelParams{}};
  const irr::Profile profile = profile_for(lane, 0);
  const CrossingOptions o;
  const FastCrossingBatch shared(healthy, o.newmark), own(lane, o.newmark);
  ASSERT_TRUE(shared.accepts(lane));
  const System* s = &lane;
  const irr::Profile* p = &profile;
  const auto a = shared.run({&s, 1}, {&p, 1}, o), b = own.run({&s, 1}, {&p, 1}, o);
  ASSERT_TRUE(a[0].status.ok && b[0].status.ok);
  ASSERT_EQ(a[0].record.names, b[0].record.names);
  double worst = 0;
  for (std::size_t c = 2; c < a[0].record.columns(); ++c) {
    const double d = relative_difference(a[0].record, b[0].record, c);
    worst = std::max(worst, d);
    EXPECT_LT(d, rounding_bound(a[0].record.names[c])) << a[0].record.names[c];
  }
  // And the damage is really there: the healthy crossing differs.
  const System* h = &healthy;
  const auto c = shared.run({&h, 1}, {&p, 1}, o);
  const std::size_t mid = static_cast<std::size_t>(a[0].record.index("bridge_mid_disp"));
  EXPECT_GT(relative_difference(a[0].record, c[0].record, mid), 1e-3);
  std::printf("damage update vs direct factorisation: worst channel %.2e\n", worst);
}

TEST(LaneKernels, RefusesALaneOfAnotherBridge) {
  const System a{ModelParams{}};
  ModelParams other;
  other.bridge.EI *= 1.1;  // a stiffness change of every element is not a low-rank update
  const System b(other);
  const FastCrossingBatch batch(a, NewmarkOptions{});
  EXPECT_FALSE(batch.accepts(b));
  const System* s = &b;
  const irr::Profile flat;
  const irr::Profile* p = &flat;
  EXPECT_THROW(batch.run({&s, 1}, {&p, 1}, CrossingOptions{}), std::invalid_argument);
}

TEST(LaneKernels, FusedKernelsAgreeBitForBitAndSse2WithinItsBound) {
  // AVX2 and AVX-512 run the same operations, fused alike, at widths 4 and
  // 8: identical. SSE2 rounds every multiply-add twice: it differs (which
  // shows that the others do fuse) by rounding, within rounding_bound on the
  // whole paper crossing (and both are within 1e-8 of the reference solver).
  ModelParams params;
  params.bridge.damage = {{22.5, 1.2, 0.25}};
  const System s(params);
  const irr::Profile profile = profile_for(s, 1);
  std::vector<CrossingResult> by_isa;
  std::vector<simd::InstructionSet> ran;
  for (simd::InstructionSet isa : kAll) {
    if (!simd::supported(isa)) continue;
    CrossingOptions o;
    o.instruction_set = isa;
    const FastCrossingBatch batch(s, o.newmark);
    // Eight lanes, so that the widest packs run (one lane takes the scalar path).
    const std::vector<const System*> sp(8, &s);
    const std::vector<const irr::Profile*> pp(8, &profile);
    by_isa.push_back(std::move(batch.run(sp, pp, o).front()));
    ASSERT_TRUE(by_isa.back().status.ok);
    ran.push_back(isa);
  }
  for (std::size_t i = 0; i < ran.size(); ++i)
    for (std::size_t j = i + 1; j < ran.size(); ++j) {
      const CrossingRecord& x = by_isa[i].record;
      const CrossingRecord& y = by_isa[j].record;
      const bool alike = simd::fused_multiply_add(ran[i]) == simd::fused_multiply_add(ran[j]);
      double worst = 0;
      for (std::size_t c = 2; c < x.columns(); ++c) {
        const double d = relative_difference(x, y, c);
        worst = std::max(worst, d);
        if (!alike) {
          EXPECT_LT(d, rounding_bound(x.names[c])) << x.names[c];
        }
      }
      if (alike) {
        EXPECT_EQ(x.data, y.data) << simd::name(ran[i]) << " vs " << simd::name(ran[j]);
      } else {
        EXPECT_GT(worst, 0.0) << "one of " << simd::name(ran[i]) << ", " << simd::name(ran[j]) << " must fuse";
      }
      std::printf("%s vs %s: worst channel %.2e\n", std::string(simd::name(ran[i])).c_str(),
                  std::string(simd::name(ran[j])).c_str(), worst);
    }
}

TEST(LaneKernels, ATrackTooFineForTheInverseBlockFailsWithAMessage) {
  ModelParams p;
  p.track.rail_mesh = 0.025;  // (40 + 45 + 40) m / 0.025 m: ~5,000 rail nodes, ~10,000 DOFs
  const System s(p);
  const FastCrossingBatch batch(s, NewmarkOptions{});
  EXPECT_FALSE(batch.status().ok);
  EXPECT_NE(batch.status().message.find("MiB inverse block"), std::string::npos) << batch.status().message;
  const System* sp = &s;
  const irr::Profile flat;
  const irr::Profile* pp = &flat;
  const auto r = batch.run({&sp, 1}, {&pp, 1}, CrossingOptions{});
  EXPECT_FALSE(r[0].status.ok);
}
