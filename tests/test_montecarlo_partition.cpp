// The engine's static partition (EngineOptions::partition): the ranks of a
// partition compute disjoint chunks, k % ranks == rank, each sink receives
// its own chunks in order, and together they are the samples of one run,
// with the same numbers, from any first sample and up to any stop_after.
#include "montecarlo/engine.hpp"

#include <gtest/gtest.h>

#include <map>
#include <utility>
#include <string>

namespace mc = driveby::montecarlo;

namespace {

mc::Study small_study() {
  mc::Study st;
  st.seed = 5;
  st.samples = 7;
  st.model.vehicle.model = driveby::vtbi::VehicleModel::car10;
  st.model.vehicle.cars = 1;
  st.model.track.model = driveby::vtbi::TrackModel::none;
  st.speeds_kmh = {144};
  st.track_classes = {mc::TrackClass::none};
  st.damage = {{"healthy", {}, {}, {}}, {"d25", {{22.5, 1.2, 0.25}}, {}, {}}};
  return st;
}

/// index -> the sample's DI, from one run of `opt` into `out`; checks the
/// chunks it is handed belong to opt.partition and arrive in order.
void run_into(const mc::Study& st, mc::EngineOptions opt, std::map<std::uint64_t, std::vector<double>>& out) {
  const std::uint64_t c = mc::chunk_samples(st, opt.lanes);
  std::int64_t last = -1;
  mc::run_study(st, opt, [&](std::span<const mc::SampleResult> rs) {
    ASSERT_FALSE(rs.empty());
    const std::uint64_t k = (rs.front().index - opt.first) / c;
    EXPECT_EQ(k % static_cast<std::uint64_t>(opt.partition.ranks), static_cast<std::uint64_t>(opt.partition.rank));
    EXPECT_GT(static_cast<std::int64_t>(rs.front().index), last) << "chunks out of order";
    for (const auto& r : rs) {
      EXPECT_EQ((r.index - opt.first) / c, k) << "a chunk crosses a chunk boundary";
      EXPECT_TRUE(out.emplace(r.index, r.di).second) << "sample " << r.index << " computed twice";
      last = static_cast<std::int64_t>(r.index);
    }
  });
}

}  // namespace

TEST(MontecarloPartition, RanksTileTheSamplesOfOneRun) {
  const mc::Study st = small_study();
  mc::EngineOptions one;
  one.lanes = 2;  // chunks of 4 samples: 14 samples are 4 chunks, the last one short
  ASSERT_EQ(mc::chunk_samples(st, one.lanes), 4u);
  // From the start to the end, and a resume at sample 5 stopped after 6.
  for (auto [first, stop_after] : {std::pair<std::uint64_t, std::uint64_t>{0, 1000}, {5, 6}}) {
    one.first = first;
    one.stop_after = stop_after;
    std::map<std::uint64_t, std::vector<double>> whole;
    run_into(st, one, whole);
    ASSERT_EQ(whole.size(), std::min<std::uint64_t>(14 - first, stop_after));
    for (int ranks : {2, 5}) {  // 5 ranks: one rank has no chunk
      std::map<std::uint64_t, std::vector<double>> parts;
      for (int rank = 0; rank < ranks; ++rank) {
        mc::EngineOptions opt = one;
        opt.partition = {rank, ranks};
        run_into(st, opt, parts);
      }
      EXPECT_EQ(parts, whole) << ranks << " ranks from sample " << first << ", stop after " << stop_after;
    }
  }
}

TEST(MontecarloPartition, AnInvalidPartitionIsRefused) {
  mc::EngineOptions opt;
  for (mc::Partition p : {mc::Partition{0, 0}, mc::Partition{2, 2}, mc::Partition{-1, 3}}) {
    driveby::Problem why;
    EXPECT_FALSE(p.IsValid(&why));
    EXPECT_EQ(why.key, "rank");
    opt.partition = p;
    try {
      mc::run_study(small_study(), opt, [](std::span<const mc::SampleResult>) {});
      ADD_FAILURE() << "an invalid partition must be refused";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("partition"), std::string::npos) << e.what();
    }
  }
}
