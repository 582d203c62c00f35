#pragma once
// The triangular sweeps of a skyline factor A = L D L^T (L unit lower) over
// many right-hand sides stored lane-contiguous (entry (i, lane) at
// x[i * lanes + lane]), one pack of lanes at a time.
//
// Why unit L and D apart, L^T kept by rows, a register window and two packs
// at a time: the rows are short (3.5 entries on average), so a sweep is
// bound by the chain from one row to the next, not by its flops. With unit L
// and the newest values of the solution kept in registers, a row depends on
// the rows just before it through multiply-adds only (a value that went
// through a store and a load costs the chain the store-to-load latency); L^T
// by rows gives the backward sweep the same form; and two independent packs
// of lanes in one pass fill the time one chain leaves idle
// (docs/performance.md).
//
// Internal linkage (see kernels/simd/lanes.hpp): compiled per instruction set.
#include "kernels/linalg/skyline_view.hpp"
#include "kernels/simd/lanes.hpp"

#include <cstddef>
#include <type_traits>
#include <utility>

namespace driveby::linalg {

namespace {

/// t -= sum over one row's far columns of value * x(q, col), in the stored
/// order, for NB packs.
template <class Pack, bool Fused, int NB, class X>
[[gnu::always_inline]] inline void far_terms(const WindowedRows& w, int r, Pack (&t)[NB], X&& x) {
  using T = simd::Lanes<Pack>;
  for (int e = w.far_start[r]; e < w.far_start[r + 1]; ++e) {
    const Pack l(w.far_value[e]);
    const int j = w.far_col[e];
    for (int q = 0; q < NB; ++q) t[q] = simd::nmadd<Fused>(l, T::load(x(q, j)), t[q]);
  }
}

// The sweeps run row by row (forward on L, backward on L^T), the
// kSweepWindow newest values of the solution in registers (WindowedRows): a
// row waits on the one before through a multiply-add only, never through a
// store and a load, and rows of up to kSweepWindow entries take no branch.
// D^{-1} is applied as the backward sweep reads a row. The padded slots add
// exact zeros, and the order of summation is that of plain row-by-row
// sweeps, so a row's value does not depend on where a sweep starts or stops.
//
// That order is oldest first in both sweeps: a row sums its terms from the
// column farthest from the diagonal to the nearest, so that the value just
// finished enters through the last multiply-add only, the one before it
// through the last two, and so on: one multiply-add's latency per row. (The
// backward sweep used to sum from the second-nearest column outwards and the
// nearest last; its chain then ran through the row's whole window of
// multiply-adds every two rows, 1.6 times as slow at one pack.)

/// z = L^{-1} b over rows [from, n) for NB packs of lanes from lane l0 (z
/// may be b); rows below `from` of z must already hold L^{-1} b.
template <class Pack, bool Fused, int NB>
void forward_packs(const SkylineView& f, double* z, std::size_t lanes, const double* b, std::size_t l0, int from) {
  using T = simd::Lanes<Pack>;
  constexpr std::size_t w = T::width;
  constexpr int K = kSweepWindow;
  // The rows' arrays by value: the packs' stores may alias anything (vector
  // types), so read through f the compiler would load them again every row.
  const WindowedRows row_terms = f.forward;
  const int n = f.n;
  auto Z = [&](int q, int i) { return z + l0 + q * w + static_cast<std::size_t>(i) * lanes; };
  auto B = [&](int q, int i) { return b + l0 + q * w + static_cast<std::size_t>(i) * lanes; };
  // Rows whose window reaches before row 0: the same terms one at a time,
  // without the rows that do not exist (their slots and coefficients are
  // zero: skipping t - 0 x 0 changes no bit).
  int i = from;
  for (; i < K && i < n; ++i) {
    Pack t[NB];
    for (int q = 0; q < NB; ++q) t[q] = T::load(B(q, i));
    far_terms<Pack, Fused, NB>(row_terms, i, t, Z);
    const double* near = row_terms.near + static_cast<std::size_t>(i) * K;
    for (int k = 0; k < K; ++k)
      if (i - K + k >= 0)
        for (int q = 0; q < NB; ++q) t[q] = simd::nmadd<Fused>(Pack(near[k]), T::load(Z(q, i - K + k)), t[q]);
    for (int q = 0; q < NB; ++q) T::store(Z(q, i), t[q]);
  }
  if (i >= n) return;
  // The window as K slots of NB packs that take turns rather than shift (K
  // rows per turn of the loop, so every slot index is a constant): GCC 12
  // kept a shifted window on the stack, and the row-to-row chain then went
  // through stores and loads. At turn position s, slot (s + k) % K holds
  // z_{i-K+k}; z_i replaces the oldest, slot s.
  Pack win[K][NB];
  for (int k = 0; k < K; ++k)
    for (int q = 0; q < NB; ++q) win[k][q] = T::load(Z(q, i - K + k));
  auto row = [&](int r, auto s) __attribute__((always_inline)) {
    Pack t[NB];
    for (int q = 0; q < NB; ++q) t[q] = T::load(B(q, r));
    far_terms<Pack, Fused, NB>(row_terms, r, t, Z);
    const double* near = row_terms.near + static_cast<std::size_t>(r) * K;
    [&]<int... k>(std::integer_sequence<int, k...>) __attribute__((always_inline)) {
      ((void)[&] {
        const Pack c(near[k]);
        for (int q = 0; q < NB; ++q) t[q] = simd::nmadd<Fused>(c, win[(s() + k) % K][q], t[q]);
      }(), ...);
    }(std::make_integer_sequence<int, K>{});
    for (int q = 0; q < NB; ++q) {
      win[s()][q] = t[q];
      T::store(Z(q, r), t[q]);
    }
  };
  auto turn = [&](int r0, int count) __attribute__((always_inline)) {
    [&]<int... s>(std::integer_sequence<int, s...>) __attribute__((always_inline)) {
      ((s < count ? row(r0 + s, std::integral_constant<int, s>{}) : void()), ...);
    }(std::make_integer_sequence<int, K>{});
  };
  for (; i + K <= n; i += K) turn(i, K);
  if (i < n) turn(i, n - i);
}

/// x = L^{-T} D^{-1} z over rows n-1 down to `to` for NB packs of lanes from
/// lane l0 (x may be z): rows below `to` are left as they are.
template <class Pack, bool Fused, int NB>
void backward_packs(const SkylineView& f, double* x, std::size_t lanes, const double* z, std::size_t l0, int to) {
  using T = simd::Lanes<Pack>;
  constexpr std::size_t w = T::width;
  constexpr int K = kSweepWindow;
  const int n = f.n;
  const WindowedRows row_terms = f.backward;  // by value, as in forward_packs
  const double* const inv_d_of = f.inv_d;
  auto X = [&](int q, int i) { return x + l0 + q * w + static_cast<std::size_t>(i) * lanes; };
  auto Zr = [&](int q, int i) { return z + l0 + q * w + static_cast<std::size_t>(i) * lanes; };
  // The window as in forward_packs, turning the other way: at turn position
  // s, slot (K - s + k) % K holds x_{i+1+k} (zero past the last row), and
  // x_i replaces the oldest, x_{i+K} (k = K - 1).
  Pack win[K][NB];
  for (int k = 0; k < K; ++k)
    for (int q = 0; q < NB; ++q) win[k][q] = Pack(0.0);
  auto row = [&](int r, auto s) __attribute__((always_inline)) {
    constexpr auto slot = [](int k) { return (2 * kSweepWindow - decltype(s)::value + k) % kSweepWindow; };
    const int i = n - 1 - r;
    const Pack inv_d(inv_d_of[i]);
    Pack t[NB];
    for (int q = 0; q < NB; ++q) t[q] = T::load(Zr(q, i)) * inv_d;
    far_terms<Pack, Fused, NB>(row_terms, r, t, X);
    const double* near = row_terms.near + static_cast<std::size_t>(r) * K;
    [&]<int... k>(std::integer_sequence<int, k...>) __attribute__((always_inline)) {
      ((void)[&] {
        const Pack c(near[K - 1 - k]);
        for (int q = 0; q < NB; ++q) t[q] = simd::nmadd<Fused>(c, win[slot(K - 1 - k)][q], t[q]);
      }(), ...);
    }(std::make_integer_sequence<int, K - 1>{});
    const Pack c0(near[0]);
    for (int q = 0; q < NB; ++q) {
      t[q] = simd::nmadd<Fused>(c0, win[slot(0)][q], t[q]);
      win[slot(K - 1)][q] = t[q];
      T::store(X(q, i), t[q]);
    }
  };
  auto turn = [&](int r0, int count) __attribute__((always_inline)) {
    [&]<int... s>(std::integer_sequence<int, s...>) __attribute__((always_inline)) {
      ((s < count ? row(r0 + s, std::integral_constant<int, s>{}) : void()), ...);
    }(std::make_integer_sequence<int, K>{});
  };
  const int rows = n - to;
  int r = 0;
  for (; r + K <= rows; r += K) turn(r, K);
  if (r < rows) turn(r, rows - r);
}

/// run(NB, l0) over all lanes (a multiple of the pack width): two packs at
/// a time (independent chains), then one; NB a std::integral_constant.
template <class Pack, class Run>
void in_pack_pairs(std::size_t lanes, Run&& run) {
  constexpr std::size_t w = simd::Lanes<Pack>::width;
  std::size_t l0 = 0;
  for (; l0 + 2 * w <= lanes; l0 += 2 * w) run(std::integral_constant<int, 2>{}, l0);
  for (; l0 < lanes; l0 += w) run(std::integral_constant<int, 1>{}, l0);
}

/// The sweeps over all lanes.
template <class Pack, bool Fused>
void forward(const SkylineView& f, double* z, std::size_t lanes, const double* b, int from = 0) {
  in_pack_pairs<Pack>(lanes, [&](auto nb, std::size_t l0) { forward_packs<Pack, Fused, nb()>(f, z, lanes, b, l0, from); });
}
template <class Pack, bool Fused>
void backward(const SkylineView& f, double* x, std::size_t lanes, const double* z, int to = 0) {
  in_pack_pairs<Pack>(lanes, [&](auto nb, std::size_t l0) { backward_packs<Pack, Fused, nb()>(f, x, lanes, z, l0, to); });
}

/// x <- A^{-1} b for `lanes` right-hand sides (b = x when rhs is null),
/// lanes a multiple of the pack width.
template <class Pack, bool Fused>
void ldlt_solve(const SkylineView& f, double* x, std::size_t lanes, const double* rhs = nullptr) {
  forward<Pack, Fused>(f, x, lanes, rhs ? rhs : x);
  backward<Pack, Fused>(f, x, lanes, x);
}

}  // namespace
}  // namespace driveby::linalg
