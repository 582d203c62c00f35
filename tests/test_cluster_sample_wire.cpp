// The bytes an MPI rank sends for its samples (montecarlo/cluster/sample_wire.hpp) read
// back to the same SampleResult, every field of it, bit for bit (NaN, -0,
// subnormals), assessments and scores included; truncated bytes are refused.
// The field lists behind them (montecarlo/cluster/field_list.hpp) refuse a
// struct with a member they do not name.
#include "montecarlo/cluster/sample_wire.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace mc = driveby::montecarlo;
namespace cluster = driveby::montecarlo::cluster;
namespace wire = driveby::montecarlo::cluster::wire;

// Three structs of the same members, each with its own list: complete,
// missing one, and naming one twice in place of another of the same type
// (the count alone would pass it).
struct Inner {
  double x = 0.0;
  int y = 0;
};
// An aggregate member (inner) counts once.
#define FIXTURE_MEMBERS \
  std::uint64_t a = 0;  \
  Inner inner;          \
  bool b = false;       \
  std::string c;        \
  std::vector<double> d, e;
struct Complete {
  FIXTURE_MEMBERS
};
struct Twice {
  FIXTURE_MEMBERS
};
template <>
struct cluster::FieldList<Complete> {
  static constexpr auto members =
      std::tuple{&Complete::a, &Complete::inner, &Complete::b, &Complete::c, &Complete::d, &Complete::e};
};
template <>
struct cluster::FieldList<Twice> {
  static constexpr auto members = std::tuple{&Twice::a, &Twice::inner, &Twice::b, &Twice::c, &Twice::d, &Twice::d};
};
struct Short {
  FIXTURE_MEMBERS
};
#undef FIXTURE_MEMBERS
template <>
struct cluster::FieldList<Short> {
  static constexpr auto members = std::tuple{&Short::a, &Short::inner, &Short::b, &Short::c, &Short::d};
};

namespace {

std::vector<std::uint64_t> bits(const std::vector<double>& v) {
  std::vector<std::uint64_t> b;
  for (double x : v) b.push_back(std::bit_cast<std::uint64_t>(x));
  return b;
}
std::vector<std::vector<std::uint64_t>> bits(const std::vector<std::vector<double>>& v) {
  std::vector<std::vector<std::uint64_t>> b;
  for (const auto& x : v) b.push_back(bits(x));
  return b;
}

void expect_same(const driveby::random::StreamId& a, const driveby::random::StreamId& b, const char* what) {
  EXPECT_EQ(a.seed, b.seed) << what;
  EXPECT_EQ(a.purpose, b.purpose) << what;
  EXPECT_EQ(a.scenario, b.scenario) << what;
  EXPECT_EQ(a.sample, b.sample) << what;
  EXPECT_EQ(a.substream, b.substream) << what;
  EXPECT_EQ(a.crossing, b.crossing) << what;
}

void expect_same(const mc::CrossingDraw& a, const mc::CrossingDraw& b) {
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.speed_kmh), std::bit_cast<std::uint64_t>(b.speed_kmh));
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.payload), std::bit_cast<std::uint64_t>(b.payload));
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.ei_factor), std::bit_cast<std::uint64_t>(b.ei_factor));
  EXPECT_EQ(a.track, b.track);
  expect_same(a.profile, b.profile, "profile");
  expect_same(a.noise, b.noise, "noise");
  expect_same(a.paired_noise, b.paired_noise, "paired_noise");
  EXPECT_EQ(a.damage, b.damage);
  expect_same(a.damage_state, b.damage_state, "damage_state");
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.measured_payload), std::bit_cast<std::uint64_t>(b.measured_payload));
}

void expect_same(const mc::SampleResult& a, const mc::SampleResult& b) {
  EXPECT_EQ(a.index, b.index);
  EXPECT_EQ(a.draw.scenario, b.draw.scenario);
  EXPECT_EQ(a.draw.sample, b.draw.sample);
  EXPECT_EQ(a.draw.baseline, b.draw.baseline);
  expect_same(a.draw.reference, b.draw.reference);
  expect_same(a.draw.test, b.draw.test);
  EXPECT_EQ(a.ok, b.ok);
  EXPECT_EQ(a.message, b.message);
  EXPECT_EQ(bits(a.di), bits(b.di));
  EXPECT_EQ(bits(a.position), bits(b.position));
  EXPECT_EQ(bits(a.scores), bits(b.scores));
  ASSERT_EQ(a.crossing_mfcc.size(), b.crossing_mfcc.size());
  for (std::size_t i = 0; i < a.crossing_mfcc.size(); ++i) {
    const Eigen::MatrixXd &x = a.crossing_mfcc[i], &y = b.crossing_mfcc[i];
    ASSERT_EQ(x.rows(), y.rows()) << i;
    ASSERT_EQ(x.cols(), y.cols()) << i;
    for (Eigen::Index k = 0; k < x.size(); ++k)
      EXPECT_EQ(std::bit_cast<std::uint64_t>(x.data()[k]), std::bit_cast<std::uint64_t>(y.data()[k])) << i << " " << k;
  }
  EXPECT_EQ(a.crossing_windows, b.crossing_windows);
  ASSERT_EQ(a.assessments.size(), b.assessments.size());
  for (std::size_t i = 0; i < a.assessments.size(); ++i) {
    const mc::AssessmentResult &x = a.assessments[i], &y = b.assessments[i];
    EXPECT_EQ(x.variant, y.variant) << i;
    EXPECT_EQ(x.crossings, y.crossings) << i;
    EXPECT_EQ(x.ok, y.ok) << i;
    EXPECT_EQ(x.message, y.message) << i;
    EXPECT_EQ(bits(x.di), bits(y.di)) << i;
    EXPECT_EQ(bits(x.position), bits(y.position)) << i;
    EXPECT_EQ(bits(x.scores), bits(y.scores)) << i;
  }
}

driveby::random::StreamId stream(std::uint64_t k) {
  return {k + 1, static_cast<driveby::random::Purpose>(1 + k % 6), k + 2, k + 3, static_cast<std::uint32_t>(k + 4),
          static_cast<std::uint32_t>(k + 5)};
}

mc::CrossingDraw crossing(std::uint64_t k) {
  mc::CrossingDraw d;
  d.speed_kmh = 144.25 + static_cast<double>(k);
  d.payload = 0.97;
  d.ei_factor = 1.01;
  d.track = mc::TrackClass::high;
  d.profile = stream(k);
  d.noise = stream(k + 10);
  d.paired_noise = stream(k + 20);
  d.damage = static_cast<int>(k) - 3;
  d.damage_state = stream(k + 30);
  d.measured_payload = 1.0 / 3.0;
  return d;
}

/// Every field away from its default, and the doubles that a text round
/// trip or a careless copy would lose.
std::vector<mc::SampleResult> samples() {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double odd[] = {-0.0, nan, std::numeric_limits<double>::denorm_min(), std::numeric_limits<double>::infinity(),
                        0.1, -1e308};
  std::vector<mc::SampleResult> v(3);
  for (std::size_t i = 0; i < v.size(); ++i) {
    mc::SampleResult& r = v[i];
    r.index = 1000 + i;
    r.draw.scenario = 7 + i;
    r.draw.sample = 9 + i;
    r.draw.baseline = i % 2 == 0;
    r.draw.reference = crossing(i);
    r.draw.test = crossing(i + 100);
    r.ok = i != 1;
    r.message = i == 1 ? std::string("solver: failed,\nwith a comma and a \0 byte", 42) : "";
    r.di.assign(std::begin(odd), std::end(odd));
    r.position = {0.0, 2.25, 45.0 + static_cast<double>(i)};
    r.scores = {{1.5, nan}, {}, {-0.0}};
    // Test crossings' MFCC (frames x K), column-major: a transposed copy would differ.
    Eigen::MatrixXd m(2, 3);
    m << 1.0, nan, -0.0, std::numeric_limits<double>::denorm_min(), 5.5, -7.25;
    r.crossing_mfcc = {m, Eigen::MatrixXd(0, 3), m.transpose()};
    r.crossing_windows = {229, 0, 1u << 20};
  }
  // The multi-assessment sample: ok/di/position above unused, assessments carry them.
  for (std::size_t a = 0; a < 3; ++a) {
    mc::AssessmentResult x;
    x.variant = a;
    x.crossings = 1 + 2 * a;
    x.ok = a != 2;
    x.message = a == 2 ? "crossing 3: non-finite" : "";
    x.di = {0.5 + static_cast<double>(a), nan};
    x.position = {1.0, 3.0};
    x.scores = {{2.0, 4.0}, {8.0, -0.0}};
    v[2].assessments.push_back(x);
  }
  return v;
}

}  // namespace

TEST(ClusterFieldList, CountsEveryMemberOfAnAggregateOnce) {
  EXPECT_EQ(cluster::member_count<Inner>(), 2u);
  EXPECT_EQ(cluster::member_count<Complete>(), 6u);
  // The engine's structs, counted by hand from montecarlo/engine.hpp.
  EXPECT_EQ(cluster::member_count<mc::AssessmentResult>(), 7u);
  EXPECT_EQ(cluster::member_count<mc::SampleResult>(), 10u);
  EXPECT_EQ(cluster::member_count<mc::TrainingCrossing>(), 4u);
}

TEST(ClusterFieldList, AListMissingAMemberIsRefused) {
  EXPECT_TRUE(cluster::lists_every_member<Complete>());
  EXPECT_FALSE(cluster::lists_every_member<Short>());
  EXPECT_FALSE(cluster::lists_every_member<Twice>());
}

TEST(ClusterFieldList, AListedStructRoundTripsInItsOrder) {
  Complete in;
  in.a = 0x0102030405060708u;
  in.inner = {-0.0, -7};
  in.b = true;
  in.c = std::string("a\0b", 3);
  in.d = {1.0 / 3.0, std::numeric_limits<double>::denorm_min()};
  in.e = {};
  std::string bytes;
  wire::append(bytes, in);
  // 8 + 16 (Inner as its bytes) + 1 + (8 + 3) + (8 + 16) + 8
  EXPECT_EQ(bytes.size(), 8u + sizeof(Inner) + 1u + 11u + 24u + 8u);
  std::size_t pos = 0;
  const Complete out = wire::read<Complete>(bytes, pos);
  EXPECT_EQ(pos, bytes.size());
  EXPECT_EQ(out.a, in.a);
  EXPECT_EQ(std::bit_cast<std::uint64_t>(out.inner.x), std::bit_cast<std::uint64_t>(in.inner.x));
  EXPECT_EQ(out.inner.y, -7);
  EXPECT_TRUE(out.b);
  EXPECT_EQ(out.c, in.c);
  EXPECT_EQ(bits(out.d), bits(in.d));
  EXPECT_TRUE(out.e.empty());
}

TEST(AppSampleWire, EveryFieldRoundTripsBitForBit) {
  const std::vector<mc::SampleResult> in = samples();
  std::string bytes = "header";  // samples follow a message header
  wire::append_samples(bytes, in);
  wire::append_samples(bytes, std::span<const mc::SampleResult>());
  std::size_t pos = 6;
  const std::vector<mc::SampleResult> out = wire::read_samples(bytes, pos);
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    SCOPED_TRACE("sample " + std::to_string(i));
    expect_same(in[i], out[i]);
  }
  EXPECT_TRUE(wire::read_samples(bytes, pos).empty());
  EXPECT_EQ(pos, bytes.size());
}

TEST(AppSampleWire, TrainingCrossingsRoundTripIntoTheirPlaces) {
  std::vector<mc::TrainingCrossing> in(5);
  in[1].ok = true;
  in[1].mfcc_or_energies = {Eigen::MatrixXd::Random(4, 3), Eigen::MatrixXd::Random(4, 2)};
  in[1].mfcc_or_energies[0](2, 1) = -0.0;
  in[1].window = {123, 45};
  in[3].ok = false;
  in[3].message = "solver: non-finite state at t = 0.5 s";
  in[3].mfcc_or_energies = {Eigen::MatrixXd(0, 0)};
  in[3].window = {7};
  std::string bytes;
  for (std::uint64_t j : {3u, 1u}) wire::append_training(bytes, j, in[j]);
  std::vector<mc::TrainingCrossing> out(5);
  std::size_t pos = 0;
  while (pos < bytes.size()) wire::read_training(bytes, pos, out);
  for (std::size_t j = 0; j < in.size(); ++j) {
    SCOPED_TRACE("crossing " + std::to_string(j));
    EXPECT_EQ(out[j].ok, in[j].ok);
    EXPECT_EQ(out[j].message, in[j].message);
    EXPECT_EQ(out[j].window, in[j].window);
    ASSERT_EQ(out[j].mfcc_or_energies.size(), in[j].mfcc_or_energies.size());
    for (std::size_t v = 0; v < in[j].mfcc_or_energies.size(); ++v) {
      ASSERT_EQ(out[j].mfcc_or_energies[v].rows(), in[j].mfcc_or_energies[v].rows());
      ASSERT_EQ(out[j].mfcc_or_energies[v].cols(), in[j].mfcc_or_energies[v].cols());
      EXPECT_EQ(std::memcmp(out[j].mfcc_or_energies[v].data(), in[j].mfcc_or_energies[v].data(),
                            static_cast<std::size_t>(in[j].mfcc_or_energies[v].size()) * sizeof(double)),
                0);
    }
  }
  // An index past the set, and a cut message, are refused.
  std::vector<mc::TrainingCrossing> small(2);
  pos = 0;
  EXPECT_THROW(wire::read_training(bytes, pos, small), std::runtime_error);
  const std::string part = bytes.substr(0, bytes.size() - 3);
  pos = 0;
  EXPECT_THROW(
      {
        while (pos < part.size()) wire::read_training(part, pos, out);
      },
      std::runtime_error);
}

TEST(AppSampleWire, TruncatedBytesAreRefused) {
  std::string bytes;
  wire::append_samples(bytes, samples());
  for (std::size_t cut : {std::size_t{0}, std::size_t{5}, bytes.size() / 2, bytes.size() - 1}) {
    const std::string part = bytes.substr(0, cut);
    std::size_t pos = 0;
    EXPECT_THROW(wire::read_samples(part, pos), std::runtime_error) << cut;
  }
  // A count that claims more than the message holds is refused before allocating.
  std::string huge;
  wire::append_value<std::uint64_t>(huge, std::uint64_t{1} << 60);
  std::size_t pos = 0;
  EXPECT_THROW(wire::read_samples(huge, pos), std::runtime_error);
}
