#pragma once
// One Newmark step of the fast solver for one lane, over raw pointers: the
// source both the portable CPU driver (kernels/vtbi/portable_batch.hpp) and
// the CUDA kernel (kernels/cuda/lane_kernel.cu, one thread per lane) compile.
// No Eigen, no xsimd, no allocation: everything it reads is a StepView of
// FastCrossingBatch's constant data and the lanes' set-up
// (kernels/vtbi/fast_solver_lanes.hpp describes both).
//
// Not a copy of the SIMD lane kernel (fast_solver_lanes.cpp): the step's
// leaf stages (vehicle, wheel terms, damage columns, capacitance, its LU,
// Woodbury, vehicle corrector) are the templates of lane_stages.hpp, which
// both instantiate, here with Lane (one double per lane). Written here are
// only what is per lane by nature or shaped by the SIMD kernel's loads
// there: the wheels' kinematics, K u~ + C v~ row by row, the skyline sweeps
// row by row and the structure's correctors, each summing in the SIMD
// kernel's order.
//
// Layout: structure-of-arrays, the lane index fastest, stride Lp (the
// number of lanes): item i of lane l at x[i * Lp + l] for the state, the
// per-lane data and the scratch alike. On a GPU a warp's 32 lanes thus read
// 32 consecutive doubles of every item (coalesced).
//
// Arithmetic: the operations and their order are those of the AVX2 /
// AVX-512 lane kernel for one lane, with its fused multiply-adds as fma (one
// rounding: std::fma on the host, ::fma on the device) and everything else
// unfused (-ffp-contract=off on the host, --fmad=false under nvcc). A lane's
// numbers are therefore bit-identical to those of the fused CPU kernel,
// whatever runs this code (tests/test_vtbi_portable_batch.cpp).
#include "kernels/common/host_device.hpp"
#include "kernels/irregularity/sample.hpp"
#include "kernels/linalg/csr_view.hpp"
#include "kernels/linalg/skyline_view.hpp"
#include "kernels/vtbi/lane_stages.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>

namespace driveby::vtbi::step {

/// a * b + c with one rounding (the lane kernel's madd<true>).
DRIVEBY_HOST_DEVICE inline double madd(double a, double b, double c) {
#if defined(__CUDA_ARCH__)
  return ::fma(a, b, c);
#else
  return std::fma(a, b, c);
#endif
}
/// c - a * b with one rounding (the lane kernel's nmadd<true>).
DRIVEBY_HOST_DEVICE inline double nmadd(double a, double b, double c) { return madd(-a, b, c); }

DRIVEBY_HOST_DEVICE inline bool finite(double x) {
#if defined(__CUDA_ARCH__)
  return isfinite(x);
#else
  return std::isfinite(x);
#endif
}

/// Where one lane keeps what a step carries from the coupling to the
/// correctors: item offsets into the double and the index scratch (each
/// item Lp wide).
struct Layout {
  std::int64_t xi, r, dr, ddr, mask, uw, vw, bw, kappa, cap, ymat, g_terms, inv_piv, s, t, yb, pv, qv, rv, z, fv, beam,
      doubles;
  std::int64_t dof, prow, g_rows, indices;

  DRIVEBY_HOST_DEVICE Layout(int W, int R, int nv) {
    std::int64_t o = 0;
    auto take = [&o](std::int64_t n) {
      const std::int64_t at = o;
      o += n;
      return at;
    };
    const std::int64_t w = W, rr = R;
    xi = take(w), r = take(w), dr = take(w), ddr = take(w), mask = take(4 * w);
    uw = take(4 * rr), vw = take(4 * rr), bw = take(4 * rr), kappa = take(rr);
    cap = take(rr * rr), ymat = take(rr * rr), g_terms = take(w), inv_piv = take(rr), s = take(rr), t = take(rr);
    yb = take(w);
    pv = take(nv), qv = take(nv), rv = take(nv), z = take(nv), fv = take(w), beam = take(w);
    doubles = o;
    o = 0;
    dof = take(4 * rr), prow = take(4 * rr), g_rows = take(w);
    indices = o;
  }
};

/// Everything a step reads and writes. Built on the host from a
/// lanes::LaneBatch (portable_batch.hpp: step_view); the CUDA driver points the
/// same fields at device copies.
struct StepView {
  // ---- sizes ----
  std::int64_t Lp = 0;  // lanes (the stride of every per-lane item)
  int ns = 0, W = 0, R = 0, nv = 0;
  std::int64_t nc = 0;

  // ---- shared by the lanes (read-only) ----
  linalg::SkylineView factor;     // A_ss = L D L^T
  linalg::CsrView K, C;           // K_ss, C_ss: their non-zeros by rows
  const double* P = nullptr;                // A_ss^{-1} between coupled DOFs, nc x nc
  const std::int64_t* coupled = nullptr;    // structure DOF (and the zero row ns) -> row of P
  double dt = 0, pred_a = 0, pred_v = 0, cM = 1, cC = 0, cK = 0;
  double beam_x0 = 0, beam_h = 1;
  int beam_elements = 0;
  const int* beam_w = nullptr;
  const int* beam_theta = nullptr;
  const int* vehicle_start = nullptr;       // common pattern of the vehicle matrices (CSR)
  const int* vehicle_col = nullptr;
  const int* g_start = nullptr;             // common pattern of G (CSR)
  const int* g_col = nullptr;

  // ---- per lane (read-only; [item * Lp + lane]) ----
  const double* speed = nullptr;
  const double* gravity = nullptr;
  const double *wheel_offset = nullptr, *wheel_mass = nullptr, *wheel_k = nullptr, *wheel_c = nullptr,
               *wheel_force = nullptr, *wheel_exists = nullptr;  // W
  const double* E = nullptr;                // nv x W
  const double* G = nullptr;                // W x W
  const std::int64_t* damage_dof = nullptr; // (R - W) x 4
  const double* damage_phi = nullptr;       // (R - W) x 4
  const double* damage_lambda = nullptr;    // R - W
  const double *K_vv = nullptr, *C_vv = nullptr, *A_vv_inv = nullptr;  // nv x nv
  const double* F_v = nullptr;              // nv
  // Irregularity: lane l's grid nodes at nodes[node_first[l] ..], node_count[l]
  // of them from node_x0[l] at spacing node_h[l] (lane-indexed, not strided).
  const irregularity::Sample* nodes = nullptr;
  const std::int64_t* node_first = nullptr;
  const std::int64_t* node_count = nullptr;
  const double* node_x0 = nullptr;
  const double* node_h = nullptr;

  // ---- state and scratch (written) ----
  double *u = nullptr, *v = nullptr, *a = nullptr;        // (ns + 1) x Lp; row ns is zero
  double *u_v = nullptr, *v_v = nullptr, *a_v = nullptr;  // nv x Lp
  double *pu = nullptr, *pv = nullptr, *r = nullptr, *y = nullptr, *un = nullptr;  // (ns + 1) x Lp each, zeroed
  double* d = nullptr;         // Layout::doubles x Lp
  std::int32_t* i = nullptr;   // Layout::indices x Lp
  int* failed = nullptr;       // Lp: set to 1 when a capacitance pivot is zero or not finite
};

/// One lane as a block of lanes of the shared stages (lane_stages.hpp: the
/// operations listed there, on one double): its per-lane arrays' item k at
/// base[k * Lp + l], its scratch likewise, every column coupled (a column no
/// wheel couples adds exact zeros: fast_solver_lanes.cpp says why).
struct Lane {
  using Pack = double;
  const StepView& p;
  const Layout& at;
  std::int64_t l;

  DRIVEBY_HOST_DEVICE static double madd(double a, double b, double c) { return step::madd(a, b, c); }
  DRIVEBY_HOST_DEVICE static double nmadd(double a, double b, double c) { return step::nmadd(a, b, c); }

  /// Items of a field: item k at base[k * stride].
  template <class T>
  struct ItemsOf {
    T* base;
    std::int64_t stride;
    DRIVEBY_HOST_DEVICE T get(std::size_t k) const { return base[static_cast<std::int64_t>(k) * stride]; }
    DRIVEBY_HOST_DEVICE void set(std::size_t k, T v) const { base[static_cast<std::int64_t>(k) * stride] = v; }
  };
  /// Every column, slot c for column c.
  struct AllColumns {
    int n;
    DRIVEBY_HOST_DEVICE int count() const { return n; }
    DRIVEBY_HOST_DEVICE int column(int s) const { return s; }
    DRIVEBY_HOST_DEVICE int slot(int c) const { return c; }
  };

  DRIVEBY_HOST_DEVICE const Layout& layout() const { return at; }
  DRIVEBY_HOST_DEVICE double in(const double* base, std::int64_t k) const { return base[k * p.Lp + l]; }
  DRIVEBY_HOST_DEVICE void put(double* base, std::int64_t k, double v) const { base[k * p.Lp + l] = v; }
  DRIVEBY_HOST_DEVICE double& D(std::int64_t field, std::int64_t k) const { return p.d[(field + k) * p.Lp + l]; }
  DRIVEBY_HOST_DEVICE std::int32_t& I(std::int64_t field, std::int64_t k) const { return p.i[(field + k) * p.Lp + l]; }
  DRIVEBY_HOST_DEVICE double get(std::int64_t field, std::int64_t k) const { return D(field, k); }
  DRIVEBY_HOST_DEVICE void set(std::int64_t field, std::int64_t k, double v) const { D(field, k) = v; }
  DRIVEBY_HOST_DEVICE ItemsOf<double> items(std::int64_t field) const { return {&D(field, 0), p.Lp}; }
  DRIVEBY_HOST_DEVICE ItemsOf<std::int32_t> index_items(std::int64_t field) const { return {&I(field, 0), p.Lp}; }
  /// Index of structure DOF `dof` (ns: the zero row) in a structure vector.
  DRIVEBY_HOST_DEVICE std::int64_t at_dof(std::int64_t dof) const { return dof * p.Lp + l; }
  /// Structure vector x at DOF a of column c (k = 4 c + a).
  DRIVEBY_HOST_DEVICE double gather(const double* x, std::int64_t k) const { return x[at_dof(I(at.dof, k))]; }
  DRIVEBY_HOST_DEVICE void scatter(double* x, std::int64_t k, double v) const { x[at_dof(I(at.dof, k))] = v; }
  DRIVEBY_HOST_DEVICE bool coupled(int) const { return true; }
  DRIVEBY_HOST_DEVICE AllColumns columns() const { return {p.R}; }
  DRIVEBY_HOST_DEVICE double usable_pivot(double piv) const {
    if (!(finite(piv) && piv != 0.0)) {
      p.failed[l] = 1;
      piv = 1.0;
    }
    return piv;
  }
  DRIVEBY_HOST_DEVICE void clear_zero_row(double* x) const { x[at_dof(p.ns)] = 0.0; }
};

/// u~, v~ from the state, before the first step (the correctors give the
/// next ones after every step).
DRIVEBY_HOST_DEVICE inline void predict_structure(const StepView& p, std::int64_t l) {
  for (std::int64_t k = l; k < (p.ns + 1) * p.Lp; k += p.Lp)
    stages::predict<Lane>(p, p.u[k], p.v[k], p.a[k], p.pu[k], p.pv[k]);
}

/// r = -(K_ss u~ + C_ss v~), row by row: the sums of the SIMD kernel's
/// slices of rows (linalg::RowSlices), term for term.
DRIVEBY_HOST_DEVICE inline void structure_forces(const Lane& q) {
  const StepView& p = q.p;
  for (int row = 0; row < p.ns; ++row) {
    double ku = 0.0, cv = 0.0;
    for (int k = p.K.start[row]; k < p.K.start[row + 1]; ++k) ku = madd(p.K.value[k], p.pu[q.at_dof(p.K.col[k])], ku);
    for (int k = p.C.start[row]; k < p.C.start[row + 1]; ++k) cv = madd(p.C.value[k], p.pv[q.at_dof(p.C.col[k])], cv);
    p.r[q.at_dof(row)] = 0.0 - (ku + cv);
  }
  p.r[q.at_dof(p.ns)] = 0.0;
}

/// The wheels' position at `step`: contact element (BeamMesh::locate), its
/// DOFs and mask, the irregularity; the lane-by-lane form of the SIMD
/// kernel's packed kinematics, the same operations.
DRIVEBY_HOST_DEVICE inline void wheel_kinematics(const Lane& q, long step) {
  const StepView& p = q.p;
  const Layout& L = q.at;
  const std::int64_t l = q.l, ns = p.ns;
  const double time = static_cast<double>(step) * p.dt;
  const double x1 = p.beam_x0 + p.beam_h * p.beam_elements;
  for (int w = 0; w < p.W; ++w) {
    const bool exists = q.in(p.wheel_exists, w) != 0.0;
    const double x = p.speed[l] * time - q.in(p.wheel_offset, w);
    const bool on = exists && x >= p.beam_x0 - 1e-12 && x <= x1 + 1e-12;
    int dofs[4] = {-1, -1, -1, -1};
    double xi = 0.0;
    if (on) {  // BeamMesh::locate
      int e = static_cast<int>(::floor((x - p.beam_x0) / p.beam_h));
      e = e < 0 ? 0 : (e > p.beam_elements - 1 ? p.beam_elements - 1 : e);
      xi = (x - p.beam_x0 - e * p.beam_h) / p.beam_h;
      xi = xi < 0.0 ? 0.0 : (xi > 1.0 ? 1.0 : xi);
      dofs[0] = p.beam_w[e], dofs[1] = p.beam_theta[e], dofs[2] = p.beam_w[e + 1], dofs[3] = p.beam_theta[e + 1];
    }
    const irregularity::Sample s =
        exists ? irregularity::interpolate(p.nodes + p.node_first[l], static_cast<std::size_t>(p.node_count[l]),
                                           p.node_x0[l], p.node_h[l], x)
               : irregularity::Sample{};
    q.D(L.xi, w) = xi;
    q.D(L.r, w) = s.r;
    q.D(L.dr, w) = s.dr;
    q.D(L.ddr, w) = s.ddr;
    for (int a = 0; a < 4; ++a) {
      const bool live = on && dofs[a] >= 0;
      const int dof = live ? dofs[a] : static_cast<int>(ns);
      q.D(L.mask, 4 * w + a) = live ? 1.0 : 0.0;
      q.I(L.dof, 4 * w + a) = dof;
      q.I(L.prow, 4 * w + a) = static_cast<std::int32_t>(p.coupled[dof]);
    }
  }
}

/// The damage columns' DOFs and rows of P (fixed).
DRIVEBY_HOST_DEVICE inline void damage_dofs(const Lane& q) {
  const StepView& p = q.p;
  for (int c = p.W; c < p.R; ++c)
    for (int a = 0; a < 4; ++a) {
      const std::int64_t dof = p.damage_dof[(static_cast<std::int64_t>(c - p.W) * 4 + a) * p.Lp + q.l];
      q.I(q.at.dof, 4 * c + a) = static_cast<std::int32_t>(dof);
      q.I(q.at.prow, 4 * c + a) = static_cast<std::int32_t>(p.coupled[dof]);
    }
}

/// P[dofs of c1, dofs of c2], read from P (the SIMD kernel keeps these
/// blocks from step to step; the values are P's own either way).
struct PBlocks {
  const Lane& q;
  DRIVEBY_HOST_DEVICE void operator()(int c1, int c2, double (&block)[4][4]) const {
    for (int a = 0; a < 4; ++a)
      for (int e = 0; e < 4; ++e)
        block[a][e] = q.p.P[static_cast<std::int64_t>(q.I(q.at.prow, 4 * c1 + a)) * q.p.nc + q.I(q.at.prow, 4 * c2 + e)];
  }
};

/// The lane's wheel and damage columns at `step`: their part of r, the
/// vehicle eliminated, and cap = I + V^T A^{-1} U built and factorised; the
/// shared stages (lane_stages.hpp) in the SIMD kernel's order.
DRIVEBY_HOST_DEVICE inline void couple(const Lane& q, long step) {
  const StepView& p = q.p;
  wheel_kinematics(q, step);
  damage_dofs(q);
  stages::vehicle_predictors(q, p);
  stages::wheel_coupling(q, p, p.pu, p.pv);
  stages::wheel_forces_on_vehicle(q, p, false);
  stages::wheel_forces_on_structure(q, p, p.r);
  stages::damage_columns(q, p, p.pu, p.r);
  stages::capacitance(q, p, PBlocks{q});
  stages::factor_capacitance(q, p);
}

/// x = A_ss^{-1} b for this lane (b may be x): the skyline sweeps of
/// linalg::ldlt_solve, row by row.
DRIVEBY_HOST_DEVICE inline void ldlt_solve(const Lane& q, double* x, const double* b) {
  const StepView& p = q.p;
  const int n = p.ns;
  double prev = 0.0;
  for (int i = 0; i < n; ++i) {
    const double bi = b[q.at_dof(i)];
    if (p.factor.first[i] < i) {
      const double* row = p.factor.lower + p.factor.start[i] - p.factor.first[i];  // row[j] = L_ij
      double t = bi;
      for (int j = p.factor.first[i]; j < i - 1; ++j) t = nmadd(row[j], x[q.at_dof(j)], t);
      prev = nmadd(row[i - 1], prev, t);
    } else {
      prev = bi;
    }
    x[q.at_dof(i)] = prev;
  }
  for (int i = 0; i < n; ++i) x[q.at_dof(i)] = x[q.at_dof(i)] * p.factor.inv_d[i];
  prev = 0.0;
  for (int i = n - 1; i >= 0; --i) {
    const double bi = x[q.at_dof(i)];
    if (p.factor.last[i] > i) {
      const double* row = p.factor.upper + p.factor.ustart[i] - (i + 1);  // row[k] = L_ki
      double t = bi;
      for (int k = p.factor.last[i]; k > i + 1; --k) t = nmadd(row[k], x[q.at_dof(k)], t);
      prev = nmadd(row[i + 1], prev, t);
    } else {
      prev = bi;
    }
    x[q.at_dof(i)] = prev;
  }
}

/// u = u~ + cK a, v = v~ + cC a, and the next step's predictors.
DRIVEBY_HOST_DEVICE inline void correct_structure(const Lane& q) {
  const StepView& p = q.p;
  for (std::int64_t k = q.l; k < (p.ns + 1) * p.Lp; k += p.Lp) {
    const double an = p.un[k];
    double uu, vv;
    stages::correct<Lane>(p, an, p.pu[k], p.pv[k], uu, vv);
    p.u[k] = uu;
    p.v[k] = vv;
    p.a[k] = an;
    stages::predict<Lane>(p, uu, vv, an, p.pu[k], p.pv[k]);
  }
}

/// Step `step` (t = step dt) of lane l: the state at step - 1 (with its
/// predictors in pu, pv) becomes the state at step.
DRIVEBY_HOST_DEVICE inline void advance(const StepView& p, const Layout& at, std::int64_t l, long step) {
  const Lane q{p, at, l};
  structure_forces(q);
  couple(q, step);
  ldlt_solve(q, p.y, p.r);   // y = A^{-1} r
  stages::woodbury(q, p, p.y, p.r);
  ldlt_solve(q, p.un, p.r);  // a_new = A^{-1} r
  stages::correct_vehicle(q, p, p.un);
  correct_structure(q);
}

}  // namespace driveby::vtbi::step
