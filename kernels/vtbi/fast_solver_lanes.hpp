#pragma once
// The time loop of FastCrossingBatch, as plain data handed from the
// portable code (kernels/vtbi/fast_solver.cpp: factorisation, lane set-up,
// records) to a lane kernel compiled once per instruction set
// (kernels/vtbi/fast_solver_lanes.cpp, built as sse2 / avx2 / avx512).
// Nothing here is a template or pulls in Eigen: what crosses between objects
// built with different -march must be one definition.
//
// Layout: lane-innermost everywhere. Structure vectors hold DOF i of lane l
// at x[i * Lp + l], with one extra all-zero row (i = ns) that masked wheel
// DOFs point at; per-column data c of lane l at [c * Lp + l]; vehicle
// matrices (nv x nv) entry (j, k) of lane l at [(j * nv + k) * Lp + l].
//
// Low-rank columns, per lane: c < W the wheels (U column N_c over the
// wheel's contact element, V column its coupling row with the vehicle
// eliminated: fast_solver.hpp), then W <= c < R the damage columns. A
// damaged bridge element is a rank-2 change of the factorised stiffness,
// dK_e = sum_k lambda_k phi_k phi_k^T over the element's four DOFs; its
// columns are U = phi, V = cK lambda phi, and dK u~ is taken off the
// right-hand side. Lanes with fewer columns are padded with zero columns
// (their capacitance rows are the identity).
#include "kernels/common/huge_page_allocator.hpp"
#include "kernels/irregularity/profile.hpp"
#include "kernels/linalg/csr_view.hpp"
#include "kernels/linalg/skyline_view.hpp"
#include "kernels/linalg/row_slices.hpp"
#include "kernels/simd/instruction_set.hpp"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace driveby::vtbi::lanes {

/// One lane batch as the lane kernel sees it: sizes, the shared factorised
/// structure, each lane's vehicle and damage, and the state it advances.
struct LaneBatch {
  // ---- sizes ----
  std::size_t L = 0, Lp = 0, ns = 0;  // lanes, lanes padded to the pack width, structure DOFs
  int W = 0, R = 0, nv = 0;           // wheel columns, all columns, vehicle DOFs (maxima over lanes)
  long max_steps = 0;
  bool scalar = false;                // one lane per pack whatever L (for comparisons)

  // ---- shared by the lanes ----
  linalg::SkylineView factor;                        // A_ss = L D L^T
  linalg::CsrView K, C;                              // K_ss, C_ss: their non-zeros by rows
  linalg::RowSlices matvec;                          // K, C by slices of rows, offsets col * Lp
  const double* P = nullptr;                         // A_ss^{-1} between coupled DOFs, nc x nc, symmetric
  std::size_t nc = 0;
  const std::int64_t* coupled = nullptr;             // structure DOF -> row of P (ns + 1 entries; zero row -> 0)
  double dt = 0, pred_a = 0, pred_v = 0;             // u~ = u + dt v + pred_a a, v~ = v + pred_v a
  double cM = 1, cC = 0, cK = 0;
  double beam_x0 = 0, beam_h = 1;                    // contact beam
  int beam_elements = 0;
  const int* beam_w = nullptr;                       // per node, -1 constrained
  const int* beam_theta = nullptr;

  // ---- per lane ----
  std::vector<const irregularity::Profile*> profile;  // Lp
  std::vector<double> speed, gravity;                 // Lp each (the vehicles may differ)
  std::vector<double> wheel_offset, wheel_mass, wheel_k, wheel_c, wheel_force, wheel_exists;  // W x Lp
  std::vector<double> E;                              // nv x W: vehicle attachment of each wheel
  std::vector<double> G;                              // W x W: E^T A_vv^{-1} E
  std::vector<std::int64_t> damage_dof;               // (R - W) x 4 x Lp: structure DOF (ns = none)
  std::vector<double> damage_phi, damage_lambda;      // (R - W) x 4 x Lp, (R - W) x Lp
  std::vector<double> K_vv, C_vv, A_vv_inv, F_v;      // nv x nv (F_v: nv) x Lp; padding rows zero
  // Where any lane's K_vv, C_vv, A_vv^{-1} (vehicle_*) or G (g_*) is not zero,
  // by rows (CSR): the cars are independent, so both are block-diagonal and
  // the kernel skips the zeros (their terms would add exact zeros).
  std::vector<int> vehicle_start, vehicle_col, g_start, g_col;

  // ---- state: written by the set-up, advanced by the kernel ----
  // u, v, a: (ns + 1) x Lp. After a step the CPU kernels write them in full
  // only where the after-step callback reads them in full (always, or at
  // every full_state_every-th step and the steps in full_state_steps), else
  // at the rows in `watched` alone: of the eight structure vectors a step
  // streams through, three stores are then saved (the predictors carry the
  // state to the next step).
  std::vector<double> u, v, a;
  std::vector<std::int64_t> watched;  // structure rows the callback reads every step
  bool full_state_always = true;
  long full_state_every = 0;
  std::vector<long> full_state_steps;  // ascending
  std::vector<double> u_v, v_v, a_v;  // nv x Lp
  std::vector<int> failed;         // Lp: the kernel sets 1 when a lane's capacitance has a zero pivot
  std::vector<double, HugePageAllocator<double>> scratch;  // sized by scratch_sizes, before the time loop
  std::vector<std::int64_t> iscratch;

  // ---- after every step (records, checks, observer, progress) ----
  void (*after_step)(void* context, long step, double time) = nullptr;
  void* context = nullptr;
};

/// One instruction set's lane kernel (fast_solver_lanes.cpp, compiled once
/// per set, each in a namespace of its own), its functions by name.
struct Kernel {
  simd::InstructionSet isa;
  /// Advances every lane max_steps steps; Lp a multiple of pack_width(L).
  void (*run)(LaneBatch& p);
  /// Lanes per pack for a batch of that many (1 for a single lane, whose
  /// pack would be mostly padding).
  std::size_t (*pack_width)(std::size_t lanes);
  /// The sizes run needs of p.scratch and p.iscratch.
  void (*scratch_sizes)(const LaneBatch& p, std::size_t& doubles, std::size_t& indices);
  /// Its triangular sweeps alone, x = A^{-1} rhs (in place when rhs is null;
  /// benchmarks, tests).
  void (*solve)(const linalg::SkylineView& factor, double* x, std::size_t lanes, const double* rhs);
  /// Runs 12 independent multiply-add chains of its widest pack reps times;
  /// returns the flops done (the machine's peak).
  double (*peak_flops)(long reps);
};

/// The kernel of `isa`. Throws std::invalid_argument for a set this CPU or
/// build lacks (its code would stop at an illegal instruction).
const Kernel& kernel(simd::InstructionSet isa);

}  // namespace driveby::vtbi::lanes
