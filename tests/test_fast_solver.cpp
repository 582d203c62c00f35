// The fast batched solver against the reference solver (the oracle), and
// the independence of lanes.
#include "kernels/linalg/row_slices.hpp"
#include "kernels/linalg/skyline_cholesky.hpp"
#include "kernels/linalg/skyline_sweep.hpp"
#include "kernels/vtbi/fast_solver.hpp"

#include "paper_crossing.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>

#include <atomic>
#include <cmath>
#include <functional>
#include <limits>
#include <cstring>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

using namespace driveby::vtbi;
namespace irr = driveby::irregularity;
using driveby::test::high_profile;
using driveby::test::paper_two_damages;

namespace {

/// Largest |difference| over the channel, relative to the channel's peak.
double relative_difference(const CrossingRecord& a, const CrossingRecord& b, const std::string& name) {
  const auto x = a.column(name), y = b.column(name);
  EXPECT_EQ(x.size(), y.size());
  double peak = 0, diff = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    peak = std::max(peak, std::abs(x[i]));
    diff = std::max(diff, std::abs(x[i] - y[i]));
  }
  return diff / peak;
}

}  // namespace

// The mat-vec's slices (kernels/linalg/row_slices.hpp) hold every row's
// terms in its CSR order: summed slice by slice they give each row's sum as
// over its CSR row, to the bit, for any stride; and offsets that would not
// fit their 32 bits are refused before anything is read.
TEST(RowSlices, SumEveryRowAsItsCsrRowAndRefuseOffsetsBeyond32Bits) {
  namespace la = driveby::linalg;
  const int rows = 300;
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> count(0, 7), column(0, rows - 1);
  std::uniform_real_distribution<double> value(-2.0, 2.0);
  struct Csr {
    std::vector<int> start{0}, col;
    std::vector<double> value;
    la::CsrView view() const { return {start.data(), col.data(), value.data()}; }
  } K, C;
  for (Csr* m : {&K, &C})
    for (int i = 0; i < rows; ++i) {
      for (int n = count(rng); n > 0; --n) {
        m->col.push_back(column(rng));
        m->value.push_back(value(rng));
      }
      m->start.push_back(static_cast<int>(m->col.size()));
    }
  for (const std::int64_t stride : {1, 3, 8}) {
    const la::RowSlices s = la::slice_rows(K.view(), C.view(), rows, stride);
    std::vector<double> x(static_cast<std::size_t>(rows + 1) * stride), z(x.size()), y(x.size(), 7.0);
    for (std::size_t k = 0; k < x.size(); ++k) {
      x[k] = std::sin(0.37 * static_cast<double>(k));
      z[k] = std::cos(0.11 * static_cast<double>(k));
    }
    for (std::int64_t lane = 0; lane < stride; ++lane) {
      x[static_cast<std::size_t>(rows * stride + lane)] = z[static_cast<std::size_t>(rows * stride + lane)] = 0.0;
      for (const la::RowSlices::Slice& slice : s.slices)
        for (int q = 0; q < la::kRowSlice; ++q) {
          double ku = 0.0, cu = 0.0;
          for (int j = 0; j < slice.k_terms; ++j) {
            const std::size_t t = slice.first + static_cast<std::size_t>(j * la::kRowSlice + q);
            ku += s.value[t] * x[s.offset[t] + static_cast<std::size_t>(lane)];
          }
          for (int j = 0; j < slice.c_terms; ++j) {
            const std::size_t t = slice.first + static_cast<std::size_t>((slice.k_terms + j) * la::kRowSlice + q);
            cu += s.value[t] * z[s.offset[t] + static_cast<std::size_t>(lane)];
          }
          y[static_cast<std::size_t>(slice.row[q] + lane)] = 0.0 - (ku + cu);
        }
      for (int i = 0; i < rows; ++i) {
        double ku = 0.0, cu = 0.0;
        for (int e = K.start[i]; e < K.start[i + 1]; ++e) ku += K.value[e] * x[static_cast<std::size_t>(K.col[e] * stride + lane)];
        for (int e = C.start[i]; e < C.start[i + 1]; ++e) cu += C.value[e] * z[static_cast<std::size_t>(C.col[e] * stride + lane)];
        ASSERT_EQ(y[static_cast<std::size_t>(i * stride + lane)], 0.0 - (ku + cu)) << "row " << i << ", stride " << stride;
      }
    }
  }
  // 2^28 rows of 16 lanes: offsets up to 2^32, one past what 32 bits hold;
  // refused before K or C (here empty views) is read.
  EXPECT_THROW(la::slice_rows(la::CsrView{}, la::CsrView{}, 1 << 28, 16), std::length_error);
}

TEST(SkylineCholesky, SolvesLikeDenseCholeskyForManyLanes) {
  const System s(paper_two_damages(144));
  const int n = s.structure_size();
  const SparseMatrix A = (s.M0() + 1e-3 * s.C0() + 1e-7 * s.K0()).topLeftCorner(n, n);
  driveby::linalg::SkylineCholesky chol;
  ASSERT_TRUE(chol.factorize(A)) << chol.message();
  EXPECT_LE(chol.max_envelope(), 16);
  const Eigen::MatrixXd Ad(A);
  const Eigen::LLT<Eigen::MatrixXd> dense(Ad);
  const std::size_t lanes = 4;
  std::vector<double> x(n * lanes);
  Eigen::MatrixXd B(n, lanes);
  for (int i = 0; i < n; ++i)
    for (std::size_t l = 0; l < lanes; ++l) x[i * lanes + l] = B(i, l) = std::sin(0.37 * i + 1.3 * l);
  chol.solve_in_place(x.data(), lanes);
  const Eigen::MatrixXd X = dense.solve(B);
  for (int i = 0; i < n; ++i)
    for (std::size_t l = 0; l < lanes; ++l)
      EXPECT_NEAR(x[i * lanes + l], X(i, l), 1e-9 * X.col(l).cwiseAbs().maxCoeff());
}

// The sweeps keep the newest values in registers, pad rows with exact
// zeros, and can start or stop at any row (the fast solver's second solve
// starts where its right-hand side first differs). None of that may change a
// bit: against plain row-by-row sweeps written out here, in the same order of
// summation, from and to rows across the envelope.
TEST(SkylineCholesky, WindowedSweepsEqualPlainRowSweepsFromAndToAnyRow) {
  namespace la = driveby::linalg;
  const System s(paper_two_damages(144));
  const int n = s.structure_size();
  const SparseMatrix A = (s.M0() + 1e-3 * s.C0() + 1e-7 * s.K0()).topLeftCorner(n, n);
  la::SkylineCholesky chol;
  ASSERT_TRUE(chol.factorize(A)) << chol.message();
  const la::SkylineView f = chol.view();
  std::vector<double> b(n), z(n), x(n);
  for (int i = 0; i < n; ++i) b[i] = std::sin(0.37 * i) * (1.0 + i % 5);
  for (int i = 0; i < n; ++i) {  // z = L^{-1} b, columns ascending
    double t = b[i];
    for (int j = f.first[i]; j < i; ++j) t = t - f.lower[f.start[i] + (j - f.first[i])] * z[j];
    z[i] = t;
  }
  for (int i = n - 1; i >= 0; --i) {  // x = L^{-T} D^{-1} z: rows last .. i+1, descending
    double t = z[i] * f.inv_d[i];
    const double* row = f.upper + f.ustart[i] - (i + 1);
    for (int k = f.last[i]; k > i; --k) t = t - row[k] * x[k];
    x[i] = t;
  }
  auto same_bits = [](double a, double c) { return std::memcmp(&a, &c, sizeof a) == 0; };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const int row : {0, 1, 3, 5, n / 3, n / 2, n - 2, n - 1, n}) {
    std::vector<double> zz(z);
    for (int i = row; i < n; ++i) zz[i] = nan;
    la::forward<double, false>(f, zz.data(), 1, b.data(), row);
    std::vector<double> xx(n, nan);
    la::backward<double, false>(f, xx.data(), 1, z.data(), row);
    int wrong = 0;
    for (int i = 0; i < n; ++i) wrong += !same_bits(zz[i], z[i]) + (i >= row ? !same_bits(xx[i], x[i]) : !std::isnan(xx[i]));
    EXPECT_EQ(wrong, 0) << "sweeps from / to row " << row;
  }
}

// The check on the full crossing: the paper configuration with two
// damage regions, high-disturbance irregularity, three cars, at both speeds.
class FastEqualsReference : public ::testing::TestWithParam<double> {};

TEST_P(FastEqualsReference, EveryRecordedChannelTo1e8) {
  const System s(paper_two_damages(GetParam()));
  const irr::Profile profile = high_profile(s, 0);
  const CrossingOptions o;
  const auto ref = simulate_reference(s, profile, o);
  const auto fast = simulate_fast(s, profile, o);
  ASSERT_TRUE(ref.status.ok && fast.status.ok);
  ASSERT_EQ(ref.record.names, fast.record.names);
  ASSERT_EQ(ref.record.rows(), fast.record.rows());
  for (std::size_t c = 0; c < ref.record.columns(); ++c) {
    const std::string& name = ref.record.names[c];
    // Rounding only: the two solvers factorise different matrices (sparse LU
    // of the whole system vs skyline Cholesky + Woodbury) of the same equations.
    EXPECT_LT(relative_difference(ref.record, fast.record, name), 1e-8) << name;
  }
}

INSTANTIATE_TEST_SUITE_P(Speeds, FastEqualsReference, ::testing::Values(144.0, 288.0));

TEST(FastSolver, LanesAreIndependentOfTheirBatch) {
  // Lanes differing in profile, speed and payload: each equals its solo run
  // bit for bit, with SIMD on or off and 1, 3 or 5 lanes in the batch.
  std::vector<System> systems;
  for (int l = 0; l < 5; ++l) {
    ModelParams p = paper_two_damages(144 + 20 * l);
    p.vehicle.car.body_mass *= 1.0 + 0.05 * l;
    p.vehicle.cars = 1 + l % 3;
    systems.emplace_back(p);
  }
  std::vector<irr::Profile> profiles;
  for (int l = 0; l < 5; ++l) profiles.push_back(high_profile(systems[l], l));
  CrossingOptions o;
  o.duration = 0.6;
  const FastCrossingBatch batch(systems[0], o.newmark);
  std::vector<std::vector<double>> solo;
  for (int l = 0; l < 5; ++l) {
    const System* s = &systems[l];
    const irr::Profile* p = &profiles[l];
    const auto r = batch.run({&s, 1}, {&p, 1}, o, false);
    ASSERT_TRUE(r[0].status.ok);
    solo.push_back(r[0].record.data);
  }
  for (std::size_t count : {1u, 3u, 5u})
    for (bool simd : {false, true}) {
      std::vector<const System*> s;
      std::vector<const irr::Profile*> p;
      for (std::size_t l = 0; l < count; ++l) {
        s.push_back(&systems[l]);
        p.push_back(&profiles[l]);
      }
      const auto r = batch.run(s, p, o, simd);
      for (std::size_t l = 0; l < count; ++l) EXPECT_EQ(r[l].record.data, solo[l]) << "lane " << l << " of " << count;
    }
}

TEST(FastSolver, LanesSetUpAtOnceOrInAnyOrderGiveTheSameBatch) {
  // CrossingOptions::for_each_lane may set the lanes up in any order and at
  // once (the engine's TBB loop): three threads taking lanes last-first give
  // the records of the lanes set up in order, bit for bit, padding lanes
  // (5 lanes in packs of 2, 4 or 8) included.
  std::vector<System> systems;
  for (int l = 0; l < 5; ++l) {
    ModelParams p = paper_two_damages(130 + 10 * l);
    p.vehicle.car.body_mass *= 1.0 + 0.03 * l;
    systems.emplace_back(p);
  }
  std::vector<irr::Profile> profiles;
  for (int l = 0; l < 5; ++l) profiles.push_back(high_profile(systems[l], 10 + l));
  std::vector<const System*> s;
  std::vector<const irr::Profile*> p;
  for (int l = 0; l < 5; ++l) {
    s.push_back(&systems[l]);
    p.push_back(&profiles[l]);
  }
  CrossingOptions o;
  o.duration = 0.3;
  const FastCrossingBatch batch(systems[0], o.newmark);
  const auto in_order = batch.run(s, p, o, true);
  std::atomic<int> calls{0};
  o.for_each_lane = [&](std::size_t n, const std::function<void(std::size_t)>& body) {
    ++calls;
    std::atomic<std::size_t> taken{0};
    std::vector<std::thread> pool;
    for (int t = 0; t < 3; ++t)
      pool.emplace_back([&] {
        for (std::size_t k = taken++; k < n; k = taken++) body(n - 1 - k);
      });
    for (auto& t : pool) t.join();
  };
  const auto at_once = batch.run(s, p, o, true);
  EXPECT_EQ(calls.load(), 1);
  ASSERT_EQ(at_once.size(), in_order.size());
  for (std::size_t l = 0; l < in_order.size(); ++l) {
    ASSERT_TRUE(in_order[l].status.ok) << in_order[l].status.message;
    EXPECT_EQ(at_once[l].record.data, in_order[l].record.data) << "lane " << l;
  }
}

TEST(FastSolver, SprungMassOnBareBridgeMatchesReference) {
  ModelParams p;
  p.vehicle.model = VehicleModel::sprung_mass;
  p.vehicle.mass = 4e4;
  p.vehicle.stiffness = 1.6e6;
  p.vehicle.damping = 2e4;
  p.track.model = TrackModel::none;
  const System s(p);
  const auto ref = simulate_reference(s, irr::Profile{}, CrossingOptions{});
  const auto fast = simulate_fast(s, irr::Profile{}, CrossingOptions{});
  for (const auto& name : ref.record.names)
    // Same criterion as the paper model: the bridge acceleration, recovered from
    // K u ~ 1e11 N against M a ~ 1e4 N, carries ~1e-9 of rounding in either solver.
    if (name != "t" && name != "x_front") {
      EXPECT_LT(relative_difference(ref.record, fast.record, name), 1e-8) << name;
    }
}

TEST(FastSolver, ObserverSeesEveryStepLikeTheReference) {
  const System s(paper_two_damages(144));
  const irr::Profile profile = high_profile(s, 0);
  struct Seen {
    std::vector<double> t;
    std::vector<Eigen::VectorXd> u, v, a;
  };
  auto watch = [](Seen& seen) {
    return [&seen](double t, const Eigen::VectorXd& u, const Eigen::VectorXd& v, const Eigen::VectorXd& a) {
      seen.t.push_back(t);
      seen.u.push_back(u);
      seen.v.push_back(v);
      seen.a.push_back(a);
    };
  };
  Seen ref, fast;
  CrossingOptions o;
  o.duration = 0.1;
  o.observer = watch(ref);
  const auto r = simulate_reference(s, profile, o);
  o.observer = watch(fast);
  const auto f = simulate_fast(s, profile, o);
  ASSERT_TRUE(r.status.ok && f.status.ok);
  ASSERT_EQ(fast.t.size(), static_cast<std::size_t>(f.steps) + 1);
  EXPECT_EQ(fast.t, ref.t);
  EXPECT_EQ(fast.t, f.record.column("t"));
  auto worst = [&](const std::vector<Eigen::VectorXd> Seen::*x) {
    double peak = 0, diff = 0;
    for (std::size_t k = 0; k < ref.t.size(); ++k) {
      EXPECT_EQ((fast.*x)[k].size(), s.size());
      peak = std::max(peak, (ref.*x)[k].lpNorm<Eigen::Infinity>());
      diff = std::max(diff, ((fast.*x)[k] - (ref.*x)[k]).lpNorm<Eigen::Infinity>());
    }
    return diff / peak;
  };
  EXPECT_LT(worst(&Seen::u), 1e-8);
  EXPECT_LT(worst(&Seen::v), 1e-8);
  EXPECT_LT(worst(&Seen::a), 1e-8);
}

TEST(FastSolver, ObserverNeedsASingleLane) {
  const System s(paper_two_damages(144));
  const irr::Profile flat;
  const FastCrossingBatch batch(s, NewmarkOptions{});
  const std::vector<const System*> systems(2, &s);
  const std::vector<const irr::Profile*> profiles(2, &flat);
  CrossingOptions o;
  o.duration = 0.01;
  o.observer = [](double, const Eigen::VectorXd&, const Eigen::VectorXd&, const Eigen::VectorXd&) {};
  EXPECT_THROW(batch.run(systems, profiles, o), std::invalid_argument);
  EXPECT_TRUE(batch.run({systems.data(), 1}, {profiles.data(), 1}, o)[0].status.ok);
}
