#include "montecarlo/cluster/sample_wire.hpp"

#include <cstdint>
#include <stdexcept>
#include <string>

namespace driveby::montecarlo::cluster::wire {

void append_samples(std::string& out, std::span<const SampleResult> samples) {
  append_value<std::uint64_t>(out, samples.size());
  for (const SampleResult& r : samples) append(out, r);
}

std::vector<SampleResult> read_samples(std::string_view in, std::size_t& pos) {
  Reader rd{in, pos};
  std::vector<SampleResult> out(rd.count(detail::least_bytes<SampleResult>()));
  for (SampleResult& r : out) rd(r);
  return out;
}

void append_training(std::string& out, std::uint64_t j, const TrainingCrossing& t) {
  append_value(out, j);
  append(out, t);
}

void read_training(std::string_view in, std::size_t& pos, std::vector<TrainingCrossing>& set) {
  const auto j = read_value<std::uint64_t>(in, pos);
  if (j >= set.size())
    throw std::runtime_error("training bytes: crossing " + std::to_string(j) + " of a set of " +
                             std::to_string(set.size()));
  Reader{in, pos}(set[static_cast<std::size_t>(j)]);
}

}  // namespace driveby::montecarlo::cluster::wire
