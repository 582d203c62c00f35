#pragma once
// One Newmark step of the fast solver for one lane, as plain scalar code over
// raw pointers: the source both the portable CPU driver
// (kernels/vtbi/portable_batch.hpp) and the CUDA kernel
// (kernels/cuda/lane_kernel.cu, one thread per lane) compile. No Eigen, no
// xsimd, no allocation: everything it reads is a StepView of
// FastCrossingBatch's constant data and the lanes' set-up
// (kernels/vtbi/fast_solver_lanes.hpp describes both).
//
// Layout: structure-of-arrays, the lane index fastest, stride Lp (the
// number of lanes): item i of lane l at x[i * Lp + l] for the state, the
// per-lane data and the scratch alike. On a GPU a warp's 32 lanes thus read
// 32 consecutive doubles of every item (coalesced).
//
// Arithmetic: the operations and their order are those of the AVX2 /
// AVX-512 lane kernel (fast_solver_lanes.cpp) for one lane, with its fused
// multiply-adds as fma (one rounding: std::fma on the host, ::fma on the
// device) and everything else unfused (-ffp-contract=off on the host,
// --fmad=false under nvcc). A lane's numbers are therefore bit-identical to
// those of the fused CPU kernel, whatever runs this code.
#include "kernels/common/host_device.hpp"
#include "kernels/irregularity/sample.hpp"
#include "kernels/linalg/csr_view.hpp"
#include "kernels/linalg/skyline_view.hpp"
#include "kernels/vtbi/wheel_physics.hpp"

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
  std::int64_t xi, r, dr, ddr, mask, uw, vw, bw, kappa, cap, ymat, inv_piv, s, t, yb, pv, qv, rv, z, fv, beam, doubles;
  std::int64_t dof, prow, indices;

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
    cap = take(rr * rr), ymat = take(rr * rr), inv_piv = take(rr), s = take(rr), t = take(rr), yb = take(w);
    pv = take(nv), qv = take(nv), rv = take(nv), z = take(nv), fv = take(w), beam = take(w);
    doubles = o;
    o = 0;
    dof = take(4 * rr), prow = take(4 * rr);
    indices = o;
  }
};

/// Everything a step reads and writes. Built on the host from a
/// lanes::Problem (portable_batch.hpp: step_view); the CUDA driver points the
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

/// One lane's view of the per-lane arrays: item k at base[k * Lp + l].
struct Lane {
  const StepView& p;
  const Layout& at;
  std::int64_t l;
  DRIVEBY_HOST_DEVICE double in(const double* base, std::int64_t k) const { return base[k * p.Lp + l]; }
  DRIVEBY_HOST_DEVICE double& D(std::int64_t field, std::int64_t k) const { return p.d[(field + k) * p.Lp + l]; }
  DRIVEBY_HOST_DEVICE std::int32_t& I(std::int64_t field, std::int64_t k) const { return p.i[(field + k) * p.Lp + l]; }
  /// Index of structure DOF `dof` (ns: the zero row) in a structure vector.
  DRIVEBY_HOST_DEVICE std::int64_t at_dof(std::int64_t dof) const { return dof * p.Lp + l; }
};

DRIVEBY_HOST_DEVICE inline void predict(const StepView& p, double u, double v, double a, double& u_pred, double& v_pred) {
  u_pred = madd(p.pred_a, a, madd(p.dt, v, u));
  v_pred = madd(p.pred_v, a, v);
}

/// u~, v~ from the state, before the first step (the correctors give the
/// next ones after every step).
DRIVEBY_HOST_DEVICE inline void predict_structure(const StepView& p, std::int64_t l) {
  for (std::int64_t k = l; k < (p.ns + 1) * p.Lp; k += p.Lp) predict(p, p.u[k], p.v[k], p.a[k], p.pu[k], p.pv[k]);
}

/// y = M x, or y -= M x, on the vehicle matrices' common pattern.
DRIVEBY_HOST_DEVICE inline void vehicle_matvec(const Lane& q, const double* M, std::int64_t x, std::int64_t y,
                                               bool subtract) {
  const StepView& p = q.p;
  for (int j = 0; j < p.nv; ++j) {
    double s = subtract ? q.D(y, j) : 0.0;
    for (int e = p.vehicle_start[j]; e < p.vehicle_start[j + 1]; ++e) {
      const int k = p.vehicle_col[e];
      const double m = q.in(M, static_cast<std::int64_t>(j) * p.nv + k);
      s = subtract ? nmadd(m, q.D(x, k), s) : madd(m, q.D(x, k), s);
    }
    q.D(y, j) = s;
  }
}

/// r_v +=/-= E f (f in fv), then z = A_vv^{-1} r_v.
DRIVEBY_HOST_DEVICE inline void wheel_forces_on_vehicle(const Lane& q, bool subtract) {
  const StepView& p = q.p;
  for (int j = 0; j < p.nv; ++j) {
    double s = q.D(q.at.rv, j);
    for (int w = 0; w < p.W; ++w) {
      const double e = q.in(p.E, static_cast<std::int64_t>(j) * p.W + w);
      s = subtract ? nmadd(e, q.D(q.at.fv, w), s) : madd(e, q.D(q.at.fv, w), s);
    }
    q.D(q.at.rv, j) = s;
  }
  vehicle_matvec(q, p.A_vv_inv, q.at.rv, q.at.z, false);
}

/// r = -(K_ss u~ + C_ss v~).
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

/// The lane's wheel and damage columns at `step`: their part of r, the
/// vehicle eliminated, and cap = I + V^T A^{-1} U built and factorised.
DRIVEBY_HOST_DEVICE inline void couple(const Lane& q, long step) {
  const StepView& p = q.p;
  const Layout& L = q.at;
  const std::int64_t l = q.l, ns = p.ns;
  const int W = p.W, R = p.R, nv = p.nv;
  const double time = static_cast<double>(step) * p.dt;
  const double x1 = p.beam_x0 + p.beam_h * p.beam_elements;

  // ---- kinematics: position, contact element, irregularity ----
  for (int w = 0; w < W; ++w) {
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

  // ---- wheel terms ----
  const double v = p.speed[l];
  for (int j = 0; j < nv; ++j) predict(p, q.in(p.u_v, j), q.in(p.v_v, j), q.in(p.a_v, j), q.D(L.pv, j), q.D(L.qv, j));
  // r_v = F_v - K_vv p_v - C_vv q_v (+ the wheels' forces below)
  for (int j = 0; j < nv; ++j) q.D(L.rv, j) = q.in(p.F_v, j);
  vehicle_matvec(q, p.K_vv, L.pv, L.rv, true);
  vehicle_matvec(q, p.C_vv, L.qv, L.rv, true);
  for (int w = 0; w < W; ++w) {
    HermiteShapeOf<double> shape = hermite_shape(q.D(L.xi, w), p.beam_h);
    for (int a = 0; a < 4; ++a) {
      const double m = q.D(L.mask, 4 * w + a);
      shape.N[a] = shape.N[a] * m;
      shape.dN[a] = shape.dN[a] * m;
      shape.ddN[a] = shape.ddN[a] * m;
    }
    const WheelTermsOf<double> tm = wheel_terms(q.in(p.wheel_mass, w), q.in(p.wheel_k, w), q.in(p.wheel_c, w),
                                                q.in(p.wheel_force, w), v, p.gravity[l], shape, q.D(L.r, w),
                                                q.D(L.dr, w), q.D(L.ddr, w));
    // Moving parts of F - C v~ - K u~.
    double ku = 0.0, cv = 0.0, kvu = 0.0, cvv = 0.0, eu = 0.0, ev = 0.0;
    for (int a = 0; a < 4; ++a) {
      const std::int64_t id = q.at_dof(q.I(L.dof, 4 * w + a));
      const double Pd = p.pu[id], Qd = p.pv[id];
      ku = madd(tm.k_row[a], Pd, ku);
      cv = madd(tm.c_row[a], Qd, cv);
      kvu = madd(tm.kv_row[a], Pd, kvu);
      cvv = madd(tm.cv_row[a], Qd, cvv);
    }
    for (int j = 0; j < nv; ++j) {
      const double e = q.in(p.E, static_cast<std::int64_t>(j) * W + w);
      eu = madd(e, q.D(L.pv, j), eu);
      ev = madd(e, q.D(L.qv, j), ev);
    }
    q.D(L.beam, w) = tm.f_beam - (ku + tm.k_att * eu) - (cv + tm.c_att * ev);
    q.D(L.fv, w) = tm.f_vehicle - (kvu + cvv);
    q.D(L.kappa, w) = p.cC * tm.c_att + p.cK * tm.k_att;
    for (int a = 0; a < 4; ++a) {
      q.D(L.uw, 4 * w + a) = shape.N[a];
      q.D(L.vw, 4 * w + a) = p.cM * tm.m_row[a] + p.cC * tm.c_row[a] + p.cK * tm.k_row[a];
      q.D(L.bw, 4 * w + a) = p.cC * tm.cv_row[a] + p.cK * tm.kv_row[a];
    }
  }
  wheel_forces_on_vehicle(q, false);
  // r[d] += N (beam - kappa e^T z)
  for (int w = 0; w < W; ++w) {
    double ez = 0.0;
    for (int j = 0; j < nv; ++j) ez = madd(q.in(p.E, static_cast<std::int64_t>(j) * W + w), q.D(L.z, j), ez);
    const double f = nmadd(q.D(L.kappa, w), ez, q.D(L.beam, w));
    for (int a = 0; a < 4; ++a) {
      const std::int64_t id = q.at_dof(q.I(L.dof, 4 * w + a));
      p.r[id] = madd(q.D(L.uw, 4 * w + a), f, p.r[id]);
    }
  }

  // ---- damage columns: constant U, V; -dK u~ on the right-hand side ----
  for (int c = W; c < R; ++c) {
    const std::int64_t dc = c - W;
    for (int a = 0; a < 4; ++a) {
      const std::int64_t dof = p.damage_dof[(dc * 4 + a) * p.Lp + l];
      q.I(L.dof, 4 * c + a) = static_cast<std::int32_t>(dof);
      q.I(L.prow, 4 * c + a) = static_cast<std::int32_t>(p.coupled[dof]);
    }
    const double lambda = q.in(p.damage_lambda, dc);
    double phiu = 0.0;
    for (int a = 0; a < 4; ++a) {
      const double phi = q.in(p.damage_phi, dc * 4 + a);
      phiu = madd(phi, p.pu[q.at_dof(q.I(L.dof, 4 * c + a))], phiu);
      q.D(L.uw, 4 * c + a) = phi;
      q.D(L.vw, 4 * c + a) = (p.cK * lambda) * phi;
      q.D(L.bw, 4 * c + a) = 0.0;
    }
    q.D(L.kappa, c) = 0.0;
    const double f = lambda * phiu;
    for (int a = 0; a < 4; ++a) {
      const std::int64_t id = q.at_dof(q.I(L.dof, 4 * c + a));
      p.r[id] = nmadd(q.D(L.uw, 4 * c + a), f, p.r[id]);
    }
  }
  p.r[q.at_dof(ns)] = 0.0;

  // ---- capacitance: cap(c1, c2) = [c1 = c2] + X(c1, c2) - kappa_c1 sum_c G(c1, c) Y(c, c2),
  // X = V-row^T P-block U-col, Y = B-row^T P-block U-col; one block of the
  // symmetric P serves (c1, c2) and (c2, c1) ----
  const std::int64_t RR = R;
  for (int c1 = 0; c1 < R; ++c1)
    for (int c2 = c1; c2 < R; ++c2) {
      double B[4][4];
      for (int a = 0; a < 4; ++a)
        for (int e = 0; e < 4; ++e)
          B[a][e] = p.P[static_cast<std::int64_t>(q.I(L.prow, 4 * c1 + a)) * p.nc + q.I(L.prow, 4 * c2 + e)];
      for (int pass = 0; pass < (c2 != c1 ? 2 : 1); ++pass) {
        const bool transpose = pass == 1;
        const int ca = transpose ? c2 : c1, cb = transpose ? c1 : c2;
        double qa[4];
        for (int a = 0; a < 4; ++a) {
          double s = 0.0;
          for (int e = 0; e < 4; ++e) s = madd(transpose ? B[e][a] : B[a][e], q.D(L.uw, 4 * cb + e), s);
          qa[a] = s;
        }
        double x = 0.0, y = 0.0;
        for (int a = 0; a < 4; ++a) {
          x = madd(q.D(L.vw, 4 * ca + a), qa[a], x);
          y = madd(q.D(L.bw, 4 * ca + a), qa[a], y);
        }
        q.D(L.cap, ca * RR + cb) = x;
        q.D(L.ymat, ca * RR + cb) = y;
      }
    }
  for (int c1 = 0; c1 < R; ++c1)
    for (int c2 = 0; c2 < R; ++c2) {
      const std::int64_t at = c1 * RR + c2;
      double x = q.D(L.cap, at);
      if (c1 < W) {
        double g = 0.0;
        for (int e = p.g_start[c1]; e < p.g_start[c1 + 1]; ++e) {
          const int c = p.g_col[e];
          g = madd(q.in(p.G, static_cast<std::int64_t>(c1) * W + c), q.D(L.ymat, c * RR + c2), g);
        }
        x = nmadd(q.D(L.kappa, c1), g, x);
      }
      q.D(L.cap, at) = c1 == c2 ? x + 1.0 : x;
    }

  // ---- LU without pivoting (unit L below the diagonal, 1 / U_kk apart) ----
  for (std::int64_t k = 0; k < RR; ++k) {
    double piv = q.D(L.cap, k * RR + k);
    if (!(finite(piv) && piv != 0.0)) {
      p.failed[l] = 1;
      piv = 1.0;
    }
    const double inv = 1.0 / piv;
    q.D(L.inv_piv, k) = inv;
    for (std::int64_t i = k + 1; i < RR; ++i) {
      const double li = q.D(L.cap, i * RR + k) * inv;
      q.D(L.cap, i * RR + k) = li;
      for (std::int64_t j = k + 1; j < RR; ++j) q.D(L.cap, i * RR + j) = nmadd(li, q.D(L.cap, k * RR + j), q.D(L.cap, i * RR + j));
    }
  }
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

/// With y = A^{-1} r: s = V^T y, t = cap^{-1} s, r -= U t (Woodbury).
DRIVEBY_HOST_DEVICE inline void woodbury(const Lane& q) {
  const StepView& p = q.p;
  const Layout& L = q.at;
  const int W = p.W, R = p.R;
  const std::int64_t RR = R;
  for (int c = 0; c < R; ++c) {
    double sv = 0.0, sb = 0.0;
    for (int a = 0; a < 4; ++a) {
      const double yd = p.y[q.at_dof(q.I(L.dof, 4 * c + a))];
      sv = madd(q.D(L.vw, 4 * c + a), yd, sv);
      sb = madd(q.D(L.bw, 4 * c + a), yd, sb);
    }
    q.D(L.s, c) = sv;
    if (c < W) q.D(L.yb, c) = sb;
  }
  for (int c = 0; c < W; ++c) {
    double g = 0.0;
    for (int e = p.g_start[c]; e < p.g_start[c + 1]; ++e) {
      const int c2 = p.g_col[e];
      g = madd(q.in(p.G, static_cast<std::int64_t>(c) * W + c2), q.D(L.yb, c2), g);
    }
    q.D(L.s, c) = nmadd(q.D(L.kappa, c), g, q.D(L.s, c));
  }
  for (std::int64_t i = 0; i < RR; ++i) {
    double x = q.D(L.s, i);
    for (std::int64_t j = 0; j < i; ++j) x = nmadd(q.D(L.cap, i * RR + j), q.D(L.t, j), x);
    q.D(L.t, i) = x;
  }
  for (std::int64_t i = RR; i-- > 0;) {
    double x = q.D(L.t, i);
    for (std::int64_t j = i + 1; j < RR; ++j) x = nmadd(q.D(L.cap, i * RR + j), q.D(L.t, j), x);
    q.D(L.t, i) = x * q.D(L.inv_piv, i);
  }
  for (int c = 0; c < R; ++c) {
    const double t = q.D(L.t, c);
    for (int a = 0; a < 4; ++a) {
      const std::int64_t id = q.at_dof(q.I(L.dof, 4 * c + a));
      p.r[id] = nmadd(q.D(L.uw, 4 * c + a), t, p.r[id]);
    }
  }
  p.r[q.at_dof(p.ns)] = 0.0;
}

/// The vehicle's new acceleration and its Newmark corrector.
DRIVEBY_HOST_DEVICE inline void correct_vehicle(const Lane& q) {
  const StepView& p = q.p;
  const Layout& L = q.at;
  if (p.nv == 0) return;
  for (int w = 0; w < p.W; ++w) {
    double bu = 0.0;
    for (int a = 0; a < 4; ++a) bu = madd(q.D(L.bw, 4 * w + a), p.un[q.at_dof(q.I(L.dof, 4 * w + a))], bu);
    q.D(L.fv, w) = bu;
  }
  wheel_forces_on_vehicle(q, true);
  for (int j = 0; j < p.nv; ++j) {
    const double an = q.D(L.z, j);
    const std::int64_t k = static_cast<std::int64_t>(j) * p.Lp + q.l;
    p.a_v[k] = an;
    p.u_v[k] = madd(p.cK, an, q.D(L.pv, j));
    p.v_v[k] = madd(p.cC, an, q.D(L.qv, j));
  }
}

/// u = u~ + cK a, v = v~ + cC a, and the next step's predictors.
DRIVEBY_HOST_DEVICE inline void correct_structure(const Lane& q) {
  const StepView& p = q.p;
  for (std::int64_t k = q.l; k < (p.ns + 1) * p.Lp; k += p.Lp) {
    const double an = p.un[k];
    const double uu = madd(p.cK, an, p.pu[k]), vv = madd(p.cC, an, p.pv[k]);
    p.u[k] = uu;
    p.v[k] = vv;
    p.a[k] = an;
    predict(p, uu, vv, an, p.pu[k], p.pv[k]);
  }
}

/// Step `step` (t = step dt) of lane l: the state at step - 1 (with its
/// predictors in pu, pv) becomes the state at step.
DRIVEBY_HOST_DEVICE inline void advance(const StepView& p, const Layout& at, std::int64_t l, long step) {
  const Lane q{p, at, l};
  structure_forces(q);
  couple(q, step);
  ldlt_solve(q, p.y, p.r);   // y = A^{-1} r
  woodbury(q);
  ldlt_solve(q, p.un, p.r);  // a_new = A^{-1} r
  correct_vehicle(q);
  correct_structure(q);
}

}  // namespace driveby::vtbi::step
