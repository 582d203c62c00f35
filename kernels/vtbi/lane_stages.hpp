#pragma once
// The leaf stages of one fast-solver step, written once as templates over a
// block of lanes B and instantiated twice: by the SIMD lane kernel
// (kernels/vtbi/fast_solver_lanes.cpp, B = its Block<Pack>: an xsimd batch of
// lanes at full width, or one double for a single lane) and by the portable
// one-lane step (kernels/vtbi/lane_step.hpp, B = step::Lane: one double per
// lane, which the CUDA kernel and the host's portable batch run). One source,
// so that the two cannot drift apart: a lane's numbers are the same bits in
// both because they are the same operations in the same order, not because a
// copy was kept equal by hand (tests/test_vtbi_portable_batch.cpp still
// checks it, on the paper crossing).
//
// Nothing here includes xsimd or Eigen (nvcc compiles this header) and
// nothing allocates. What a block of lanes B offers (both provide all of it):
//   B::Pack                       the lanes' numbers (xsimd batch or double)
//   B::madd(a, b, c), B::nmadd    a b + c, c - a b: fused or not, as the
//                                 instruction set's kernel chose (lanes.hpp)
//   b.layout()                    the scratch's item offsets (rv, fv, cap, ...),
//                                 copied by the stages: a local copy's
//                                 offsets stay in registers, where the
//                                 block's own would be read again after
//                                 every pack store (vector types may alias
//                                 anything)
//   b.get(f, k), b.set(f, k, x)   scratch item k of field f, all lanes
//   b.items(f)                    the same through a local view (get, set):
//                                 for loops, which would otherwise read the
//                                 block's pointers again after every store
//   b.index_items(f)              an index field, likewise (get, set)
//   b.in(a, k), b.put(a, k, x)    item k of a per-lane array of the problem
//                                 (item-major, Lp lanes per item)
//   b.gather(v, k), b.scatter     structure vector v at DOF k of the columns'
//                                 (4 c + a: column c's DOF a), all lanes
//   b.coupled(c)                  some lane of the block couples column c
//   b.columns()                   the columns coupled, in order: count(),
//                                 column(s) of slot s, slot(c) (-1: none)
//   b.usable_pivot(x)             x with every lane's zero or non-finite
//                                 pivot failed (and replaced by 1)
//   b.clear_zero_row(v)           v's extra all-zero structure row set to 0
// and a problem p with the sizes, constants and per-lane arrays of
// lanes::LaneBatch (fast_solver_lanes.hpp) or step::StepView (lane_step.hpp)
// under the same names.
//
// Every stage takes the block type B as a template argument, and the SIMD
// kernel's Block types sit in an unnamed namespace: an instantiation is
// internal to its instruction set's object, so a stage can never become one
// out-of-line symbol with two bodies in two of those objects
// (kernels/simd/lanes.hpp says why that would be wrong). Inlining is left to
// the compiler, as it was when these stages were written in the kernel; only
// the few-operation leaves are always inlined.
//
// What stays written per side, and why: the loops over the whole structure
// (K u~ + C v~, the skyline sweeps, the correctors' sweep), which the SIMD
// kernel runs over all lanes at once with loops shaped by its loads
// (linalg::RowSlices, the sweeps' register window) and the one-lane step runs
// row by row, summing in the same order; the wheels' kinematics, whose
// lookups (element DOFs, profile nodes) are per lane on either side; and the
// 4 x 4 blocks of P, which the SIMD kernel keeps while the wheels stay on
// their elements (a source handed to capacitance()).
#include "kernels/common/host_device.hpp"
#include "kernels/vtbi/wheel_physics.hpp"

#include <cstddef>

namespace driveby::vtbi::stages {

/// The Newmark predictors u~ = u + dt v + pred_a a, v~ = v + pred_v a
/// (structure and vehicle alike).
template <class B, class Q, class P>
[[gnu::always_inline]] DRIVEBY_HOST_DEVICE inline void predict(const Q& p, const P& u, const P& v, const P& a,
                                                              P& u_pred, P& v_pred) {
  u_pred = B::madd(P(p.pred_a), a, B::madd(P(p.dt), v, u));
  v_pred = B::madd(P(p.pred_v), a, v);
}

/// The correctors u = u~ + cK a, v = v~ + cC a.
template <class B, class Q, class P>
[[gnu::always_inline]] DRIVEBY_HOST_DEVICE inline void correct(const Q& p, const P& an, const P& u_pred,
                                                              const P& v_pred, P& u, P& v) {
  u = B::madd(P(p.cK), an, u_pred);
  v = B::madd(P(p.cC), an, v_pred);
}

/// y = M x, or y -= M x, for the lanes' nv x nv matrices on their common
/// pattern (vehicle_start/col); x, y scratch fields.
template <class B, class Q, class M, class F>
DRIVEBY_HOST_DEVICE inline void vehicle_matvec(const B& b, Q& p, const M& matrix, F x, F y, bool subtract) {
  using P = typename B::Pack;
  const auto X = b.items(x);
  const auto Y = b.items(y);
  const int nv = p.nv;
  for (int j = 0; j < nv; ++j) {
    P s = subtract ? Y.get(static_cast<std::size_t>(j)) : P(0.0);
    for (int e = p.vehicle_start[j]; e < p.vehicle_start[j + 1]; ++e) {
      const int k = p.vehicle_col[e];
      const P m = b.in(matrix, static_cast<std::size_t>(j) * nv + k);
      const P xk = X.get(static_cast<std::size_t>(k));
      s = subtract ? B::nmadd(m, xk, s) : B::madd(m, xk, s);
    }
    Y.set(static_cast<std::size_t>(j), s);
  }
}

/// r_v += E f (or -= with subtract), f the wheels' forces in fv, then
/// z = A_vv^{-1} r_v.
template <class B, class Q>
DRIVEBY_HOST_DEVICE inline void wheel_forces_on_vehicle(const B& b, Q& p, bool subtract) {
  using P = typename B::Pack;
  const auto L = b.layout();
  const auto rv = b.items(L.rv);
  const auto fv = b.items(L.fv);
  const int W = p.W, nv = p.nv;
  for (int j = 0; j < nv; ++j) {
    P s = rv.get(static_cast<std::size_t>(j));
    for (int i = 0; i < W; ++i) {
      const P e = b.in(p.E, static_cast<std::size_t>(j) * W + i);
      const P f = fv.get(static_cast<std::size_t>(i));
      s = subtract ? B::nmadd(e, f, s) : B::madd(e, f, s);
    }
    rv.set(static_cast<std::size_t>(j), s);
  }
  vehicle_matvec(b, p, p.A_vv_inv, L.rv, L.z, false);
}

/// The vehicle's predictors p_v, q_v and r_v = F_v - K_vv p_v - C_vv q_v
/// (the wheels' forces are added by wheel_forces_on_vehicle).
template <class B, class Q>
DRIVEBY_HOST_DEVICE inline void vehicle_predictors(const B& b, Q& p) {
  using P = typename B::Pack;
  const auto L = b.layout();
  const int nv = p.nv;
  for (int j = 0; j < nv; ++j) {
    const std::size_t k = static_cast<std::size_t>(j);
    P up, vp;
    predict<B>(p, b.in(p.u_v, k), b.in(p.v_v, k), b.in(p.a_v, k), up, vp);
    b.set(L.pv, k, up);
    b.set(L.qv, k, vp);
  }
  for (int j = 0; j < nv; ++j) b.set(L.rv, static_cast<std::size_t>(j), b.in(p.F_v, static_cast<std::size_t>(j)));
  vehicle_matvec(b, p, p.K_vv, L.pv, L.rv, true);
  vehicle_matvec(b, p, p.C_vv, L.qv, L.rv, true);
}

/// Every wheel's terms at its position (xi, mask, irregularity r, dr, ddr
/// from the kinematics): the masked Hermite shape, the wheel's physics
/// (wheel_physics.hpp), its part of F - C v~ - K u~ on the beam (beam) and on
/// the vehicle (fv), and its low-rank columns U (uw), V (vw), B (bw), kappa.
template <class B, class Q>
DRIVEBY_HOST_DEVICE inline void wheel_coupling(const B& b, Q& p, const double* pu, const double* pv) {
  using P = typename B::Pack;
  const auto L = b.layout();
  const int W = p.W, nv = p.nv;
  const P v = b.in(p.speed, 0), g = b.in(p.gravity, 0);
  for (int i = 0; i < W; ++i) {
    const std::size_t wi = static_cast<std::size_t>(i);
    HermiteShapeOf<P> shape = hermite_shape(b.get(L.xi, wi), p.beam_h);
    for (int a = 0; a < 4; ++a) {
      const P m = b.get(L.mask, 4 * wi + a);
      shape.N[a] = shape.N[a] * m;
      shape.dN[a] = shape.dN[a] * m;
      shape.ddN[a] = shape.ddN[a] * m;
    }
    const WheelTermsOf<P> tm = wheel_terms(b.in(p.wheel_mass, wi), b.in(p.wheel_k, wi), b.in(p.wheel_c, wi),
                                           b.in(p.wheel_force, wi), v, g, shape, b.get(L.r, wi), b.get(L.dr, wi),
                                           b.get(L.ddr, wi));
    // Moving parts of F - C v~ - K u~ (Pd = u~, Qd = v~ at the wheel's DOFs).
    P ku(0.0), cv(0.0), kvu(0.0), cvv(0.0), eu(0.0), ev(0.0);
    if (b.coupled(i))  // off the beam in every lane: rows of zeros
      for (int a = 0; a < 4; ++a) {
        const P Pd = b.gather(pu, 4 * wi + a), Qd = b.gather(pv, 4 * wi + a);
        ku = B::madd(tm.k_row[a], Pd, ku);
        cv = B::madd(tm.c_row[a], Qd, cv);
        kvu = B::madd(tm.kv_row[a], Pd, kvu);
        cvv = B::madd(tm.cv_row[a], Qd, cvv);
      }
    for (int j = 0; j < nv; ++j) {
      const P e = b.in(p.E, static_cast<std::size_t>(j) * W + wi);
      eu = B::madd(e, b.get(L.pv, static_cast<std::size_t>(j)), eu);
      ev = B::madd(e, b.get(L.qv, static_cast<std::size_t>(j)), ev);
    }
    b.set(L.beam, wi, tm.f_beam - (ku + tm.k_att * eu) - (cv + tm.c_att * ev));
    b.set(L.fv, wi, tm.f_vehicle - (kvu + cvv));
    b.set(L.kappa, wi, p.cC * tm.c_att + p.cK * tm.k_att);
    for (int a = 0; a < 4; ++a) {
      b.set(L.uw, 4 * wi + a, shape.N[a]);
      b.set(L.vw, 4 * wi + a, p.cM * tm.m_row[a] + p.cC * tm.c_row[a] + p.cK * tm.k_row[a]);
      b.set(L.bw, 4 * wi + a, p.cC * tm.cv_row[a] + p.cK * tm.kv_row[a]);
    }
  }
}

/// r[d] += N (beam - kappa e^T z): the wheels' forces on the structure once
/// the vehicle is eliminated (z from wheel_forces_on_vehicle).
template <class B, class Q>
DRIVEBY_HOST_DEVICE inline void wheel_forces_on_structure(const B& b, Q& p, double* r) {
  using P = typename B::Pack;
  const auto L = b.layout();
  const int W = p.W, nv = p.nv;
  for (int i = 0; i < W; ++i) {
    if (!b.coupled(i)) continue;  // U = 0
    const std::size_t wi = static_cast<std::size_t>(i);
    P ez(0.0);
    for (int j = 0; j < nv; ++j)
      ez = B::madd(b.in(p.E, static_cast<std::size_t>(j) * W + wi), b.get(L.z, static_cast<std::size_t>(j)), ez);
    const P f = B::nmadd(b.get(L.kappa, wi), ez, b.get(L.beam, wi));
    for (int a = 0; a < 4; ++a) {
      const std::size_t k = 4 * wi + a;
      b.scatter(r, k, B::madd(b.get(L.uw, k), f, b.gather(r, k)));
    }
  }
}

/// The damage columns (their DOFs set by the caller): constant U = phi,
/// V = cK lambda phi, B = 0, and -dK u~ on the right-hand side; then r's
/// zero row cleared (masked DOFs point at it).
template <class B, class Q>
DRIVEBY_HOST_DEVICE inline void damage_columns(const B& b, Q& p, const double* pu, double* r) {
  using P = typename B::Pack;
  const auto L = b.layout();
  const int W = p.W, R = p.R;
  for (int c = W; c < R; ++c) {
    const std::size_t dc = static_cast<std::size_t>(c - W), cc = static_cast<std::size_t>(c);
    const P lambda = b.in(p.damage_lambda, dc);
    P phiu(0.0);
    for (int a = 0; a < 4; ++a) {
      const P phi = b.in(p.damage_phi, dc * 4 + a);
      phiu = B::madd(phi, b.gather(pu, 4 * cc + a), phiu);
      b.set(L.uw, 4 * cc + a, phi);
      b.set(L.vw, 4 * cc + a, (p.cK * lambda) * phi);
      b.set(L.bw, 4 * cc + a, P(0.0));
    }
    b.set(L.kappa, cc, P(0.0));
    const P f = lambda * phiu;
    for (int a = 0; a < 4; ++a) {
      const std::size_t k = 4 * cc + a;
      b.scatter(r, k, B::nmadd(b.get(L.uw, k), f, b.gather(r, k)));
    }
  }
  b.clear_zero_row(r);
}

/// One (ca, cb) entry of X and Y from the P block of the pair (transposed
/// for (c2, c1)): q = P[dofs_ca, dofs_cb] U_cb, X = V_ca . q, Y = B_ca . q.
template <class B, class I, class P>
[[gnu::always_inline]] DRIVEBY_HOST_DEVICE inline void capacitance_entry(const P (&block)[4][4], const I& uw,
                                                                        const I& vw, const I& bw, const I& cap,
                                                                        const I& ymat, std::size_t R, int ca, int cb,
                                                                        int sa, int sb, bool transpose) {
  const std::size_t a0 = 4 * static_cast<std::size_t>(ca), b0 = 4 * static_cast<std::size_t>(cb);
  P q[4];
  for (int a = 0; a < 4; ++a) {
    P s(0.0);
    for (int e = 0; e < 4; ++e) s = B::madd(transpose ? block[e][a] : block[a][e], uw.get(b0 + e), s);
    q[a] = s;
  }
  P x(0.0), y(0.0);
  for (int a = 0; a < 4; ++a) {
    x = B::madd(vw.get(a0 + a), q[a], x);
    y = B::madd(bw.get(a0 + a), q[a], y);
  }
  const std::size_t at = static_cast<std::size_t>(sa) * R + static_cast<std::size_t>(sb);
  cap.set(at, x);
  ymat.set(at, y);
}

/// The capacitance of the coupled columns (slots s1, s2 of columns c1, c2):
/// cap(s1, s2) = [s1 = s2] + X(c1, c2) - kappa_c1 sum_c G(c1, c) Y(c, c2),
/// X = V-row^T P-block U-col, Y = B-row^T P-block U-col. P is symmetric, so
/// one block (block_of(c1, c2, out) for c1 <= c2) serves (c1, c2) and (c2, c1).
template <class B, class Q, class Blocks>
DRIVEBY_HOST_DEVICE inline void capacitance(const B& b, Q& p, const Blocks& block_of) {
  using P = typename B::Pack;
  const auto L = b.layout();
  const auto cols = b.columns();
  const int n = cols.count(), W = p.W;
  const std::size_t R = static_cast<std::size_t>(p.R);
  const auto uw = b.items(L.uw);
  const auto vw = b.items(L.vw);
  const auto bw = b.items(L.bw);
  const auto cap = b.items(L.cap);
  const auto ymat = b.items(L.ymat);
  for (int s1 = 0; s1 < n; ++s1)
    for (int s2 = s1; s2 < n; ++s2) {
      const int c1 = cols.column(s1), c2 = cols.column(s2);
      P block[4][4];
      block_of(c1, c2, block);
      capacitance_entry<B>(block, uw, vw, bw, cap, ymat, R, c1, c2, s1, s2, false);
      if (s2 != s1) capacitance_entry<B>(block, uw, vw, bw, cap, ymat, R, c2, c1, s2, s1, true);
    }
  // Row s1's sums over G, g(s2) = sum_c G(c1, c) Y(c, s2), each summed in a
  // register in G's order, from the row's terms (G and Y's row) gathered
  // once per row: accumulated in memory for all s2 at once, every term
  // waited on the store of the one before.
  const auto g_terms = b.items(L.g_terms);
  const auto g_rows = b.index_items(L.g_rows);
  for (int s1 = 0; s1 < n; ++s1) {
    const int c1 = cols.column(s1);
    const std::size_t row = static_cast<std::size_t>(s1) * R;
    if (c1 < W) {
      std::size_t terms = 0;
      for (int e = p.g_start[c1]; e < p.g_start[c1 + 1]; ++e) {
        const int sc = cols.slot(p.g_col[e]);
        if (sc < 0) continue;  // Y = 0
        g_terms.set(terms, b.in(p.G, static_cast<std::size_t>(c1) * W + p.g_col[e]));
        g_rows.set(terms++, static_cast<std::size_t>(sc) * R);
      }
      const P kappa = b.get(L.kappa, static_cast<std::size_t>(c1));
      for (int s2 = 0; s2 < n; ++s2) {
        P g(0.0);
        for (std::size_t t = 0; t < terms; ++t)
          g = B::madd(g_terms.get(t), ymat.get(static_cast<std::size_t>(g_rows.get(t)) + s2), g);
        const std::size_t at = row + static_cast<std::size_t>(s2);
        cap.set(at, B::nmadd(kappa, g, cap.get(at)));
      }
    }
    cap.set(row + s1, cap.get(row + s1) + P(1.0));
  }
}

/// LU without pivoting of the capacitance, in place (unit L below the
/// diagonal, U on and above it, 1 / U_kk kept apart): every lane of a pack
/// follows the same operations; a zero or non-finite pivot fails its lane.
template <class B, class Q>
DRIVEBY_HOST_DEVICE inline void factor_capacitance(const B& b, Q& p) {
  using P = typename B::Pack;
  const auto L = b.layout();
  const std::size_t RR = static_cast<std::size_t>(p.R), n = static_cast<std::size_t>(b.columns().count());
  const auto cap = b.items(L.cap);
  const auto inv_piv = b.items(L.inv_piv);
  for (std::size_t k = 0; k < n; ++k) {
    const P inv = P(1.0) / b.usable_pivot(cap.get(k * RR + k));
    inv_piv.set(k, inv);
    for (std::size_t i = k + 1; i < n; ++i) {
      const P l = cap.get(i * RR + k) * inv;
      cap.set(i * RR + k, l);
      for (std::size_t j = k + 1; j < n; ++j) cap.set(i * RR + j, B::nmadd(l, cap.get(k * RR + j), cap.get(i * RR + j)));
    }
  }
}

/// t = cap^{-1} s with the factors of factor_capacitance (by slot).
template <class B, class Q>
DRIVEBY_HOST_DEVICE inline void solve_capacitance(const B& b, Q& p) {
  using P = typename B::Pack;
  const auto L = b.layout();
  const std::size_t RR = static_cast<std::size_t>(p.R), n = static_cast<std::size_t>(b.columns().count());
  const auto cap = b.items(L.cap);
  const auto s = b.items(L.s);
  const auto t = b.items(L.t);
  const auto inv_piv = b.items(L.inv_piv);
  for (std::size_t i = 0; i < n; ++i) {
    P x = s.get(i);
    for (std::size_t j = 0; j < i; ++j) x = B::nmadd(cap.get(i * RR + j), t.get(j), x);
    t.set(i, x);
  }
  for (std::size_t i = n; i-- > 0;) {
    P x = t.get(i);
    for (std::size_t j = i + 1; j < n; ++j) x = B::nmadd(cap.get(i * RR + j), t.get(j), x);
    t.set(i, x * inv_piv.get(i));
  }
}

/// With y = A^{-1} r: s = V^T y (less kappa G B^T y for the wheels),
/// t = cap^{-1} s, r -= U t, so that A^{-1} r is then S^{-1} of the original
/// r (Woodbury).
template <class B, class Q>
DRIVEBY_HOST_DEVICE inline void woodbury(const B& b, Q& p, const double* y, double* r) {
  using P = typename B::Pack;
  const auto L = b.layout();
  const auto cols = b.columns();
  const int n = cols.count(), W = p.W;
  for (int sc = 0; sc < n; ++sc) {
    const std::size_t c = static_cast<std::size_t>(cols.column(sc));
    P sv(0.0), sb(0.0);
    for (int a = 0; a < 4; ++a) {
      const P yd = b.gather(y, 4 * c + a);
      sv = B::madd(b.get(L.vw, 4 * c + a), yd, sv);
      sb = B::madd(b.get(L.bw, 4 * c + a), yd, sb);
    }
    b.set(L.s, static_cast<std::size_t>(sc), sv);
    if (c < static_cast<std::size_t>(W)) b.set(L.yb, c, sb);
  }
  for (int sc = 0; sc < n; ++sc) {
    const int c = cols.column(sc);
    if (c >= W) break;  // wheels first
    P g(0.0);
    for (int e = p.g_start[c]; e < p.g_start[c + 1]; ++e) {
      const int c2 = p.g_col[e];
      if (cols.slot(c2) < 0) continue;  // B = 0
      g = B::madd(b.in(p.G, static_cast<std::size_t>(c) * W + c2), b.get(L.yb, static_cast<std::size_t>(c2)), g);
    }
    const std::size_t s = static_cast<std::size_t>(sc);
    b.set(L.s, s, B::nmadd(b.get(L.kappa, static_cast<std::size_t>(c)), g, b.get(L.s, s)));
  }
  solve_capacitance(b, p);
  for (int sc = 0; sc < n; ++sc) {
    const std::size_t c = static_cast<std::size_t>(cols.column(sc));
    const P t = b.get(L.t, static_cast<std::size_t>(sc));
    for (int a = 0; a < 4; ++a) {
      const std::size_t k = 4 * c + a;
      b.scatter(r, k, B::nmadd(b.get(L.uw, k), t, b.gather(r, k)));
    }
  }
  b.clear_zero_row(r);
}

/// The vehicle's new acceleration a_v = A_vv^{-1} (r_v - sum_w e_w b_w^T un)
/// and its Newmark corrector.
template <class B, class Q>
DRIVEBY_HOST_DEVICE inline void correct_vehicle(const B& b, Q& p, const double* un) {
  using P = typename B::Pack;
  const auto L = b.layout();
  const int W = p.W, nv = p.nv;
  if (nv == 0) return;
  for (int i = 0; i < W; ++i) {
    const std::size_t wi = static_cast<std::size_t>(i);
    P bu(0.0);
    if (b.coupled(i))  // B = 0 off the beam
      for (int a = 0; a < 4; ++a) bu = B::madd(b.get(L.bw, 4 * wi + a), b.gather(un, 4 * wi + a), bu);
    b.set(L.fv, wi, bu);
  }
  wheel_forces_on_vehicle(b, p, true);
  for (int j = 0; j < nv; ++j) {
    const std::size_t k = static_cast<std::size_t>(j);
    const P an = b.get(L.z, k);
    P u, v;
    correct<B>(p, an, b.get(L.pv, k), b.get(L.qv, k), u, v);
    b.put(p.a_v, k, an);
    b.put(p.u_v, k, u);
    b.put(p.v_v, k, v);
  }
}

}  // namespace driveby::vtbi::stages
