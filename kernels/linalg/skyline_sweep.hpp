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

/// z = L^{-1} b over rows [from, n) for NB packs of lanes from lane l0 (z
/// may be b); rows below `from` of z must already hold L^{-1} b.
template <class Pack, bool Fused, int NB>
void forward_packs(const SkylineView& f, double* z, std::size_t lanes, const double* b, std::size_t l0, int from) {
  using T = simd::Lanes<Pack>;
  constexpr std::size_t w = T::width;
  constexpr int K = kSweepWindow;
  auto Z = [&](int q, int i) { return z + l0 + q * w + static_cast<std::size_t>(i) * lanes; };
  auto B = [&](int q, int i) { return b + l0 + q * w + static_cast<std::size_t>(i) * lanes; };
  // Rows whose window reaches before row 0: the same terms one at a time,
  // without the rows that do not exist (their slots and coefficients are
  // zero: skipping t - 0 x 0 changes no bit).
  int i = from;
  for (; i < K && i < f.n; ++i) {
    Pack t[NB];
    for (int q = 0; q < NB; ++q) t[q] = T::load(B(q, i));
    far_terms<Pack, Fused, NB>(f.forward, i, t, Z);
    const double* near = f.forward.near + static_cast<std::size_t>(i) * K;
    for (int k = 0; k < K; ++k)
      if (i - K + k >= 0)
        for (int q = 0; q < NB; ++q) t[q] = simd::nmadd<Fused>(Pack(near[k]), T::load(Z(q, i - K + k)), t[q]);
    for (int q = 0; q < NB; ++q) T::store(Z(q, i), t[q]);
  }
  if (i >= f.n) return;
  // The window as four arrays of NB packs that take turns (four rows per
  // turn of the loop) rather than shifting: GCC 12 kept a shifted window on
  // the stack, so the row-to-row chain went through stores and loads.
  // Before row i the arrays hold z_{i-4} .. z_{i-1}, oldest first.
  static_assert(K == 4, "the window below is written out for four values");
  Pack w0[NB], w1[NB], w2[NB], w3[NB];
  for (int q = 0; q < NB; ++q) {
    w0[q] = T::load(Z(q, i - 4));
    w1[q] = T::load(Z(q, i - 3));
    w2[q] = T::load(Z(q, i - 2));
    w3[q] = T::load(Z(q, i - 1));
  }
  // Row r with the window oldest-first in o0 .. o3; z_r replaces o0.
  auto row = [&](int r, Pack(&o0)[NB], const Pack(&o1)[NB], const Pack(&o2)[NB], const Pack(&o3)[NB])
      __attribute__((always_inline)) {
    Pack t[NB];
    for (int q = 0; q < NB; ++q) t[q] = T::load(B(q, r));
    far_terms<Pack, Fused, NB>(f.forward, r, t, Z);
    const double* near = f.forward.near + static_cast<std::size_t>(r) * K;
    const Pack c0(near[0]), c1(near[1]), c2(near[2]), c3(near[3]);
    for (int q = 0; q < NB; ++q) {
      t[q] = simd::nmadd<Fused>(c0, o0[q], t[q]);
      t[q] = simd::nmadd<Fused>(c1, o1[q], t[q]);
      t[q] = simd::nmadd<Fused>(c2, o2[q], t[q]);
      t[q] = simd::nmadd<Fused>(c3, o3[q], t[q]);
      o0[q] = t[q];
      T::store(Z(q, r), t[q]);
    }
  };
  for (; i + 4 <= f.n; i += 4) {
    row(i, w0, w1, w2, w3);
    row(i + 1, w1, w2, w3, w0);
    row(i + 2, w2, w3, w0, w1);
    row(i + 3, w3, w0, w1, w2);
  }
  if (i < f.n) row(i, w0, w1, w2, w3);
  if (i + 1 < f.n) row(i + 1, w1, w2, w3, w0);
  if (i + 2 < f.n) row(i + 2, w2, w3, w0, w1);
}

/// x = L^{-T} D^{-1} z over rows n-1 down to `to` for NB packs of lanes from
/// lane l0 (x may be z): rows below `to` are left as they are.
template <class Pack, bool Fused, int NB>
void backward_packs(const SkylineView& f, double* x, std::size_t lanes, const double* z, std::size_t l0, int to) {
  using T = simd::Lanes<Pack>;
  constexpr std::size_t w = T::width;
  constexpr int K = kSweepWindow;
  const int n = f.n;
  auto X = [&](int q, int i) { return x + l0 + q * w + static_cast<std::size_t>(i) * lanes; };
  auto Zr = [&](int q, int i) { return z + l0 + q * w + static_cast<std::size_t>(i) * lanes; };
  // The window as in forward_packs, newest first: before row i the arrays
  // hold x_{i+1} .. x_{i+4} (zero past the last row); x_i replaces x_{i+4}.
  static_assert(K == 4, "the window below is written out for four values");
  Pack w0[NB], w1[NB], w2[NB], w3[NB];
  for (int q = 0; q < NB; ++q) w0[q] = w1[q] = w2[q] = w3[q] = Pack(0.0);
  // Row r with the window newest-first in n0 .. n3; x_i replaces n3.
  auto row = [&](int r, const Pack(&n0)[NB], const Pack(&n1)[NB], const Pack(&n2)[NB], Pack(&n3)[NB])
      __attribute__((always_inline)) {
    const int i = n - 1 - r;
    const Pack inv_d(f.inv_d[i]);
    Pack t[NB];
    for (int q = 0; q < NB; ++q) t[q] = T::load(Zr(q, i)) * inv_d;
    const double* near = f.backward.near + static_cast<std::size_t>(r) * K;
    const Pack c1(near[1]), c2(near[2]), c3(near[3]);
    for (int q = 0; q < NB; ++q) {
      t[q] = simd::nmadd<Fused>(c1, n1[q], t[q]);
      t[q] = simd::nmadd<Fused>(c2, n2[q], t[q]);
      t[q] = simd::nmadd<Fused>(c3, n3[q], t[q]);
    }
    far_terms<Pack, Fused, NB>(f.backward, r, t, X);
    const Pack c0(near[0]);
    for (int q = 0; q < NB; ++q) {
      t[q] = simd::nmadd<Fused>(c0, n0[q], t[q]);
      n3[q] = t[q];
      T::store(X(q, i), t[q]);
    }
  };
  const int rows = n - to;
  int r = 0;
  for (; r + 4 <= rows; r += 4) {
    row(r, w0, w1, w2, w3);
    row(r + 1, w3, w0, w1, w2);
    row(r + 2, w2, w3, w0, w1);
    row(r + 3, w1, w2, w3, w0);
  }
  if (r < rows) row(r, w0, w1, w2, w3);
  if (r + 1 < rows) row(r + 1, w3, w0, w1, w2);
  if (r + 2 < rows) row(r + 2, w2, w3, w0, w1);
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
