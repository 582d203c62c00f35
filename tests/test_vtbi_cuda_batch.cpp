// The GPU backend's plain C++ interface. Without a device (or without the
// backend in this build) it must say why and refuse to run; with one, its
// records must equal the shared step's on the host (run_portable) to the
// bit. The tests that need a GPU skip without one.
#include "kernels/cuda/crossing_batch.hpp"
#include "kernels/vtbi/portable_batch.hpp"

#include "paper_crossing.hpp"

#include <gtest/gtest.h>

#include <string>

using namespace driveby::vtbi;
namespace irr = driveby::irregularity;
using driveby::test::high_profile;
using driveby::test::paper_two_damages;

TEST(CudaBackend, DeviceNamesRoundTrip) {
  for (Device d : {Device::cpu, Device::cuda}) EXPECT_EQ(parse_device(device_name(d)), d);
  EXPECT_FALSE(parse_device("gpu"));
}

TEST(CudaBackend, WithoutADeviceSaysWhyAndRefusesToRun) {
  std::string why;
  if (cuda::available(&why)) GTEST_SKIP() << "a CUDA device is present: " << cuda::device_name();
  EXPECT_FALSE(why.empty());
  EXPECT_TRUE(cuda::device_name().empty());
  const System s(paper_two_damages(144));
  std::string fit;
  EXPECT_FALSE(cuda::fits(s, 16, 1000, &fit));
  EXPECT_EQ(fit, why);
  const irr::Profile profile;
  const FastCrossingBatch batch(s, CrossingOptions{}.newmark);
  const cuda::CrossingBatch gpu(batch);
  const System* sp = &s;
  const irr::Profile* pp = &profile;
  try {
    gpu.run({&sp, 1}, {&pp, 1}, CrossingOptions{});
    FAIL() << "ran without a device";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
  }
}

TEST(CudaBackend, MemoryEstimateGrowsWithTheLanes) {
  const System s(paper_two_damages(144));
  const std::size_t one = cuda::bytes_needed(s, 1, 10000), many = cuda::bytes_needed(s, 1001, 10000);
  EXPECT_GT(many, one);
  // At least the state, the scratch and the grid of every lane.
  EXPECT_GE((many - one) / 1000, 8 * (8 * static_cast<std::size_t>(s.structure_size()) + 3 * 10000));
}

// On a GPU: the paper crossing and mixed lanes (damage columns, cars,
// payload), records equal to the host run of the same step, bit for bit.
TEST(CudaBackend, EqualsThePortableStepToTheBit) {
  std::string why;
  if (!cuda::available(&why)) GTEST_SKIP() << why;
  std::vector<System> systems;
  for (int l = 0; l < 5; ++l) {
    ModelParams p = paper_two_damages(144 + 36 * l);
    p.vehicle.car.body_mass *= 1.0 + 0.05 * l;
    p.vehicle.cars = 1 + l % 3;
    if (l == 3) p.bridge.damage.clear();
    if (l == 4) p.bridge.damage.push_back({5.0, 1.2, 0.3});
    systems.emplace_back(p);
  }
  std::vector<irr::Profile> profiles;
  for (int l = 0; l < 5; ++l) profiles.push_back(high_profile(systems[l], l));
  const CrossingOptions o;  // the whole crossing
  const FastCrossingBatch batch(systems[0], o.newmark);
  const cuda::CrossingBatch gpu(batch);
  std::vector<const System*> s;
  std::vector<const irr::Profile*> p;
  for (int l = 0; l < 5; ++l) {
    s.push_back(&systems[l]);
    p.push_back(&profiles[l]);
  }
  const auto host = run_portable(batch, s, p, o);
  const auto device = gpu.run(s, p, o);
  ASSERT_EQ(device.size(), host.size());
  for (std::size_t l = 0; l < host.size(); ++l) {
    ASSERT_TRUE(host[l].status.ok) << host[l].status.message;
    ASSERT_TRUE(device[l].status.ok) << device[l].status.message;
    EXPECT_EQ(device[l].record.names, host[l].record.names);
    EXPECT_EQ(device[l].record.data, host[l].record.data) << "lane " << l;
  }
  // A second run reuses the resident constant data.
  const auto again = gpu.run({s.data(), 1}, {p.data(), 1}, o);
  EXPECT_EQ(again[0].record.data, host[0].record.data);
}

// On a GPU: hundreds of lanes in one batch (several thread blocks), each
// lane equal to the host run of its crossing.
TEST(CudaBackend, HundredsOfLanesEachEqualTheirHostRun) {
  std::string why;
  if (!cuda::available(&why)) GTEST_SKIP() << why;
  std::vector<System> systems;
  std::vector<irr::Profile> profiles;
  for (int k = 0; k < 4; ++k) {
    systems.emplace_back(paper_two_damages(144 + 40 * k));
    profiles.push_back(high_profile(systems.back(), k));
  }
  CrossingOptions o;
  o.duration = 0.3;
  const FastCrossingBatch batch(systems[0], o.newmark);
  const std::size_t lanes = 389;  // three thread blocks and a part
  std::vector<const System*> s;
  std::vector<const irr::Profile*> p;
  for (std::size_t l = 0; l < lanes; ++l) {
    s.push_back(&systems[l % 4]);
    p.push_back(&profiles[l % 4]);
  }
  const auto device = cuda::CrossingBatch(batch).run(s, p, o);
  for (int k = 0; k < 4; ++k) {
    const auto host = run_portable(batch, {s.data() + k, 1}, {p.data() + k, 1}, o);
    for (std::size_t l = static_cast<std::size_t>(k); l < lanes; l += 4)
      ASSERT_EQ(device[l].record.data, host[0].record.data) << "lane " << l;
  }
}
