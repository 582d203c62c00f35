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
/// first[i] .. i-1 at lower[start[i] ..], and inv_d[i] = 1 / D_ii.
struct SkylineView {
  int n = 0;
  const int* first = nullptr;
  const std::size_t* start = nullptr;
  const double* lower = nullptr;
  const double* inv_d = nullptr;
};

namespace {

/// x <- A^{-1} x for `lanes` right-hand sides, lanes a multiple of the pack width.
template <class Pack, bool Fused>
void ldlt_solve(const SkylineView& f, double* x, std::size_t lanes) {
  using T = simd::Lanes<Pack>;
  using simd::nmadd;
  const int n = f.n;
  for (std::size_t l0 = 0; l0 < lanes; l0 += T::width) {
    double* xl = x + l0;
    auto X = [&](int i) { return xl + static_cast<std::size_t>(i) * lanes; };
    // Forward: z_i = b_i - sum_{j < i} L_ij z_j, the j = i - 1 term last.
    Pack prev(0.0);
    for (int i = 0; i < n; ++i) {
      const double* row = f.lower + f.start[i] - f.first[i];  // row[j] = L_ij
      Pack t = T::load(X(i));
      for (int j = f.first[i]; j < i - 1; ++j) t = nmadd<Fused>(Pack(row[j]), T::load(X(j)), t);
      if (f.first[i] < i) t = nmadd<Fused>(Pack(row[i - 1]), prev, t);
      T::store(X(i), t);
      prev = t;
    }
    // D^{-1}, then backward (column by column): x_i final, x_j -= L_ij x_i.
    for (int i = 0; i < n; ++i) T::store(X(i), T::load(X(i)) * Pack(f.inv_d[i]));
    for (int i = n - 1; i >= 0; --i) {
      const Pack xi = T::load(X(i));
      const double* row = f.lower + f.start[i] - f.first[i];
      for (int j = f.first[i]; j < i; ++j) T::store(X(j), nmadd<Fused>(Pack(row[j]), xi, T::load(X(j))));
    }
  }
}

}  // namespace
}  // namespace driveby::linalg
