#pragma once
// The triangular sweeps of a skyline factor A = L D L^T (L unit lower) over
// many right-hand sides stored lane-contiguous (entry (i, lane) at
// x[i * lanes + lane]), one pack of lanes at a time.
//
// Why unit L and D apart: the forward sweep's only dependence from one row
// to the next is then a single multiply-add (z_i = b_i - sum_j L_ij z_j with
// z_{i-1} kept in a register, the older terms summed while it is computed),
// and likewise the backward one. With L L^T each row also waits for a
// division-free scale by 1 / L_ii after its sum, which doubled the latency
// that bounds a sweep at 8 lanes.
//
// Internal linkage (see kernels/simd/lanes.hpp): compiled per instruction set.
#include "kernels/simd/lanes.hpp"

#include <cstddef>

namespace driveby::linalg {

/// The arrays of a factor (SkylineCholesky::view()): row i of L holds columns
/// first[i] .. i-1 at lower[start[i] ..]; row i of L^T (column i of L) holds
/// rows i+1 .. last[i] at upper[ustart[i] ..] (zero where row k's envelope
/// starts after i); inv_d[i] = 1 / D_ii.
struct SkylineView {
  int n = 0;
  const int* first = nullptr;
  const std::size_t* start = nullptr;
  const double* lower = nullptr;
  const int* last = nullptr;
  const std::size_t* ustart = nullptr;
  const double* upper = nullptr;
  const double* inv_d = nullptr;
};

namespace {

/// The backward counterpart of sweep_row: z = b - sum_k row[k] z_k over
/// k in (first, last], then - row[first] z_first with z_first just computed.
template <class Pack, bool Fused, class X>
inline Pack sweep_row_reversed(const double* row, int first, int last, const Pack& b, const Pack& just, X&& x) {
  using simd::nmadd;
  using T = simd::Lanes<Pack>;
  Pack t0 = b, t1(0.0);
  int k = first + 1;
  for (; k + 1 <= last; k += 2) {
    t0 = nmadd<Fused>(Pack(row[k]), T::load(x(k)), t0);
    t1 = nmadd<Fused>(Pack(row[k + 1]), T::load(x(k + 1)), t1);
  }
  if (k <= last) t0 = nmadd<Fused>(Pack(row[k]), T::load(x(k)), t0);
  return nmadd<Fused>(Pack(row[first]), just, t0 + t1);
}

/// z_i = b_i - sum_j row[j] z_j over j in [lo, hi) (the older terms, in two
/// chains so that a row's sum is short), then - row[hi] z_hi with z_hi the
/// value just computed (kept in a register): the only dependence on the row
/// before is that last multiply-add.
template <class Pack, bool Fused, class X>
inline Pack sweep_row(const double* row, int lo, int hi, const Pack& b, const Pack& just, X&& x) {
  using simd::nmadd;
  using T = simd::Lanes<Pack>;
  Pack t0 = b, t1(0.0);
  int j = lo;
  for (; j + 1 < hi; j += 2) {
    t0 = nmadd<Fused>(Pack(row[j]), T::load(x(j)), t0);
    t1 = nmadd<Fused>(Pack(row[j + 1]), T::load(x(j + 1)), t1);
  }
  if (j < hi) t0 = nmadd<Fused>(Pack(row[j]), T::load(x(j)), t0);
  return nmadd<Fused>(Pack(row[hi]), just, t0 + t1);
}

/// x <- A^{-1} b for `lanes` right-hand sides (b = x when rhs is null),
/// lanes a multiple of the pack width. Both sweeps run row by row (forward
/// on L, backward on L^T), each lane pack in turn.
template <class Pack, bool Fused>
void ldlt_solve(const SkylineView& f, double* x, std::size_t lanes, const double* rhs = nullptr) {
  using T = simd::Lanes<Pack>;
  const int n = f.n;
  if (!rhs) rhs = x;
  for (std::size_t l0 = 0; l0 < lanes; l0 += T::width) {
    double* xl = x + l0;
    auto X = [&](int i) { return xl + static_cast<std::size_t>(i) * lanes; };
    // Forward: z_i = b_i - sum_{j < i} L_ij z_j.
    Pack prev(0.0);
    for (int i = 0; i < n; ++i) {
      const double* row = f.lower + f.start[i] - f.first[i];  // row[j] = L_ij
      const Pack b = T::load(rhs + l0 + static_cast<std::size_t>(i) * lanes);
      prev = f.first[i] < i ? sweep_row<Pack, Fused>(row, f.first[i], i - 1, b, prev, X) : b;
      T::store(X(i), prev);
    }
    // D^{-1}, then backward: x_i = w_i - sum_{k > i} L_ki x_k.
    for (int i = 0; i < n; ++i) T::store(X(i), T::load(X(i)) * Pack(f.inv_d[i]));
    prev = Pack(0.0);
    for (int i = n - 1; i >= 0; --i) {
      const Pack w = T::load(X(i));
      if (f.last[i] > i) {
        // row[k] = L_ki for k in (i, last]; the k = i + 1 term is `prev`.
        const double* row = f.upper + f.ustart[i] - (i + 1);
        prev = sweep_row_reversed<Pack, Fused>(row, i + 1, f.last[i], w, prev, X);
      } else {
        prev = w;
      }
      T::store(X(i), prev);
    }
  }
}

}  // namespace
}  // namespace driveby::linalg
