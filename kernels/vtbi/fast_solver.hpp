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
// (twelve wheels for three cars). Woodbury:
//     u = A_ss^{-1} (r - U t),  t = (I + V^T A_ss^{-1} U)^{-1} V^T A_ss^{-1} r,
// where V^T A_ss^{-1} U only needs A_ss^{-1} between contact-beam DOFs, which
// is precomputed once (P_cc). A step costs two banded solves (shared matrix,
// lanes in SIMD), two sparse mat-vecs and O(W^2 |J|) scalar work per lane.
//
// One step of run(), in the order of fast_solver.cpp's named parts:
//   predict_structure   Newmark predictors u~, v~ and r = -(K_ss u~ + C_ss v~), all lanes
//   couple_lane         per lane: wheel terms into r, vehicle eliminated, V, cap = I + V^T P U
//   woodbury_solve      y = A_ss^{-1} r; per lane r -= U cap^{-1} V^T y (woodbury_update_lane);
//                       a_new = A_ss^{-1} r
//   correct_state       vehicle acceleration per lane, Newmark correctors
//   record_step         record row, finiteness check, observer, progress
#include "kernels/linalg/skyline_cholesky.hpp"
#include "kernels/vtbi/crossing.hpp"

#include <Eigen/Core>

#include <span>
#include <vector>

namespace driveby::vtbi {

class FastCrossingBatch {
 public:
  /// Factorises the track-bridge part of `structure` for this time step.
  /// Keeps no reference to `structure`: a copy of its track and bridge
  /// parameters identifies the lanes the batch accepts.
  FastCrossingBatch(const System& structure, const NewmarkOptions& newmark);

  /// Whether the factorisation succeeded (else run() returns failed results).
  const SolverStatus& status() const { return status_; }

  /// One crossing per lane, advanced together. Lanes must share the track and
  /// bridge (parameters equal to the constructor's system: checked) and may
  /// differ in vehicle, speed and irregularity profile. With `simd`, lanes
  /// ride in xsimd batches (padded to the batch width); either way each
  /// lane's numbers are identical to the same crossing run alone. The
  /// systems and profiles are read during the call only. An observer
  /// (CrossingOptions::observer) sees one crossing: with one set, run
  /// takes exactly one lane (else std::invalid_argument).
  std::vector<CrossingResult> run(std::span<const System* const> lanes,
                                  std::span<const irregularity::Profile* const> profiles,
                                  const CrossingOptions& options, bool simd = true) const;

  /// Whether run() takes `lane` as one of its lanes: same track, same bridge
  /// and same structure size as the factorised system. (A lane that differs
  /// in bridge damage only will be taken as a low-rank update of the
  /// factorised stiffness; until then such a lane needs its own batch.)
  bool accepts(const System& lane) const;

  /// SIMD batch width of this build (doubles per xsimd batch).
  static std::size_t simd_width();

  int structure_size() const { return n_s_; }
  /// Floating-point operations of one step per lane with W wheels on the
  /// beam (counted from the factor's envelope and the mat-vec pattern; the
  /// coupling part assumes 4 distinct DOFs per wheel).
  double flops_per_lane_step(int wheels) const;
  int max_envelope() const { return chol_.max_envelope(); }

 private:
  template <class Pack>
  std::vector<CrossingResult> run_impl(std::span<const System* const> lanes,
                                       std::span<const irregularity::Profile* const> profiles,
                                       const CrossingOptions& options, std::size_t padded) const;

  TrackParams track_;
  BridgeParams bridge_;
  NewmarkOptions newmark_;
  SolverStatus status_;
  int n_s_ = 0;
  linalg::SkylineCholesky chol_;
  SparseMatrix K_ss_, C_ss_;
  std::size_t kc_nonzeros_ = 0;     // pattern of K_ss + C_ss
  std::vector<int> contact_index_;  // structure DOF -> index in P_cc, or -1
  Eigen::MatrixXd P_cc_;           // A_ss^{-1} between contact-beam DOFs
};

}  // namespace driveby::vtbi
