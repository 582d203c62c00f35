#pragma once
// One list of the members of each struct that crosses the ranks, read by
// both the writer and the reader of its bytes (sample_wire.hpp), so the two
// cannot disagree, and checked against the struct itself at compile time: a
// member added to the struct but not to its list stops the build (see
// lists_every_member). The check counts the members of an aggregate by the
// most initialisers `T{...}` accepts (C++20 aggregate initialisation), a
// count that no change of size or layout can fool.
#include <cstddef>
#include <tuple>
#include <type_traits>
#include <utility>

namespace driveby::montecarlo::cluster {

/// Specialise for each struct that crosses the ranks, listing every member
/// in declaration order (the order of the bytes):
///   template <> struct FieldList<S> { static constexpr auto members = std::tuple{&S::a, &S::b}; };
template <class T>
struct FieldList;

namespace detail {

/// Converts to any member type; never evaluated (no definition).
struct AnyMember {
  template <class U>
  operator U() const;
};
template <std::size_t>
using any_member = AnyMember;

template <class T, std::size_t... I>
constexpr bool brace_initialisable(std::index_sequence<I...>) {
  return requires { T{any_member<I>{}...}; };
}

template <class A, class B>
constexpr bool same_member(A a, B b) {
  if constexpr (std::is_same_v<A, B>)
    return a == b;
  else
    return false;
}
template <class T, std::size_t I, std::size_t... J>
constexpr bool listed_once(std::index_sequence<J...>) {
  return (... && (I == J || !same_member(std::get<I>(FieldList<T>::members), std::get<J>(FieldList<T>::members))));
}
template <class T, std::size_t... I>
constexpr bool each_listed_once(std::index_sequence<I...> all) {
  return (... && listed_once<T, I>(all));
}

}  // namespace detail

/// The members of aggregate T. Every member counts once, provided none is a
/// C array (brace elision would count its elements: use std::array there).
template <class T, std::size_t N = 0>
constexpr std::size_t member_count() {
  static_assert(std::is_aggregate_v<T>, "member_count: T must be an aggregate");
  if constexpr (detail::brace_initialisable<T>(std::make_index_sequence<N + 1>{}))
    return member_count<T, N + 1>();
  else
    return N;
}

/// Whether FieldList<T> names every member of T exactly once.
template <class T>
constexpr bool lists_every_member() {
  constexpr std::size_t n = std::tuple_size_v<std::remove_cvref_t<decltype(FieldList<T>::members)>>;
  return n == member_count<T>() && detail::each_listed_once<T>(std::make_index_sequence<n>{});
}

/// Calls f(member) for each member of obj (a T or a const T) in the order of
/// FieldList<T>.
template <class S, class F>
void for_each_member(S& obj, F&& f) {
  std::apply([&](auto... member) { (f(obj.*member), ...); }, FieldList<std::remove_const_t<S>>::members);
}

}  // namespace driveby::montecarlo::cluster
