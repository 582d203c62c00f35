#pragma once
// Finished samples as bytes, for sending them between the ranks of an MPI
// study (montecarlo/cluster/study_mpi.hpp): every member of each struct that
// crosses the ranks, in the order of its FieldList (field_list.hpp; the
// build stops when a member is missing from it), numbers as their exact
// bits, so a sample read back commits the same CSV bytes as the one
// computed. Both ends run the same driveby build on the same architecture
// (the ranks check it at start), so the layout is the host's: no byte
// swapping, no versioning.
#include "montecarlo/cluster/field_list.hpp"
#include "montecarlo/engine.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace driveby::montecarlo {
namespace cluster {

// The engine's structs that cross the ranks. SampleDraw travels as its bytes
// (it is trivially copyable: every member is a plain value).
template <>
struct FieldList<AssessmentResult> {
  static constexpr auto members =
      std::tuple{&AssessmentResult::variant, &AssessmentResult::crossings, &AssessmentResult::ok,
                 &AssessmentResult::message, &AssessmentResult::di,        &AssessmentResult::position,
                 &AssessmentResult::scores};
};
template <>
struct FieldList<SampleResult> {
  static constexpr auto members =
      std::tuple{&SampleResult::index,    &SampleResult::draw,   &SampleResult::ok,
                 &SampleResult::message,  &SampleResult::di,     &SampleResult::position,
                 &SampleResult::scores,   &SampleResult::assessments, &SampleResult::crossing_mfcc,
                 &SampleResult::crossing_windows};
};
template <>
struct FieldList<TrainingCrossing> {
  static constexpr auto members = std::tuple{&TrainingCrossing::ok, &TrainingCrossing::message,
                                             &TrainingCrossing::mfcc_or_energies, &TrainingCrossing::window};
};
static_assert(lists_every_member<AssessmentResult>(),
              "montecarlo::AssessmentResult has a member that FieldList<AssessmentResult> "
              "(montecarlo/cluster/sample_wire.hpp) does not list: add it there, or it does not cross the ranks");
static_assert(lists_every_member<SampleResult>(),
              "montecarlo::SampleResult has a member that FieldList<SampleResult> "
              "(montecarlo/cluster/sample_wire.hpp) does not list: add it there, or it does not cross the ranks");
static_assert(lists_every_member<TrainingCrossing>(),
              "montecarlo::TrainingCrossing has a member that FieldList<TrainingCrossing> "
              "(montecarlo/cluster/sample_wire.hpp) does not list: add it there, or it does not cross the ranks");
static_assert(std::is_trivially_copyable_v<SampleDraw>);

namespace wire {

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

namespace detail {
template <class T>
struct is_vector : std::false_type {};
template <class T>
struct is_vector<std::vector<T>> : std::true_type {};
template <class T>
concept Listed = requires { FieldList<T>::members; };
template <class T>
concept Bytes = std::is_trivially_copyable_v<T> && !std::is_same_v<T, bool> && !Listed<T>;
template <class P>
struct member_type;
template <class C, class U>
struct member_type<U C::*> {
  using type = U;
};

/// The fewest bytes a T takes on the wire: a bound on the count of Ts a
/// message can hold, checked before anything is allocated.
template <class T>
constexpr std::size_t least_bytes() {
  if constexpr (std::is_same_v<T, bool>)
    return 1;
  else if constexpr (Listed<T>)
    return std::apply([](auto... m) { return (std::size_t{0} + ... + least_bytes<typename member_type<decltype(m)>::type>()); },
                      FieldList<T>::members);
  else if constexpr (std::is_same_v<T, Eigen::MatrixXd>)
    return 2 * sizeof(std::uint64_t);
  else if constexpr (std::is_same_v<T, std::string> || is_vector<T>::value)
    return sizeof(std::uint64_t);
  else
    return sizeof(T);
}
}  // namespace detail

/// Appends v: a listed struct member by member; a bool as one byte; a
/// string, a vector or a matrix as its count (rows and columns) and then its
/// elements; any other plain value as its bytes.
template <class T>
void append(std::string& out, const T& v) {
  if constexpr (std::is_same_v<T, bool>) {
    append_value<std::uint8_t>(out, v);
  } else if constexpr (detail::Listed<T>) {
    for_each_member(v, [&](const auto& m) { append(out, m); });
  } else if constexpr (std::is_same_v<T, std::string>) {
    append_value<std::uint64_t>(out, v.size());
    out.append(v);
  } else if constexpr (std::is_same_v<T, Eigen::MatrixXd>) {
    append_value<std::uint64_t>(out, static_cast<std::uint64_t>(v.rows()));
    append_value<std::uint64_t>(out, static_cast<std::uint64_t>(v.cols()));
    out.append(reinterpret_cast<const char*>(v.data()), static_cast<std::size_t>(v.size()) * sizeof(double));
  } else if constexpr (detail::is_vector<T>::value) {
    using E = typename T::value_type;
    append_value<std::uint64_t>(out, v.size());
    if constexpr (detail::Bytes<E>)
      out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(E));
    else
      for (const E& x : v) append(out, x);
  } else {
    static_assert(detail::Bytes<T>, "sample wire: no byte form for this member type (add one to append and Reader)");
    append_value(out, v);
  }
}

/// Reads what append wrote, from `in` at `pos` (advanced past it). Throws
/// std::runtime_error on truncated or malformed bytes, before allocating
/// for a count the rest of the message cannot hold.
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
  /// A count of elements of at least `size` bytes each that the rest of the message can hold.
  std::size_t count(std::size_t size) {
    const auto n = read_value<std::uint64_t>(in, pos);
    if (n > (in.size() - pos) / std::max<std::size_t>(size, 1))
      throw std::runtime_error("sample bytes: a count of " + std::to_string(n) + " runs past the message");
    return static_cast<std::size_t>(n);
  }
  template <class T>
  void operator()(T& v) {
    if constexpr (std::is_same_v<T, bool>) {
      v = read_value<std::uint8_t>(in, pos) != 0;
    } else if constexpr (detail::Listed<T>) {
      for_each_member(v, *this);
    } else if constexpr (std::is_same_v<T, std::string>) {
      const std::size_t n = count(1);
      v.assign(take(n), n);
    } else if constexpr (std::is_same_v<T, Eigen::MatrixXd>) {
      const auto rows = read_value<std::uint64_t>(in, pos), cols = read_value<std::uint64_t>(in, pos);
      if (cols != 0 && rows > (in.size() - pos) / sizeof(double) / cols)
        throw std::runtime_error("sample bytes: a " + std::to_string(rows) + " x " + std::to_string(cols) +
                                 " feature matrix runs past the message");
      v.resize(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
      const auto bytes = static_cast<std::size_t>(v.size()) * sizeof(double);
      if (bytes > 0) std::memcpy(v.data(), take(bytes), bytes);
    } else if constexpr (detail::is_vector<T>::value) {
      using E = typename T::value_type;
      v.resize(count(detail::least_bytes<E>()));
      if constexpr (detail::Bytes<E>) {
        if (!v.empty()) std::memcpy(v.data(), take(v.size() * sizeof(E)), v.size() * sizeof(E));
      } else {
        for (E& x : v) (*this)(x);
      }
    } else {
      static_assert(detail::Bytes<T>, "sample wire: no byte form for this member type (add one to append and Reader)");
      v = read_value<T>(in, pos);
    }
  }
};

/// One value of append, read back.
template <class T>
T read(std::string_view in, std::size_t& pos) {
  T v{};
  Reader{in, pos}(v);
  return v;
}

/// Appends the samples (a count, then each sample) to `out`.
void append_samples(std::string& out, std::span<const SampleResult> samples);

/// The samples of append_samples, read from `in` at `pos` (advanced past
/// them). Throws std::runtime_error on truncated or malformed bytes.
std::vector<SampleResult> read_samples(std::string_view in, std::size_t& pos);

/// Appends training crossing j (its index, then its fields) to `out`.
void append_training(std::string& out, std::uint64_t j, const TrainingCrossing& t);
/// Reads one training crossing of append_training into `set` at its index;
/// throws std::runtime_error on malformed bytes or an index past the set.
void read_training(std::string_view in, std::size_t& pos, std::vector<TrainingCrossing>& set);

}  // namespace wire
}  // namespace cluster
}  // namespace driveby::montecarlo
