#pragma once
// The triangular sweeps of a skyline factor A = L D L^T (L unit lower) over
// many right-hand sides stored lane-contiguous (entry (i, lane) at
// x[i * lanes + lane]), one pack of lanes at a time.
//
// Why unit L and D apart, L^T kept by rows, and two packs at a time: the
// rows are short (3.5 entries on average), so a sweep is bound by the chain
// from one row to the next, not by its flops. With unit L the forward
// sweep's only dependence on the row before is one multiply-add (z_{i-1}
// kept in a register, the older terms summed while it is computed); the
// backward sweep on L^T by rows is the same, where by columns it went
// through a store and a load per row; and two independent packs of lanes
// in one pass fill the time one chain leaves idle (1.4x per lane at 16 lanes
// against 8, docs/performance.md).
//
// Internal linkage (see kernels/simd/lanes.hpp): compiled per instruction set.
#include "kernels/linalg/skyline_view.hpp"
#include "kernels/simd/lanes.hpp"

#include <cstddef>

namespace driveby::linalg {

namespace {

/// z = b - sum_j row[j] x_j over j in [lo, hi), then - row[last] z_last with
/// z_last the value just computed (kept in a register): the only dependence
/// on the row before is that last multiply-add. For NB packs of lanes at
/// once (NB independent chains hide each other's latency); pack q's x_j at
/// x(q, j). Ascending j (forward sweep) or descending (backward).
template <class Pack, bool Fused, int NB, class X>
inline void sweep_row(const double* row, int lo, int hi, int last, const Pack* b, Pack* just, X&& x) {
  using simd::nmadd;
  using T = simd::Lanes<Pack>;
  Pack t[NB];
  for (int q = 0; q < NB; ++q) t[q] = b[q];
  for (int j = lo; j < hi; ++j) {
    const Pack l(row[j]);
    for (int q = 0; q < NB; ++q) t[q] = nmadd<Fused>(l, T::load(x(q, j)), t[q]);
  }
  const Pack l(row[last]);
  for (int q = 0; q < NB; ++q) just[q] = nmadd<Fused>(l, just[q], t[q]);
}

/// x <- A^{-1} b for `lanes` right-hand sides (b = x when rhs is null), for
/// NB packs of lanes at a time from lane l0. Both sweeps run row by row
/// (forward on L, backward on L^T).
template <class Pack, bool Fused, int NB>
void ldlt_solve_packs(const SkylineView& f, double* x, std::size_t lanes, const double* rhs, std::size_t l0) {
  using T = simd::Lanes<Pack>;
  constexpr std::size_t w = T::width;
  const int n = f.n;
  auto X = [&](int q, int i) { return x + l0 + q * w + static_cast<std::size_t>(i) * lanes; };
  auto B = [&](int q, int i) { return rhs + l0 + q * w + static_cast<std::size_t>(i) * lanes; };
  // Forward: z_i = b_i - sum_{j < i} L_ij z_j.
  Pack prev[NB], b[NB];
  for (int q = 0; q < NB; ++q) prev[q] = Pack(0.0);
  for (int i = 0; i < n; ++i) {
    for (int q = 0; q < NB; ++q) b[q] = T::load(B(q, i));
    if (f.first[i] < i) {
      const double* row = f.lower + f.start[i] - f.first[i];  // row[j] = L_ij
      sweep_row<Pack, Fused, NB>(row, f.first[i], i - 1, i - 1, b, prev, X);
    } else {
      for (int q = 0; q < NB; ++q) prev[q] = b[q];
    }
    for (int q = 0; q < NB; ++q) T::store(X(q, i), prev[q]);
  }
  // D^{-1}, then backward: x_i = w_i - sum_{k > i} L_ki x_k.
  for (int i = 0; i < n; ++i)
    for (int q = 0; q < NB; ++q) T::store(X(q, i), T::load(X(q, i)) * Pack(f.inv_d[i]));
  for (int q = 0; q < NB; ++q) prev[q] = Pack(0.0);
  for (int i = n - 1; i >= 0; --i) {
    for (int q = 0; q < NB; ++q) b[q] = T::load(X(q, i));
    if (f.last[i] > i) {
      // row[k] = L_ki for k in (i, last]; the k = i + 1 term is `prev`.
      const double* row = f.upper + f.ustart[i] - (i + 1);
      sweep_row<Pack, Fused, NB>(row, i + 2, f.last[i] + 1, i + 1, b, prev, X);
    } else {
      for (int q = 0; q < NB; ++q) prev[q] = b[q];
    }
    for (int q = 0; q < NB; ++q) T::store(X(q, i), prev[q]);
  }
}

/// x <- A^{-1} b for `lanes` right-hand sides (b = x when rhs is null),
/// lanes a multiple of the pack width: two packs at a time, then one.
template <class Pack, bool Fused>
void ldlt_solve(const SkylineView& f, double* x, std::size_t lanes, const double* rhs = nullptr) {
  constexpr std::size_t w = simd::Lanes<Pack>::width;
  if (!rhs) rhs = x;
  std::size_t l0 = 0;
  for (; l0 + 2 * w <= lanes; l0 += 2 * w) ldlt_solve_packs<Pack, Fused, 2>(f, x, lanes, rhs, l0);
  for (; l0 < lanes; l0 += w) ldlt_solve_packs<Pack, Fused, 1>(f, x, lanes, rhs, l0);
}

}  // namespace
}  // namespace driveby::linalg
