// The fast solver's time loop for one instruction set. It stays whole (over
// ~600 lines): it is all that runs per set, one translation unit compiled
// three times; split into .cpp files, its parts would be out-of-line calls
// across units inside the step (and symbols per set, which
// Layering.LaneKernelsShareNoSymbols watches), split into headers included
// here only, still this one unit; what it shares with the one-lane step is
// lane_stages.hpp already, the rest (below) is this kernel's own.
//
// Compiled once per set (kernels/CMakeLists.txt: DRIVEBY_LANE_ISA = sse2 |
// avx2 | avx512, each with its -march), into namespaces of those names; the
// portable code picks one at run time (fast_solver_dispatch.cpp).
//
// Every lane's part of a step runs as packs over lanes, lane innermost: the
// wheels' positions, shape functions and moving terms, the vehicle's dense
// algebra, the capacitance of the low-rank update over the columns some lane
// of the pack couples (built, factorised and solved for all lanes of a pack
// at once), the corrector. Only lookups stay per lane: each lane's profile
// nodes and its contact element's DOFs and rows of P (scalar loads).
//
// The step's leaf stages (the vehicle, the wheels' terms, the damage
// columns, the capacitance and its LU, Woodbury, the vehicle's corrector) are
// the templates of lane_stages.hpp, instantiated here with Block<Pack> (a
// pack of lanes, or one double) and by the portable one-lane step
// (lane_step.hpp, which the GPU runs) with one lane: one source for both.
// Written here alone: the structure-wide loops shaped by the packs' loads
// (the mat-vec by slices of rows, the sweeps, the correctors), the packed
// kinematics, the columns a block couples and the P blocks kept per block.
//
// The capacitance is factorised without pivoting, so that every lane of a
// pack follows the same operations: it is I + V^T A^{-1} U with U, V the
// wheels' mass-dominated couplings, close to I + (positive definite), and a
// zero or non-finite pivot fails the lane rather than the batch.
#include "kernels/vtbi/fast_solver_lanes.hpp"

#include "kernels/linalg/skyline_sweep.hpp"
#include "kernels/simd/lanes.hpp"
#include "kernels/vtbi/lane_stages.hpp"

#include <xsimd/xsimd.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>

#ifndef DRIVEBY_LANE_ISA
#error "compile with DRIVEBY_LANE_ISA=sse2|avx2|avx512 (kernels/CMakeLists.txt)"
#endif

namespace driveby::vtbi::lanes::DRIVEBY_LANE_ISA {
namespace {

using simd::Lanes;
using simd::madd;
using simd::nmadd;

#if defined(__AVX512F__)
using WidePack = xsimd::batch<double, xsimd::avx512f>;
constexpr bool kFused = true;
#elif defined(__AVX2__) && defined(__FMA__)
using WidePack = xsimd::batch<double, xsimd::fma3<xsimd::avx2>>;
constexpr bool kFused = true;
#elif XSIMD_WITH_SSE2
using WidePack = xsimd::batch<double, xsimd::sse2>;
constexpr bool kFused = false;
#else
using WidePack = double;
constexpr bool kFused = false;
#endif

constexpr std::size_t kWide = Lanes<WidePack>::width;

/// What one pack of lanes keeps from the coupling to the corrector, in the
/// scratch of LaneBatch-independent size per lane (item-major, w lanes each).
struct BlockLayout {
  // doubles
  std::size_t xi, r, dr, ddr, mask, uw, vw, bw, kappa, cap, ymat, g_terms, inv_piv, s, t, yb, pv, qv, rv, z, fv, beam,
      p_blocks, doubles;
  // indices
  std::size_t idx, prow, active, slot, where, p_where, moved, g_rows, indices;

  /// Column pairs c1 <= c2 of R columns, numbered row by row.
  static std::size_t pairs(int R) { return static_cast<std::size_t>(R) * (R + 1) / 2; }
  static std::size_t pair(int R, int c1, int c2) {
    return static_cast<std::size_t>(c1) * (2 * R - c1 + 1) / 2 + static_cast<std::size_t>(c2 - c1);
  }

  BlockLayout(int W, int R, int nv) {
    std::size_t o = 0;
    auto take = [&](std::size_t n) {
      const std::size_t at = o;
      o += n;
      return at;
    };
    xi = take(W), r = take(W), dr = take(W), ddr = take(W), mask = take(4 * W);
    uw = take(4 * R), vw = take(4 * R), bw = take(4 * R), kappa = take(R);
    cap = take(static_cast<std::size_t>(R) * R), ymat = take(static_cast<std::size_t>(R) * R), g_terms = take(W), inv_piv = take(R), s = take(R), t = take(R), yb = take(W);
    pv = take(nv), qv = take(nv), rv = take(nv), z = take(nv), fv = take(W), beam = take(W);
    p_blocks = take(16 * pairs(R));
    doubles = o;
    o = 0;
    idx = take(4 * R), prow = take(4 * R), active = take(R + 1), slot = take(R);
    where = take(R), p_where = take(2 * pairs(R)), moved = take(R), g_rows = take(W);
    indices = o;
  }
};

/// One pack of lanes starting at lane l0, as a block of lanes of the shared
/// stages (kernels/vtbi/lane_stages.hpp: the operations listed there): views
/// into the scratch, the lanes' slice of the problem's per-lane arrays, the
/// columns some lane of the block couples.
template <class PackT>
struct Block {
  using Pack = PackT;
  using T = Lanes<Pack>;
  static constexpr std::size_t w = T::width;
  std::size_t l0 = 0;
  double* d = nullptr;         // doubles of this block
  std::int64_t* i = nullptr;   // indices of this block
  const BlockLayout* at = nullptr;
  std::size_t Lp = 0, ns = 0;  // the problem's lanes and structure DOFs
  int* failed = nullptr;       // the block's lanes' failure flags

  static Pack madd(const Pack& a, const Pack& b, const Pack& c) { return simd::madd<kFused>(a, b, c); }
  static Pack nmadd(const Pack& a, const Pack& b, const Pack& c) { return simd::nmadd<kFused>(a, b, c); }

  /// Items of a scratch field, w lanes each, through a local pointer.
  struct Items {
    double* base;
    Pack get(std::size_t k) const { return T::load(base + k * w); }
    void set(std::size_t k, const Pack& v) const { T::store(base + k * w, v); }
  };
  /// An index field's items, one value for the block (its first lane's).
  struct IndexItems {
    std::int64_t* base;
    std::int64_t get(std::size_t k) const { return base[k * w]; }
    void set(std::size_t k, std::size_t v) const { base[k * w] = static_cast<std::int64_t>(v); }
  };
  /// The columns some lane of the block couples (mark_coupled_columns), in
  /// order, and each column's place among them (-1: none).
  struct Columns {
    const std::int64_t* active;  // item 1 of the active field
    const std::int64_t* slots;
    int n;
    int count() const { return n; }
    int column(int s) const { return static_cast<int>(active[static_cast<std::size_t>(s) * w]); }
    int slot(int c) const { return static_cast<int>(slots[static_cast<std::size_t>(c) * w]); }
  };

  const BlockLayout& layout() const { return *at; }
  double* D(std::size_t field, std::size_t item) const { return d + (field + item) * w; }
  std::int64_t* I(std::size_t field, std::size_t item) const { return i + (field + item) * w; }
  Pack get(std::size_t field, std::size_t item) const { return T::load(D(field, item)); }
  void set(std::size_t field, std::size_t item, const Pack& v) const { T::store(D(field, item), v); }
  Items items(std::size_t field) const { return {D(field, 0)}; }
  IndexItems index_items(std::size_t field) const { return {I(field, 0)}; }
  Pack in(const std::vector<double>& x, std::size_t item) const { return T::load(x.data() + item * Lp + l0); }
  void put(std::vector<double>& x, std::size_t item, const Pack& v) const { T::store(x.data() + item * Lp + l0, v); }
  Pack gather(const double* x, std::size_t k) const { return T::gather(x, I(at->idx, k)); }
  void scatter(double* x, std::size_t k, const Pack& v) const { T::scatter(x, I(at->idx, k), v); }
  int active_count() const { return static_cast<int>(I(at->active, 0)[0]); }
  int slot(int c) const { return static_cast<int>(I(at->slot, static_cast<std::size_t>(c))[0]); }
  bool coupled(int c) const { return slot(c) >= 0; }
  Columns columns() const { return {I(at->active, 1), I(at->slot, 0), active_count()}; }
  Pack usable_pivot(const Pack& piv) const {
    alignas(64) double pv[w];
    T::store(pv, piv);
    for (std::size_t q = 0; q < w; ++q)
      if (!(std::isfinite(pv[q]) && pv[q] != 0.0)) {
        failed[q] = 1;
        pv[q] = 1.0;
      }
    return T::load(pv);
  }
  void clear_zero_row(double* x) const {
    for (std::size_t k = 0; k < w; ++k) x[ns * Lp + l0 + k] = 0.0;
  }
};

/// Per-lane data of LaneBatch (item-major, Lp lanes each) for this block's lanes.
template <class Pack>
Pack lane_load(const std::vector<double>& x, std::size_t item, std::size_t Lp, std::size_t l0) {
  return Lanes<Pack>::load(x.data() + item * Lp + l0);
}

/// Newmark predictors of the structure from its state, all lanes.
template <class Pack>
void predict_structure(const LaneBatch& p, double* __restrict pu, double* __restrict pv) {
  using T = Lanes<Pack>;
  const double* __restrict u = p.u.data();
  const double* __restrict v = p.v.data();
  const double* __restrict a = p.a.data();
  for (std::size_t k = 0; k < (p.ns + 1) * p.Lp; k += T::width) {
    Pack up, vp;
    stages::predict<Block<Pack>>(p, T::load(&u[k]), T::load(&v[k]), T::load(&a[k]), up, vp);
    T::store(&pu[k], up);
    T::store(&pv[k], vp);
  }
}

/// The four offsets of one term of a slice, two to a load.
[[gnu::always_inline]] inline void term_offsets(const std::uint32_t* o, std::size_t (&at)[linalg::kRowSlice]) {
  static_assert(linalg::kRowSlice == 4);
  if constexpr (std::endian::native == std::endian::little) {
    std::uint64_t lo, hi;
    std::memcpy(&lo, o, sizeof lo);
    std::memcpy(&hi, o + 2, sizeof hi);
    at[0] = lo & 0xffffffffu, at[1] = lo >> 32, at[2] = hi & 0xffffffffu, at[3] = hi >> 32;
  } else {
    for (int q = 0; q < 4; ++q) at[q] = o[q];
  }
}

/// acc[q][n] += sum over the `count` terms of row q of value * x[offset], for
/// NP packs of lanes n (one term's values and offsets read once for all).
template <class Pack, int NP>
[[gnu::always_inline]] inline void slice_terms(int count, const double* __restrict value,
                                               const std::uint32_t* __restrict offset, const double* __restrict x,
                                               Pack (&acc)[linalg::kRowSlice][NP]) {
  using T = Lanes<Pack>;
  constexpr int S = linalg::kRowSlice;
  for (int j = 0; j < count; ++j) {
    Pack k[S];
    T::broadcast(value + j * S, k);
    std::size_t at[S];
    term_offsets(offset + j * S, at);
    for (int q = 0; q < S; ++q)
      for (int n = 0; n < NP; ++n) acc[q][n] = madd<kFused>(k[q], T::load(x + at[q] + n * T::width), acc[q][n]);
  }
}

/// One slice's rows of r = -(K_ss u~ + C_ss v~) for NP packs of lanes (pu,
/// pv, r at the first lane): each term's value and offset are read once for
/// all NP packs (the loop is bound by its loads).
template <class Pack, int NP>
[[gnu::always_inline]] inline void slice_forces(const linalg::RowSlices::Slice& slice, const double* __restrict kv,
                                                const std::uint32_t* __restrict ko, const double* __restrict pu,
                                                const double* __restrict pv, double* __restrict r) {
  using T = Lanes<Pack>;
  constexpr int S = linalg::kRowSlice;
  constexpr std::size_t w = T::width;
  Pack ku[S][NP], cu[S][NP];
  for (int q = 0; q < S; ++q)
    for (int n = 0; n < NP; ++n) ku[q][n] = cu[q][n] = Pack(0.0);
  slice_terms<Pack, NP>(slice.k_terms, kv, ko, pu, ku);
  const std::size_t c_first = static_cast<std::size_t>(slice.k_terms) * S;
  slice_terms<Pack, NP>(slice.c_terms, kv + c_first, ko + c_first, pv, cu);
  for (int q = 0; q < S; ++q)
    for (int n = 0; n < NP; ++n) T::store(r + slice.row[q] + n * w, Pack(0.0) - (ku[q][n] + cu[q][n]));
}

/// r = -(K_ss u~ + C_ss v~), all lanes, kRowSlice rows at a time
/// (linalg::RowSlices: the same sums, term for term, as row by row), two
/// packs of lanes at a time.
template <class Pack>
void structure_forces(const LaneBatch& p, const double* __restrict pu, const double* __restrict pv,
                      double* __restrict r) {
  constexpr std::size_t w = Lanes<Pack>::width;
  const std::size_t Lp = p.Lp;
  const double* value = p.matvec.value.data();
  const std::uint32_t* offset = p.matvec.offset.data();
  for (const linalg::RowSlices::Slice& slice : p.matvec.slices) {
    std::size_t l0 = 0;
    for (; l0 + 2 * w <= Lp; l0 += 2 * w)
      slice_forces<Pack, 2>(slice, value + slice.first, offset + slice.first, pu + l0, pv + l0, r + l0);
    if (l0 < Lp) slice_forces<Pack, 1>(slice, value + slice.first, offset + slice.first, pu + l0, pv + l0, r + l0);
  }
  for (std::size_t l = 0; l < Lp; ++l) r[p.ns * Lp + l] = 0.0;
}

/// What refresh_p_block reads and keeps, looked up once per block: held in locals,
/// since fields read through the block would be loaded again after every
/// pack store (vector types may alias anything).
struct PBlockArrays {
  double* blocks;              // 16 items of w lanes per column pair
  std::int64_t* was;           // per pair: the two columns' elements it was read for
  const std::int64_t* where;   // per column: its element now
  const std::int64_t* prow;    // per column and DOF: its row of P
  const double* P;
  std::int64_t nc;
  int R;

  /// P[dofs of c1, dofs of c2] for c1 <= c2: 16 items of w lanes, row-major.
  double* block(int c1, int c2, std::size_t w) const { return blocks + 16 * BlockLayout::pair(R, c1, c2) * w; }
};

template <class Pack>
PBlockArrays p_block_arrays(const LaneBatch& p, const Block<Pack>& b) {
  const BlockLayout& L = *b.at;
  return {b.D(L.p_blocks, 0), b.I(L.p_where, 0), b.I(L.where, 0), b.I(L.prow, 0), p.P,
          static_cast<std::int64_t>(p.nc), p.R};
}

/// Brings the block of P[dofs of c1, dofs of c2] (PBlockArrays::block) up to
/// the columns' elements now: kept from the step that last read it for each
/// lane whose columns c1, c2 sit on the same elements (a wheel stays on one
/// for many steps), read from P otherwise. The values are P's own, so the
/// capacitance's bits do not depend on it; it saves the 16 gathers a pair
/// costs, which the cache cannot be counted on to hold (P is nc x nc, and
/// the lanes' state vectors push its lines out of L2 every step). What it
/// saves: docs/performance.md ("P blocks kept").
template <class Pack>
void refresh_p_block(const PBlockArrays& a, int c1, int c2) {
  constexpr std::size_t w = Lanes<Pack>::width;
  double* block = a.block(c1, c2, w);
  std::int64_t* was = a.was + 2 * BlockLayout::pair(a.R, c1, c2) * w;
  const std::int64_t* where1 = a.where + static_cast<std::size_t>(c1) * w;
  const std::int64_t* where2 = a.where + static_cast<std::size_t>(c2) * w;
  bool kept = true;  // in every lane: the common case, told without a branch per lane
  for (std::size_t k = 0; k < w; ++k) kept &= (was[k] == where1[k]) & (was[w + k] == where2[k]);
  if (kept) return;
  const std::int64_t* prow1 = a.prow + 4 * static_cast<std::size_t>(c1) * w;
  const std::int64_t* prow2 = a.prow + 4 * static_cast<std::size_t>(c2) * w;
  // A wheel that moved on by one element keeps one of its nodes: the new
  // element's first node is the old one's second, so the block's rows (c1)
  // or columns (c2) 2, 3 become its 0, 1 and only the other two are read
  // from P.
  auto moved_by = [](std::int64_t was_on, std::int64_t now_on) -> std::size_t {
    if (was_on == now_on) return 0;
    return was_on >= 0 && now_on == was_on + 1 ? 2 : 4;  // 4: nothing kept
  };
  auto refresh = [&](std::size_t k) {
    std::size_t s1 = moved_by(was[k], where1[k]), s2 = moved_by(was[w + k], where2[k]);
    if (s1 == 4 || s2 == 4) s1 = s2 = 4;
    // Ascending, so that what an entry is taken from is not yet overwritten.
    for (std::size_t i = 0; i < 4; ++i)
      for (std::size_t e = 0; e < 4; ++e)
        block[(4 * i + e) * w + k] = i + s1 < 4 && e + s2 < 4 ? block[(4 * (i + s1) + e + s2) * w + k]
                                                              : a.P[prow1[i * w + k] * a.nc + prow2[e * w + k]];
    was[k] = where1[k];
    was[w + k] = where2[k];
  };
  // Lanes whose columns were and are on the same elements, with the same
  // rows of P (a batch at one speed, the common case), read one lane's
  // block and copy it to the others.
  bool alike = true;
  for (std::size_t k = 1; k < w; ++k)
    alike &= (was[k] == was[0]) & (was[w + k] == was[w]) & (where1[k] == where1[0]) & (where2[k] == where2[0]);
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t k = 1; k < w; ++k)
      alike &= (prow1[i * w + k] == prow1[i * w]) & (prow2[i * w + k] == prow2[i * w]);
  if (alike) {
    refresh(0);
    // Whole packs: the capacitance loads them as packs next, which a store
    // of one lane could not forward to.
    for (std::size_t q = 0; q < 16; ++q) Lanes<Pack>::store(block + q * w, Pack(block[q * w]));
    for (std::size_t k = 1; k < w; ++k) was[k] = was[0], was[w + k] = was[w];
    return;
  }
  for (std::size_t k = 0; k < w; ++k)
    if (was[k] != where1[k] || was[w + k] != where2[k]) refresh(k);
}

/// The wheels' kinematics at `step`: position, contact element, its DOFs
/// (idx, prow, mask), irregularity (r, dr, ddr), and whether some lane's
/// wheel entered or left an element (moved). Returns the lowest structure row
/// a wheel of the block touches (ns: none).
template <class Pack>
std::int64_t wheel_kinematics(const LaneBatch& p, const Block<Pack>& b, long step) {
  using T = Lanes<Pack>;
  constexpr std::size_t w = T::width;
  const BlockLayout& L = *b.at;
  const std::size_t Lp = p.Lp, ns = p.ns, l0 = b.l0;
  auto lowest = static_cast<std::int64_t>(ns);
  const int W = p.W;
  const double time = static_cast<double>(step) * p.dt;
  const double x1 = p.beam_x0 + p.beam_h * p.beam_elements;

  // ---- kinematics: position, contact element, irregularity, as packs over
  // the lanes: the same operations, in the same order, as BeamMesh::locate
  // and irregularity::interpolate lane by lane (what that saves:
  // docs/performance.md, "Kinematics as packs"). Only the lookups stay per
  // lane: the mesh's DOFs of each lane's element and the grid values of
  // each lane's own profile. ----
  using Mask = typename T::Mask;
  const Pack speed = lane_load<Pack>(p.speed, 0, Lp, l0);
  const Pack beam_x0(p.beam_x0), beam_h(p.beam_h), zero(0.0), one(1.0);
  alignas(64) double grid_x0[w], grid_h[w];
  for (std::size_t k = 0; k < w; ++k) {
    grid_x0[k] = p.profile[l0 + k]->x_begin();
    grid_h[k] = p.profile[l0 + k]->grid_step();
  }
  const Pack gx0 = T::load(grid_x0), gh = T::load(grid_h);
  for (int i = 0; i < W; ++i) {
    const std::size_t wi = static_cast<std::size_t>(i);
    const Pack x = speed * Pack(time) - lane_load<Pack>(p.wheel_offset, wi, Lp, l0);
    const Mask exists = lane_load<Pack>(p.wheel_exists, wi, Lp, l0) != zero;
    const Mask on = exists & (x >= Pack(p.beam_x0 - 1e-12)) & (x <= Pack(x1 + 1e-12));
    // BeamMesh::locate: the element, clamped, and xi in it, clamped (as a
    // double the element is an exact integer, so e * h is what int e gives).
    Pack e = T::floor((x - beam_x0) / beam_h);
    e = T::select(e < zero, zero, T::select(Pack(p.beam_elements - 1) < e, Pack(p.beam_elements - 1), e));
    e = T::select(on, e, zero);
    Pack xi = (x - beam_x0 - e * beam_h) / beam_h;
    xi = T::select(on, T::select(xi < zero, zero, T::select(one < xi, one, xi)), zero);
    b.set(L.xi, wi, xi);
    // interpolate(): u in grid steps, then each lane's two nodes around it.
    const Pack u = (x - gx0) / gh;
    alignas(64) double e_of[w], on_of[w], exists_of[w], u_of[w], x_of[w], cell[w], node[6][w];
    T::store(e_of, e);
    T::store(on_of, T::select(on, one, zero));
    T::store(exists_of, T::select(exists, one, zero));
    T::store(u_of, u);
    T::store(x_of, x);
    std::uint32_t edge = 0;  // lanes off the grid's interior (or without the wheel): done by interpolate()
    bool moved_any = step == 1;  // some lane's wheel entered (or left) an element: its P blocks are read again
    // The wheel's items, by local pointers: an index stored through the block
    // could be one of the layout's offsets (size_t), which the compiler would
    // then load again after every store.
    std::int64_t* const where = b.I(L.where, wi);
    double* const mask = b.D(L.mask, 4 * wi);
    std::int64_t* const idx = b.I(L.idx, 4 * wi);
    std::int64_t* const prow = b.I(L.prow, 4 * wi);
    for (std::size_t k = 0; k < w; ++k) {
      const std::size_t l = l0 + k;
      const irregularity::Profile& profile = *p.profile[l];
      const std::size_t count = profile.grid_size();
      const bool interior = exists_of[k] != 0.0 && count >= 2 && u_of[k] >= 0.0 && !(u_of[k] > double(count - 1));
      std::size_t c = 0;
      if (interior) {
        c = static_cast<std::size_t>(u_of[k]);
        c = c < count - 2 ? c : count - 2;
      } else {
        edge |= 1u << k;
      }
      const irregularity::Sample& n0 = interior ? profile.node(c) : irregularity::Sample{};
      const irregularity::Sample& n1 = interior ? profile.node(c + 1) : n0;
      cell[k] = static_cast<double>(c);
      node[0][k] = n0.r, node[1][k] = n0.dr, node[2][k] = n0.ddr;
      node[3][k] = n1.r, node[4][k] = n1.dr, node[5][k] = n1.ddr;
      // The element's DOFs, its mask and rows.
      const bool on_k = on_of[k] != 0.0;
      const int e_k = static_cast<int>(e_of[k]);
      int dofs[4] = {-1, -1, -1, -1};
      if (on_k) dofs[0] = p.beam_w[e_k], dofs[1] = p.beam_theta[e_k], dofs[2] = p.beam_w[e_k + 1], dofs[3] = p.beam_theta[e_k + 1];
      const std::int64_t now = on_k ? e_k : -1;
      moved_any |= now != where[k];
      where[k] = now;
      for (std::size_t a = 0; a < 4; ++a) {
        const bool live = on_k && dofs[a] >= 0;
        mask[a * w + k] = live ? 1.0 : 0.0;
        idx[a * w + k] = static_cast<std::int64_t>(live ? dofs[a] : static_cast<int>(ns)) * static_cast<std::int64_t>(Lp) + static_cast<std::int64_t>(l);
        if (live) lowest = std::min<std::int64_t>(lowest, dofs[a]);
        prow[a * w + k] = p.coupled[live ? dofs[a] : static_cast<int>(ns)];
      }
    }
    b.I(L.moved, wi)[0] = moved_any;
    // The cubic Hermite of interpolate(), the same function.
    Pack r, dr, ddr;
    irregularity::hermite(u - T::load(cell), gh, T::load(node[0]), T::load(node[1]), T::load(node[2]),
                          T::load(node[3]), T::load(node[4]), T::load(node[5]), r, dr, ddr);
    b.set(L.r, wi, r);
    b.set(L.dr, wi, dr);
    b.set(L.ddr, wi, ddr);
    for (std::size_t k = 0; k < w; ++k)
      if (edge >> k & 1u) {
        const irregularity::Sample sm = exists_of[k] != 0.0 ? p.profile[l0 + k]->at(x_of[k]) : irregularity::Sample{};
        b.D(L.r, wi)[k] = sm.r;
        b.D(L.dr, wi)[k] = sm.dr;
        b.D(L.ddr, wi)[k] = sm.ddr;
      }
  }
  return lowest;
}

/// The columns the block couples (Block::columns), after the kinematics.
template <class Pack>
void mark_coupled_columns(const LaneBatch& p, const Block<Pack>& b) {
  constexpr std::size_t w = Block<Pack>::w;
  const BlockLayout& L = *b.at;
  const int W = p.W, R = p.R;
  // ---- the columns the block couples: the wheels some lane has on the beam,
  // and the damage columns. A column no lane couples has U = V = B = 0
  // exactly (its shape is masked), so its capacitance column is e_c, and its
  // t is multiplied by U = 0: the capacitance of the other columns alone
  // gives the same bits (the terms left out are exact zeros added to sums
  // that start at +0, and pivots that are exactly 1). How many are coupled
  // in the quickstart: docs/performance.md. ----
  int active_count = 0;
  for (int c = 0; c < R; ++c) {
    bool live = c >= W;
    for (std::size_t a = 0; a < 4 && !live; ++a)
      for (std::size_t k = 0; k < w; ++k) live = live || b.D(L.mask, 4 * static_cast<std::size_t>(c) + a)[k] != 0.0;
    b.I(L.slot, static_cast<std::size_t>(c))[0] = live ? active_count : -1;
    if (live) b.I(L.active, 1 + static_cast<std::size_t>(active_count++))[0] = c;
  }
  b.I(L.active, 0)[0] = active_count;
}

/// The damage columns' DOFs (fixed: never moved after step 1). Returns the
/// lowest structure row they touch (ns: none).
template <class Pack>
std::int64_t damage_dofs(const LaneBatch& p, const Block<Pack>& b, long step) {
  constexpr std::size_t w = Block<Pack>::w;
  const BlockLayout& L = *b.at;
  const std::size_t Lp = p.Lp, l0 = b.l0;
  auto lowest = static_cast<std::int64_t>(p.ns);
  for (int c = p.W; c < p.R; ++c) {
    const std::size_t dc = static_cast<std::size_t>(c - p.W), cc = static_cast<std::size_t>(c);
    b.I(L.moved, cc)[0] = step == 1;
    for (std::size_t k = 0; k < w; ++k) b.I(L.where, cc)[k] = -2;  // fixed DOFs
    for (int a = 0; a < 4; ++a)
      for (std::size_t k = 0; k < w; ++k) {
        const std::size_t l = l0 + k;
        const std::int64_t dof = p.damage_dof[(dc * 4 + a) * Lp + l];
        lowest = std::min(lowest, dof);
        b.I(L.idx, 4 * cc + a)[k] = dof * static_cast<std::int64_t>(Lp) + static_cast<std::int64_t>(l);
        b.I(L.prow, 4 * cc + a)[k] = p.coupled[dof];
      }
  }
  return lowest;
}

/// The P blocks of the pairs with a column that moved, refreshed before the
/// capacitance: a pair of two columns that stayed on their elements keeps
/// its block (refresh_p_block), and the capacitance then takes the blocks
/// without a check (a branch per pair that mispredicted whenever a wheel
/// moved on).
template <class Pack>
void refresh_moved_p_blocks(const LaneBatch& p, const Block<Pack>& b) {
  constexpr std::size_t w = Block<Pack>::w;
  const BlockLayout& L = *b.at;
  const PBlockArrays pa = p_block_arrays(p, b);
  const int active_count = b.active_count();
  const std::int64_t* const active = b.I(L.active, 1);
  for (int s1 = 0; s1 < active_count; ++s1) {
    const int c = static_cast<int>(active[static_cast<std::size_t>(s1) * w]);
    if (b.I(L.moved, static_cast<std::size_t>(c))[0] == 0) continue;
    for (int s2 = 0; s2 < active_count; ++s2) {
      const int other = static_cast<int>(active[static_cast<std::size_t>(s2) * w]);
      refresh_p_block<Pack>(pa, std::min(c, other), std::max(c, other));
    }
  }
}

/// The moving coupling of one block at `step`: wheel kinematics and terms,
/// their part of r, the vehicle eliminated, the damage's part of r, and the
/// capacitance cap = I + V^T A^{-1} U factorised. Returns the lowest
/// structure row a wheel or damage column of the block touches (ns: none).
/// The stages after the kinematics are the shared ones (lane_stages.hpp),
/// which the one-lane step runs as well.
template <class Pack>
std::int64_t couple_block(LaneBatch& p, const Block<Pack>& b, long step, const double* pu, const double* pv,
                          double* r) {
  using T = Lanes<Pack>;
  constexpr std::size_t w = T::width;
  const std::int64_t lowest = std::min(wheel_kinematics(p, b, step), damage_dofs(p, b, step));
  mark_coupled_columns(p, b);
  stages::vehicle_predictors(b, p);
  stages::wheel_coupling(b, p, pu, pv);
  stages::wheel_forces_on_vehicle(b, p, false);
  stages::wheel_forces_on_structure(b, p, r);
  stages::damage_columns(b, p, pu, r);
  refresh_moved_p_blocks(p, b);
  // The P blocks' arrays by value (in the closure too): read through a
  // reference, they would be loaded again after every pack store.
  const PBlockArrays pa = p_block_arrays(p, b);
  stages::capacitance(b, p, [pa](int c1, int c2, Pack (&block)[4][4]) {
    const double* P4 = pa.block(c1, c2, w);
    for (int a = 0; a < 4; ++a)
      for (int e = 0; e < 4; ++e) block[a][e] = T::load(P4 + static_cast<std::size_t>(4 * a + e) * w);
  });
  stages::factor_capacitance(b, p);
  return lowest;
}

/// Structure correctors, all lanes: u = u~ + cK a, v = v~ + cC a; and,
/// while the state is at hand, the next step's predictors in place of u~, v~.
/// The state itself is stored in full when Full, else at p.watched only
/// (first: the predictors are overwritten below).
template <class Pack, bool Full>
void correct_structure(LaneBatch& p, double* __restrict pu, double* __restrict pv, const double* __restrict un) {
  using T = Lanes<Pack>;
  double* __restrict u = p.u.data();
  double* __restrict v = p.v.data();
  double* __restrict a = p.a.data();
  using B = Block<Pack>;
  // The constants by value: read through p, they would be loaded again
  // after every pack store (vector types may alias anything).
  const struct {
    double cK, cC;
  } k_corr{p.cK, p.cC};
  const struct {
    double dt, pred_a, pred_v;
  } k_pred{p.dt, p.pred_a, p.pred_v};
  if (!Full)
    for (const std::int64_t row : p.watched)
      for (std::size_t k = static_cast<std::size_t>(row) * p.Lp; k < static_cast<std::size_t>(row + 1) * p.Lp; k += T::width) {
        const Pack an = T::load(&un[k]);
        Pack uu, vv;
        stages::correct<B>(k_corr, an, T::load(&pu[k]), T::load(&pv[k]), uu, vv);
        T::store(&u[k], uu);
        T::store(&v[k], vv);
        T::store(&a[k], an);
      }
  for (std::size_t k = 0; k < (p.ns + 1) * p.Lp; k += T::width) {
    const Pack an = T::load(&un[k]);
    Pack uu, vv;
    stages::correct<B>(k_corr, an, T::load(&pu[k]), T::load(&pv[k]), uu, vv);
    if (Full) {
      T::store(&u[k], uu);
      T::store(&v[k], vv);
      T::store(&a[k], an);
    }
    Pack up, vp;
    stages::predict<B>(k_pred, uu, vv, an, up, vp);
    T::store(&pu[k], up);
    T::store(&pv[k], vp);
  }
}

/// The time loop with packs of type Pack, in the scratch of scratch_sizes:
/// four structure vectors (the zero row of un stays zero), then the
/// blocks' data.
template <class Pack>
void run_with(LaneBatch& p) {
  constexpr std::size_t w = Lanes<Pack>::width;
  const BlockLayout layout(p.W, p.R, p.nv);
  const std::size_t blocks = p.Lp / w, n = (p.ns + 1) * p.Lp;
  double* pu = p.scratch.data();
  double* scratch = pu + 4 * n;
  std::int64_t* iscratch = p.iscratch.data();
  double* pv = pu + n;
  double* r = pv + n;
  double* un = r + n;
  predict_structure<Pack>(p, pu, pv);
  for (std::size_t k = 0; k < blocks; ++k)  // no P block kept yet
    std::fill_n(iscratch + k * w * layout.indices + layout.p_where * w, 2 * BlockLayout::pairs(p.R) * w,
                std::numeric_limits<std::int64_t>::min());
  auto block = [&](std::size_t k) {
    return Block<Pack>{k * w, scratch + k * w * layout.doubles, iscratch + k * w * layout.indices, &layout, p.Lp, p.ns,
                       p.failed.data() + k * w};
  };
  auto next_full = p.full_state_steps.begin();
  for (long step = 1; step <= p.max_steps; ++step) {
    structure_forces<Pack>(p, pu, pv, r);
    auto lowest_row = static_cast<std::int64_t>(p.ns);
    for (std::size_t k = 0; k < blocks; ++k) {
      lowest_row = std::min(lowest_row, couple_block(p, block(k), step, pu, pv, r));
    }
    // y = A^{-1} r is read at the coupled rows only, all at or after
    // `lowest`; the second solve's right-hand side differs from r there only,
    // so its forward sweep starts there from the first one's (bit for bit
    // what a whole sweep gives: summation by rows). So the first backward
    // sweep may put y in place of z from `lowest` on: the second forward
    // sweep reads z below `lowest` only, and writes its own rows from there.
    const int lowest = static_cast<int>(lowest_row);
    linalg::forward<Pack, kFused>(p.factor, un, p.Lp, r);
    linalg::backward<Pack, kFused>(p.factor, un, p.Lp, un, lowest);
    for (std::size_t k = 0; k < blocks; ++k) {
      stages::woodbury(block(k), p, un, r);
    }
    linalg::forward<Pack, kFused>(p.factor, un, p.Lp, r, lowest);
    linalg::backward<Pack, kFused>(p.factor, un, p.Lp, un);  // a_new = A^{-1} r
    for (std::size_t k = 0; k < blocks; ++k) {
      stages::correct_vehicle(block(k), p, un);
    }
    while (next_full != p.full_state_steps.end() && *next_full < step) ++next_full;
    if (p.full_state_always || (p.full_state_every > 0 && step % p.full_state_every == 0) ||
        (next_full != p.full_state_steps.end() && *next_full == step))
      correct_structure<Pack, true>(p, pu, pv, un);
    else
      correct_structure<Pack, false>(p, pu, pv, un);
    if (p.after_step) p.after_step(p.context, step, static_cast<double>(step) * p.dt);
  }
}

}  // namespace

std::size_t pack_width(std::size_t lanes) { return lanes > 1 ? kWide : 1; }

void run(LaneBatch& p) {
  if (p.scalar || pack_width(p.L) == 1) run_with<double>(p);
  else run_with<WidePack>(p);
}

void scratch_sizes(const LaneBatch& p, std::size_t& doubles, std::size_t& indices) {
  const BlockLayout layout(p.W, p.R, p.nv);
  doubles = 4 * (p.ns + 1) * p.Lp + p.Lp * layout.doubles;
  indices = p.Lp * layout.indices;
}

double peak_flops(long reps) {
  WidePack acc[12];
  for (int i = 0; i < 12; ++i) acc[i] = WidePack(1.0 + 1e-9 * i);
  const WidePack m(1.0 - 1e-12), c(1e-12);
  for (long r = 0; r < reps; ++r)
    for (auto& a : acc) a = madd<kFused>(a, m, c);
  double sink = 0;
  for (auto& a : acc) {
    alignas(64) double v[kWide];
    Lanes<WidePack>::store(v, a);
    sink += v[0];
  }
  return sink > 0 ? 2.0 * kWide * 12 * static_cast<double>(reps) : 0.0;
}

void solve(const linalg::SkylineView& f, double* x, std::size_t lanes, const double* rhs) {
  if (lanes % kWide == 0) linalg::ldlt_solve<WidePack, kFused>(f, x, lanes, rhs);
  else linalg::ldlt_solve<double, kFused>(f, x, lanes, rhs);
}

}  // namespace driveby::vtbi::lanes::DRIVEBY_LANE_ISA
