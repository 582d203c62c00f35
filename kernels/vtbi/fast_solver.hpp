#pragma once
// The fast crossing solver: one banded factorisation of the constant
// track-bridge part, the moving wheel coupling as a low-rank update, and L
// crossings advanced together in SIMD lanes.
//
// Per step the effective Newmark matrix (acceleration form, newmark.hpp) is
//     [ A_ss + sum_w N_w a_w^T     kappa_w N_w e_w^T ]      A_ss = M_ss + gamma dt C_ss + beta dt^2 K_ss
//     [ sum_w e_w b_w^T            A_vv              ]      (constant, banded, SPD)
// (a_w, b_w, kappa_w from System::moving_terms). Eliminating the vehicle
// (A_vv constant, tiny) leaves S = A_ss + U V^T with U = [N_1 .. N_W]: rank W
// (twelve wheels for three cars). A lane whose bridge is damaged differently
// from the factorised one adds two columns per element whose stiffness
// differs (dK_e has rank 2), so lanes with different damage states share one
// factorisation. Woodbury:
//     u = A_ss^{-1} (r - U t),  t = (I + V^T A_ss^{-1} U)^{-1} V^T A_ss^{-1} r,
// where V^T A_ss^{-1} U only needs A_ss^{-1} between the DOFs of the beam the
// wheels roll on and of the bridge, precomputed once (P). A step costs two
// banded solves (shared matrix), two sparse mat-vecs and O(R^2) work per lane
// for the R x R capacitance, all in SIMD packs over lanes.
//
// The time loop is compiled once per instruction set (SSE2, AVX2+FMA,
// AVX-512) and chosen at run time (kernels/simd/instruction_set.hpp). One
// step, in the order of fast_solver_lanes.cpp's named parts:
//   predict_structure   Newmark predictors u~, v~ and r = -(K_ss u~ + C_ss v~), all lanes
//   couple_block        per pack of lanes: wheel terms into r, vehicle eliminated, damage's
//                       -dK u~, cap = I + V^T P U factorised
//   woodbury_block      y = A_ss^{-1} r; r -= U cap^{-1} V^T y; a_new = A_ss^{-1} r
//   correct_vehicle,    vehicle acceleration, Newmark correctors
//   correct_structure
//   after_step          (fast_solver.cpp) record row, checks, observer, progress
#include "kernels/common/huge_page_allocator.hpp"
#include "kernels/linalg/skyline_cholesky.hpp"
#include "kernels/vtbi/crossing.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace driveby::vtbi {

namespace lanes {
struct LaneBatch;
}

class FastCrossingBatch {
 public:
  /// Factorises the track-bridge part of `structure` for this time step.
  /// Keeps no reference to `structure`: a copy of its track and bridge
  /// parameters identifies the lanes the batch accepts.
  FastCrossingBatch(const System& structure, const NewmarkOptions& newmark);

  /// Whether the factorisation succeeded (else run() returns failed results).
  const SolverStatus& status() const { return status_; }

  /// One crossing per lane, advanced together. Lanes must be accepted
  /// (accepts(): checked) and may differ in vehicle, speed, irregularity
  /// profile and bridge damage. With `simd`, lanes ride in packs of the
  /// instruction set (CrossingOptions::instruction_set, else simd::active();
  /// padded to the pack width); either way each lane's numbers are
  /// identical to the same crossing run alone with the same instruction set. The
  /// systems and profiles are read during the call only. An observer
  /// (CrossingOptions::observer) sees one crossing: with one set, run
  /// takes exactly one lane (else std::invalid_argument).
  std::vector<CrossingResult> run(std::span<const System* const> lanes,
                                  std::span<const irregularity::Profile* const> profiles,
                                  const CrossingOptions& options, bool simd = true) const;

  /// The time loop of run() in place of the instruction set's lane kernel
  /// (the portable driver, kernels/vtbi/portable_batch.hpp, and the CUDA one,
  /// kernels/cuda/crossing_batch.hpp): given the set-up (lanes::LaneBatch, one
  /// lane per lane: no padding) and the lanes' systems, it advances every
  /// lane p.max_steps steps and calls p.after_step(p.context, step, time)
  /// after each, with the state (p.u ... p.a_v) holding at least what the
  /// records read and p.failed the lanes whose capacitance failed so far.
  using TimeLoop = std::function<void(lanes::LaneBatch& p, std::span<const System* const> lanes)>;
  /// run() with `loop` as its time loop (no observer: std::invalid_argument).
  std::vector<CrossingResult> run_with_loop(std::span<const System* const> lanes,
                                            std::span<const irregularity::Profile* const> profiles,
                                            const CrossingOptions& options, const TimeLoop& loop) const;

  /// Whether run() takes `lane` as one of its lanes: same track, same bridge
  /// apart from its damage, and same structure size as the factorised
  /// system. A different damage state rides as a low-rank update.
  bool accepts(const System& lane) const;

  /// Lanes per pack of the instruction set this process uses (simd::active()).
  static std::size_t simd_width();
  /// The revision of the solver's arithmetic: raised whenever a change
  /// rounds a crossing's results differently on the same instruction set
  /// (the order of a sum, a multiply-add fused or not). study.json records
  /// it per run and --resume refuses to mix two in one samples file.
  /// 1: up to 2026-12-15; 2: the backward sweep sums oldest first.
  static constexpr int kArithmeticRevision = 2;
  /// Lanes per batch a caller should use by default: two packs, since the
  /// triangular sweeps run two packs in one pass and so hide each other's
  /// latency (1.5x per lane-step at 16 lanes against 8 with AVX-512).
  static std::size_t default_lanes() { return 2 * simd_width(); }

  int structure_size() const { return n_s_; }
  /// Most DOFs on the contact beam and the bridge together: the precomputed
  /// A_ss^{-1} block between them is their square (8192 -> 512 MiB).
  static constexpr std::size_t kMaxCoupledDofs = 8192;
  /// Floating-point operations the CPU kernel does for `lane` in the step at
  /// time t: the sweeps over the rows they reach, the mat-vec on the
  /// non-zeros, the update over the wheels on the beam and the damage
  /// columns (counted from the factor's envelope and the patterns; 4
  /// distinct DOFs per wheel).
  double flops_per_lane_step(const System& lane, double t) const;
  int max_envelope() const { return chol_.max_envelope(); }

 private:
  std::vector<CrossingResult> run_impl(std::span<const System* const> lanes,
                                       std::span<const irregularity::Profile* const> profiles,
                                       const CrossingOptions& options, bool simd, const TimeLoop* loop) const;

  TrackParams track_;
  BridgeParams bridge_;
  NewmarkOptions newmark_;
  SolverStatus status_;
  int n_s_ = 0;
  linalg::SkylineCholesky chol_;
  SparseMatrix K_ss_;
  Eigen::SparseMatrix<double, Eigen::RowMajor> K_rows_, C_rows_;  // K_ss, C_ss: their non-zeros by rows
  std::vector<double> element_factor_;        // EI factor per bridge element of the factorised system
  std::vector<std::int64_t> coupled_index_;   // structure DOF (and the zero row n_s) -> row of P
  std::size_t nc_ = 0;
  std::vector<double, HugePageAllocator<double>> P_;  // A_ss^{-1} between coupled DOFs, nc x nc, symmetric
};

}  // namespace driveby::vtbi
