#include "montecarlo/cluster/sample_wire.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <type_traits>

namespace driveby::montecarlo::cluster::wire {

namespace mc = driveby::montecarlo;

namespace {

// A field added to SampleResult or AssessmentResult changes its size and
// stops the build here: write and read it below (and compare it in
// tests/test_cluster_sample_wire.cpp), then update the mirror.
struct SampleResultFields {
  std::uint64_t index;
  mc::SampleDraw draw;
  bool ok;
  std::string message;
  std::vector<double> di, position;
  std::vector<std::vector<double>> scores;
  std::vector<mc::AssessmentResult> assessments;
  std::vector<Eigen::MatrixXd> features;
  std::vector<std::uint64_t> windows;
};
static_assert(sizeof(mc::SampleResult) == sizeof(SampleResultFields),
              "SampleResult has a new field: serialise it in montecarlo/cluster/sample_wire.cpp");
struct AssessmentResultFields {
  std::size_t variant;
  std::uint64_t crossings;
  bool ok;
  std::string message;
  std::vector<double> di, position;
  std::vector<std::vector<double>> scores;
};
static_assert(sizeof(mc::AssessmentResult) == sizeof(AssessmentResultFields),
              "AssessmentResult has a new field: serialise it in montecarlo/cluster/sample_wire.cpp");
struct TrainingCrossingFields {
  bool ok;
  std::string message;
  std::vector<Eigen::MatrixXd> features;
  std::vector<std::size_t> window;
};
static_assert(sizeof(mc::TrainingCrossing) == sizeof(TrainingCrossingFields),
              "TrainingCrossing has a new field: serialise it in montecarlo/cluster/sample_wire.cpp");
// The draws are plain values (ids, doubles, enums): copied as their bytes.
static_assert(std::is_trivially_copyable_v<mc::SampleDraw>);

void put(std::string& out, const std::string& s) {
  append_value<std::uint64_t>(out, s.size());
  out.append(s);
}
void put(std::string& out, const std::vector<double>& v) {
  append_value<std::uint64_t>(out, v.size());
  out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(double));
}
void put(std::string& out, const std::vector<std::vector<double>>& v) {
  append_value<std::uint64_t>(out, v.size());
  for (const auto& x : v) put(out, x);
}
void put(std::string& out, const std::vector<Eigen::MatrixXd>& v) {
  append_value<std::uint64_t>(out, v.size());
  for (const Eigen::MatrixXd& m : v) {
    append_value<std::uint64_t>(out, static_cast<std::uint64_t>(m.rows()));
    append_value<std::uint64_t>(out, static_cast<std::uint64_t>(m.cols()));
    out.append(reinterpret_cast<const char*>(m.data()), static_cast<std::size_t>(m.size()) * sizeof(double));
  }
}

void put(std::string& out, const std::vector<std::size_t>& v) {
  append_value<std::uint64_t>(out, v.size());
  for (std::size_t x : v) append_value<std::uint64_t>(out, x);
}

struct Reader {
  std::string_view in;
  std::size_t& pos;
  const char* take(std::size_t n) {
    if (n > in.size() - pos)
      throw std::runtime_error("sample bytes: truncated message (" + std::to_string(in.size()) + " bytes, needed " +
                               std::to_string(pos + n) + ")");
    const char* p = in.data() + pos;
    pos += n;
    return p;
  }
  template <class T>
  T value() {
    return read_value<T>(in, pos);
  }
  /// A count of elements of `size` bytes that the rest of the message can hold.
  std::size_t count(std::size_t size) {
    const auto n = value<std::uint64_t>();
    if (n > (in.size() - pos) / std::max<std::size_t>(size, 1))
      throw std::runtime_error("sample bytes: a count of " + std::to_string(n) + " runs past the message");
    return static_cast<std::size_t>(n);
  }
  std::string text() {
    const std::size_t n = count(1);
    return std::string(take(n), n);
  }
  std::vector<double> reals() {
    std::vector<double> v(count(sizeof(double)));
    if (!v.empty()) std::memcpy(v.data(), take(v.size() * sizeof(double)), v.size() * sizeof(double));
    return v;
  }
  std::vector<std::vector<double>> real_lists() {
    std::vector<std::vector<double>> v(count(sizeof(std::uint64_t)));
    for (auto& x : v) x = reals();
    return v;
  }
  std::vector<std::size_t> sizes() {
    std::vector<std::size_t> v(count(sizeof(std::uint64_t)));
    for (std::size_t& x : v) x = static_cast<std::size_t>(value<std::uint64_t>());
    return v;
  }
  std::vector<Eigen::MatrixXd> matrices() {
    std::vector<Eigen::MatrixXd> v(count(2 * sizeof(std::uint64_t)));
    for (Eigen::MatrixXd& m : v) {
      const auto rows = value<std::uint64_t>(), cols = value<std::uint64_t>();
      if (cols != 0 && rows > (in.size() - pos) / sizeof(double) / cols)
        throw std::runtime_error("sample bytes: a " + std::to_string(rows) + " x " + std::to_string(cols) +
                                 " feature matrix runs past the message");
      m.resize(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
      if (m.size() > 0) std::memcpy(m.data(), take(static_cast<std::size_t>(m.size()) * sizeof(double)),
                                    static_cast<std::size_t>(m.size()) * sizeof(double));
    }
    return v;
  }
};

}  // namespace

void append_samples(std::string& out, std::span<const mc::SampleResult> samples) {
  append_value<std::uint64_t>(out, samples.size());
  for (const mc::SampleResult& r : samples) {
    append_value(out, r.index);
    append_value(out, r.draw);
    append_value<std::uint8_t>(out, r.ok);
    put(out, r.message);
    put(out, r.di);
    put(out, r.position);
    put(out, r.scores);
    append_value<std::uint64_t>(out, r.assessments.size());
    for (const mc::AssessmentResult& a : r.assessments) {
      append_value<std::uint64_t>(out, a.variant);
      append_value(out, a.crossings);
      append_value<std::uint8_t>(out, a.ok);
      put(out, a.message);
      put(out, a.di);
      put(out, a.position);
      put(out, a.scores);
    }
    put(out, r.features);
    put(out, r.windows);
  }
}

std::vector<mc::SampleResult> read_samples(std::string_view in, std::size_t& pos) {
  Reader rd{in, pos};
  std::vector<mc::SampleResult> out(rd.count(sizeof(std::uint64_t) + sizeof(mc::SampleDraw)));
  for (mc::SampleResult& r : out) {
    r.index = rd.value<std::uint64_t>();
    r.draw = rd.value<mc::SampleDraw>();
    r.ok = rd.value<std::uint8_t>() != 0;
    r.message = rd.text();
    r.di = rd.reals();
    r.position = rd.reals();
    r.scores = rd.real_lists();
    r.assessments.resize(rd.count(3 * sizeof(std::uint64_t)));
    for (mc::AssessmentResult& a : r.assessments) {
      a.variant = static_cast<std::size_t>(rd.value<std::uint64_t>());
      a.crossings = rd.value<std::uint64_t>();
      a.ok = rd.value<std::uint8_t>() != 0;
      a.message = rd.text();
      a.di = rd.reals();
      a.position = rd.reals();
      a.scores = rd.real_lists();
    }
    r.features = rd.matrices();
    r.windows = rd.sizes();
  }
  return out;
}

void append_training(std::string& out, std::uint64_t j, const mc::TrainingCrossing& t) {
  append_value(out, j);
  append_value<std::uint8_t>(out, t.ok);
  put(out, t.message);
  put(out, t.features);
  put(out, t.window);
}

void read_training(std::string_view in, std::size_t& pos, std::vector<mc::TrainingCrossing>& set) {
  Reader rd{in, pos};
  const auto j = rd.value<std::uint64_t>();
  if (j >= set.size())
    throw std::runtime_error("training bytes: crossing " + std::to_string(j) + " of a set of " +
                             std::to_string(set.size()));
  mc::TrainingCrossing& t = set[static_cast<std::size_t>(j)];
  t.ok = rd.value<std::uint8_t>() != 0;
  t.message = rd.text();
  t.features = rd.matrices();
  t.window = rd.sizes();
}

}  // namespace driveby::montecarlo::cluster::wire
