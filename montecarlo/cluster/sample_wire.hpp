#pragma once
// Finished samples as bytes, for sending them between the ranks of an MPI
// study (montecarlo/cluster/study_mpi.hpp): every field of montecarlo::SampleResult, its
// draw and its assessments, numbers as their exact bits, so a sample read
// back commits the same CSV bytes as the one computed. Both ends run the same
// driveby build on the same architecture (the ranks check it at start), so
// the layout is the host's: no byte swapping, no versioning.
#include "montecarlo/engine.hpp"

#include <cstdint>
#include <cstring>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace driveby::montecarlo::cluster::wire {

/// Appends the samples (a count, then each sample) to `out`.
void append_samples(std::string& out, std::span<const montecarlo::SampleResult> samples);

/// The samples of append_samples, read from `in` at `pos` (advanced past
/// them). Throws std::runtime_error on truncated or malformed bytes.
std::vector<montecarlo::SampleResult> read_samples(std::string_view in, std::size_t& pos);

/// Appends training crossing j (its index, then its fields) to `out`.
void append_training(std::string& out, std::uint64_t j, const montecarlo::TrainingCrossing& t);
/// Reads one training crossing of append_training into `set` at its index;
/// throws std::runtime_error on malformed bytes or an index past the set.
void read_training(std::string_view in, std::size_t& pos, std::vector<montecarlo::TrainingCrossing>& set);

/// Fixed-size values (integers, doubles) as their bytes: for the message
/// headers that travel with the samples.
template <class T>
void append_value(std::string& out, const T& v) {
  static_assert(std::is_trivially_copyable_v<T>);
  out.append(reinterpret_cast<const char*>(&v), sizeof v);
}
/// Reads one value written by append_value; throws std::runtime_error past the end.
template <class T>
T read_value(std::string_view in, std::size_t& pos) {
  static_assert(std::is_trivially_copyable_v<T>);
  if (sizeof(T) > in.size() - pos) throw std::runtime_error("sample bytes: truncated message header");
  T v;
  std::memcpy(&v, in.data() + pos, sizeof v);
  pos += sizeof v;
  return v;
}

}  // namespace driveby::montecarlo::cluster::wire
