#include "kernels/vtbi/fast_solver.hpp"

#include "kernels/vtbi/fast_solver_lanes.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace driveby::vtbi {

namespace {

/// A's non-zeros by rows, compressed, columns ascending, stored zeros dropped
/// (K_ss stores ~1,000 of them), so that the mat-vec runs K and C each on its
/// own non-zeros (C is non-zero on a third of K's pattern): a 0 x term added
/// to a sum changes no bit of it.
Eigen::SparseMatrix<double, Eigen::RowMajor> nonzero_rows(const SparseMatrix& A) {
  Eigen::SparseMatrix<double, Eigen::RowMajor> rows = A;
  rows.prune(0.0, 0.0);
  rows.makeCompressed();
  return rows;
}

linalg::CsrView csr_view(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A) {
  return {A.outerIndexPtr(), A.innerIndexPtr(), A.valuePtr()};
}

Eigen::MatrixXd dense_block(const SparseMatrix& A, int first, int size) {
  return Eigen::MatrixXd(A.block(first, first, size, size));
}

/// The bridge of `b` without its damage (what accepts() compares).
BridgeParams undamaged(BridgeParams b) {
  b.damage.clear();
  return b;
}

/// A lane's damage relative to the factorised bridge, as rank-2 terms per
/// element: dK_e = (f_lane - f_batch) k_e = sum_k lambda_k phi_k phi_k^T
/// (k_e, the healthy element stiffness, has rank 2: its null space is the
/// two rigid-body motions).
struct DamageColumn {
  std::array<int, 4> dofs{};
  std::array<double, 4> phi{};
  double lambda = 0.0;
};

std::vector<DamageColumn> damage_columns(const System& lane, const std::vector<double>& batch_factor) {
  const BeamMesh& mesh = lane.bridge_mesh();
  const Mat4 k = beam_stiffness(lane.params().bridge.EI, mesh.h);
  const Eigen::SelfAdjointEigenSolver<Mat4> eig(k);  // ascending: the last two are the non-zero ones
  std::vector<DamageColumn> out;
  for (int e = 0; e < mesh.elements; ++e) {
    const double delta = lane.bridge_element_factor(e) - batch_factor[static_cast<std::size_t>(e)];
    if (delta == 0.0) continue;
    for (int m = 2; m < 4; ++m) {
      DamageColumn c;
      c.dofs = mesh.element_dofs(e);
      c.lambda = delta * eig.eigenvalues()(m);
      for (int a = 0; a < 4; ++a) c.phi[a] = c.dofs[a] >= 0 ? eig.eigenvectors()(a, m) : 0.0;
      out.push_back(c);
    }
  }
  return out;
}

/// The damage columns must be all that separates the lane's stiffness from
/// the factorised one (else the lane is not this batch's to take).
void check_damage(const System& lane, const std::vector<DamageColumn>& columns, const SparseMatrix& K_ss) {
  const int n = static_cast<int>(K_ss.rows());
  Triplets t;
  for (const DamageColumn& c : columns)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        if (c.dofs[a] >= 0 && c.dofs[b] >= 0) t.emplace_back(c.dofs[a], c.dofs[b], c.lambda * c.phi[a] * c.phi[b]);
  SparseMatrix dK(n, n);
  dK.setFromTriplets(t.begin(), t.end());
  const SparseMatrix rest = SparseMatrix(lane.K0().topLeftCorner(n, n)) - K_ss - dK;
  double worst = 0.0, scale = 0.0;
  for (int k = 0; k < rest.outerSize(); ++k)
    for (SparseMatrix::InnerIterator it(rest, k); it; ++it) worst = std::max(worst, std::abs(it.value()));
  for (int k = 0; k < K_ss.outerSize(); ++k)
    for (SparseMatrix::InnerIterator it(K_ss, k); it; ++it) scale = std::max(scale, std::abs(it.value()));
  if (worst > 1e-10 * scale)
    throw std::invalid_argument("fast solver: a lane's track-bridge stiffness differs from the batch's by more than "
                                "its bridge damage (relative " + std::to_string(worst / scale) + ")");
}

/// What the callback after every step needs: the lanes' systems and results.
struct Records {
  lanes::LaneBatch* p = nullptr;
  std::size_t L = 0;
  std::vector<const System*> sys;
  std::vector<long> steps;
  std::vector<CrossingResult> results;
  std::vector<char> failed;
  const CrossingOptions* options = nullptr;
  Eigen::VectorXd seen_u, seen_v, seen_a;  // the observed lane's full state (observer only)
  static constexpr long kFiniteCheckEvery = 256;  // steps between a lane's finiteness checks

  double value(std::size_t l, Quantity q, int i) const {
    const std::size_t ns = p->ns, Lp = p->Lp;
    if (static_cast<std::size_t>(i) < ns) {
      const std::vector<double>& x = q == Quantity::displacement ? p->u : (q == Quantity::velocity ? p->v : p->a);
      return x[static_cast<std::size_t>(i) * Lp + l];
    }
    const std::vector<double>& x = q == Quantity::displacement ? p->u_v : (q == Quantity::velocity ? p->v_v : p->a_v);
    return x[(static_cast<std::size_t>(i) - ns) * Lp + l];
  }

  void record(std::size_t l, double t) {
    append_record_row(*sys[l], t, [&](Quantity q, int i) { return value(l, q, i); }, results[l].record.data);
  }

  void observe(std::size_t l, double t) {
    if (!options->observer) return;
    const int n = sys[l]->size();
    for (int i = 0; i < n; ++i) {
      seen_u[i] = value(l, Quantity::displacement, i);
      seen_v[i] = value(l, Quantity::velocity, i);
      seen_a[i] = value(l, Quantity::acceleration, i);
    }
    options->observer(t, seen_u, seen_v, seen_a);
  }

  bool finite(std::size_t l) const {
    const int n = sys[l]->size();
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(value(l, Quantity::displacement, i))) return false;
    return true;
  }

  /// After step `step`: every live lane's record row, its checks (a zero
  /// pivot at once; finiteness every 256 steps and at its last), the
  /// observer, progress.
  static void after_step(void* context, long step, double time) {
    Records& r = *static_cast<Records*>(context);
    for (std::size_t l = 0; l < r.L; ++l) {
      if (r.failed[l] || step > r.steps[l]) continue;
      if (r.p->failed[l]) {
        r.failed[l] = 1;
        r.results[l].status = {false, "fast solver: singular wheel coupling at t = " + std::to_string(time) + " s"};
        continue;
      }
      r.record(l, time);
      if ((step % kFiniteCheckEvery == 0 || step == r.steps[l]) && !r.finite(l)) {
        r.failed[l] = 1;
        r.results[l].status = {false, "fast solver: non-finite state at t = " + std::to_string(time) + " s"};
        continue;
      }
      r.observe(l, time);
    }
    if (r.options->progress && (step % 256 == 0 || step == r.p->max_steps)) r.options->progress(step, r.p->max_steps);
  }
};

}  // namespace

std::size_t FastCrossingBatch::simd_width() { return lanes::kernel(simd::active()).pack_width(/*lanes=*/2); }

FastCrossingBatch::FastCrossingBatch(const System& structure, const NewmarkOptions& newmark)
    : track_(structure.params().track),
      bridge_(structure.params().bridge),
      newmark_(newmark),
      n_s_(structure.structure_size()) {
  const NewmarkCoefficients nm(newmark);
  const SparseMatrix A = nm.cM * structure.M0() + nm.cC * structure.C0() + nm.cK * structure.K0();
  const SparseMatrix A_ss = A.topLeftCorner(n_s_, n_s_);
  if (!chol_.factorize(A_ss)) {
    status_ = {false, "fast solver: track-bridge matrix: " + chol_.message()};
    return;
  }
  K_ss_ = structure.K0().topLeftCorner(n_s_, n_s_);
  const SparseMatrix C_ss = structure.C0().topLeftCorner(n_s_, n_s_);
  K_rows_ = nonzero_rows(K_ss_);
  C_rows_ = nonzero_rows(C_ss);
  for (int e = 0; e < structure.bridge_mesh().elements; ++e) element_factor_.push_back(structure.bridge_element_factor(e));

  // A_ss^{-1} between the DOFs the low-rank columns touch: the beam the
  // wheels roll on and the bridge (damage), each once.
  std::vector<int> coupled;
  coupled_index_.assign(static_cast<std::size_t>(n_s_) + 1, -1);
  for (const BeamMesh* beam : {&structure.contact_beam(), &structure.bridge_mesh()})
    for (std::size_t i = 0; i < beam->w_dof.size(); ++i)
      for (int d : {beam->w_dof[i], beam->theta_dof[i]})
        if (d >= 0 && coupled_index_[d] < 0) {
          coupled_index_[d] = static_cast<std::int64_t>(coupled.size());
          coupled.push_back(d);
        }
  coupled_index_[n_s_] = 0;  // the zero row: its columns always carry weight 0
  for (auto& c : coupled_index_) c = std::max<std::int64_t>(c, 0);
  nc_ = coupled.size();
  if (nc_ > kMaxCoupledDofs) {
    status_ = {false, "fast solver: " + std::to_string(nc_) + " rail and bridge DOFs would need a " +
                          std::to_string(nc_ * nc_ * sizeof(double) >> 20) + " MiB inverse block (at most " +
                          std::to_string(kMaxCoupledDofs) + " DOFs, 512 MiB): coarsen track.rail_mesh or bridge.mesh, "
                          "shorten the track, or use simulation.solver = \"reference\""};
    return;
  }
  P_.assign(nc_ * nc_, 0.0);
  constexpr std::size_t B = 8;  // right-hand sides per batched solve
  std::vector<double> x(static_cast<std::size_t>(n_s_) * B);
  for (std::size_t k0 = 0; k0 < nc_; k0 += B) {
    std::fill(x.begin(), x.end(), 0.0);
    for (std::size_t l = 0; l < B && k0 + l < nc_; ++l) x[coupled[k0 + l] * B + l] = 1.0;
    chol_.solve_in_place(x.data(), B);
    for (std::size_t l = 0; l < B && k0 + l < nc_; ++l)
      for (std::size_t k = 0; k < nc_; ++k) P_[k * nc_ + k0 + l] = x[coupled[k] * B + l];
  }
  // Symmetric by construction; make it so to the bit, so that one gathered
  // block serves a pair of columns both ways.
  for (std::size_t i = 0; i < nc_; ++i)
    for (std::size_t j = i + 1; j < nc_; ++j) P_[j * nc_ + i] = P_[i * nc_ + j];
}

double FastCrossingBatch::flops_per_lane_step(const System& lane, double t) const {
  // The columns of the update the kernel works on at t: the wheels on the
  // contact beam and the lane's damage columns; the sweeps' partial rows
  // start or stop at the lowest structure row they touch.
  const BeamMesh& beam = lane.contact_beam();
  int lowest = n_s_, on = 0;
  for (const Wheel& w : lane.wheels()) {
    const double x = lane.front_position(t) - w.offset;
    if (!beam.contains(x)) continue;
    ++on;
    for (const int dof : beam.element_dofs(beam.locate(x).first))
      if (dof >= 0) lowest = std::min(lowest, dof);
  }
  const std::vector<DamageColumn> damage = damage_columns(lane, element_factor_);
  for (const DamageColumn& c : damage)
    for (const int dof : c.dofs)
      if (dof >= 0) lowest = std::min(lowest, dof);
  // Stored entries of L: all, in rows from `lowest` (the second forward
  // sweep), in columns from `lowest` (the first backward sweep). Two flops
  // an entry, one a row for D^{-1} in the backward sweeps; the register
  // window's zero slots are not counted.
  const linalg::SkylineView f = chol_.view();
  double all = 0, rows_from = 0, cols_from = 0;
  for (int i = 0; i < f.n; ++i) {
    all += i - f.first[i];
    if (i >= lowest) rows_from += i - f.first[i];
    cols_from += std::max(0, i - std::max(f.first[i], lowest));
  }
  const double n = n_s_, tail = n - lowest;
  const double solves = 2 * all + (2 * cols_from + tail) + 2 * rows_from + (2 * all + n);
  const double matvec = 2.0 * static_cast<double>(K_rows_.nonZeros() + C_rows_.nonZeros());
  const double newmark = 6 * n + 4 * n;  // predictors, correctors
  const double W = static_cast<double>(lane.wheels().size()), nv = lane.vehicle_size();
  const double Wa = on, R = on + static_cast<double>(damage.size());
  // Capacitance: 48 a pair of columns (both orders), the G term (a car's
  // four wheels), its LU and solve; the Woodbury sums; the vehicle's sparse
  // products counted dense; the wheels' terms.
  const double coupling = 48 * R * R + 8 * Wa * R + 2.0 / 3.0 * R * R * R + 2 * R * R + 24 * R + 8 * Wa +
                          8 * nv * nv + 8 * nv * W + 60.0 * W;
  return solves + matvec + newmark + coupling;
}

bool FastCrossingBatch::accepts(const System& s) const {
  return s.structure_size() == n_s_ && s.params().track == track_ &&
         undamaged(s.params().bridge) == undamaged(bridge_);
}

std::vector<CrossingResult> FastCrossingBatch::run(std::span<const System* const> systems,
                                                   std::span<const irregularity::Profile* const> profiles,
                                                   const CrossingOptions& options, bool simd) const {
  return run_impl(systems, profiles, options, simd, nullptr);
}

std::vector<CrossingResult> FastCrossingBatch::run_with_loop(std::span<const System* const> systems,
                                                             std::span<const irregularity::Profile* const> profiles,
                                                             const CrossingOptions& options, const TimeLoop& loop) const {
  if (options.observer)
    throw std::invalid_argument("fast solver: an observer needs the CPU lane kernel (FastCrossingBatch::run)");
  return run_impl(systems, profiles, options, /*simd=*/false, &loop);
}

std::vector<CrossingResult> FastCrossingBatch::run_impl(std::span<const System* const> systems,
                                                        std::span<const irregularity::Profile* const> profiles,
                                                        const CrossingOptions& options, bool simd,
                                                        const TimeLoop* loop) const {
  if (systems.empty() || systems.size() != profiles.size())
    throw std::invalid_argument("fast solver: need one profile per lane and at least one lane");
  for (const System* s : systems)
    if (!accepts(*s))
      throw std::invalid_argument("fast solver: every lane must share the batch's track and bridge (damage aside)");
  if (options.newmark.dt != newmark_.dt || options.newmark.gamma != newmark_.gamma ||
      options.newmark.beta != newmark_.beta)
    throw std::invalid_argument("fast solver: Newmark options differ from those it was factorised for");
  if (options.observer && systems.size() > 1)
    throw std::invalid_argument("fast solver: an observer sees one crossing: run one lane (got " +
                                std::to_string(systems.size()) + ")");
  const simd::InstructionSet isa = options.instruction_set ? *options.instruction_set : simd::active();
  const auto start = std::chrono::steady_clock::now();
  const std::size_t L = systems.size();
  if (!status_.ok) {
    std::vector<CrossingResult> failed(L);
    for (auto& r : failed) r.status = status_;
    return failed;
  }
  const NewmarkCoefficients nm(options.newmark);

  // ---- set-up: the lanes' data, lane-innermost (allocation happens here only) ----
  lanes::LaneBatch p;
  p.L = L;
  p.scalar = !simd;
  const std::size_t w = simd ? lanes::kernel(isa).pack_width(L) : 1;
  const std::size_t Lp = (L + w - 1) / w * w;
  p.Lp = Lp;
  p.ns = static_cast<std::size_t>(n_s_);
  auto lane_of = [&](std::size_t l) { return l < L ? l : 0; };  // padding lanes repeat lane 0
  std::vector<std::vector<DamageColumn>> damage(L);
  for (std::size_t l = 0; l < L; ++l) {
    const System& s = *systems[l];
    p.W = std::max(p.W, static_cast<int>(s.wheels().size()));
    p.nv = std::max(p.nv, s.vehicle_size());
    damage[l] = damage_columns(s, element_factor_);
    // A lane of the factorised bridge is assembled from the same parameters.
    if (!(s.params().bridge == bridge_)) check_damage(s, damage[l], K_ss_);
  }
  int D = 0;
  for (const auto& d : damage) D = std::max(D, static_cast<int>(d.size()));
  p.R = p.W + D;
  const std::size_t W = static_cast<std::size_t>(p.W), nv = static_cast<std::size_t>(p.nv);
  const std::size_t nd = static_cast<std::size_t>(D), n1 = (p.ns + 1) * Lp;
  p.factor = chol_.view();
  p.K = csr_view(K_rows_);
  p.C = csr_view(C_rows_);
  p.matvec = linalg::slice_rows(p.K, p.C, static_cast<int>(p.ns), static_cast<std::int64_t>(Lp));
  p.P = P_.data();
  p.nc = nc_;
  p.coupled = coupled_index_.data();
  p.dt = nm.dt;
  p.pred_a = nm.dt * nm.dt * (0.5 - nm.beta);
  p.pred_v = nm.dt * (1.0 - nm.gamma);
  p.cM = nm.cM;
  p.cC = nm.cC;
  p.cK = nm.cK;
  const BeamMesh& beam = systems[0]->contact_beam();
  p.beam_x0 = beam.x0;
  p.beam_h = beam.h;
  p.beam_elements = beam.elements;
  p.beam_w = beam.w_dof.data();
  p.beam_theta = beam.theta_dof.data();
  p.profile.resize(Lp);
  p.speed.assign(Lp, 0.0);
  p.gravity.assign(Lp, 0.0);
  for (std::vector<double>* x : {&p.wheel_offset, &p.wheel_mass, &p.wheel_k, &p.wheel_c, &p.wheel_force, &p.wheel_exists})
    x->assign(W * Lp, 0.0);
  p.E.assign(nv * W * Lp, 0.0);
  p.G.assign(W * W * Lp, 0.0);
  p.damage_dof.assign(nd * 4 * Lp, static_cast<std::int64_t>(p.ns));
  p.damage_phi.assign(nd * 4 * Lp, 0.0);
  p.damage_lambda.assign(nd * Lp, 0.0);
  for (std::vector<double>* x : {&p.K_vv, &p.C_vv, &p.A_vv_inv}) x->assign(nv * nv * Lp, 0.0);
  p.F_v.assign(nv * Lp, 0.0);
  for (std::vector<double>* x : {&p.u, &p.v, &p.a}) x->assign(n1, 0.0);
  for (std::vector<double>* x : {&p.u_v, &p.v_v, &p.a_v}) x->assign(nv * Lp, 0.0);
  p.failed.assign(Lp, 0);

  Records rec;
  rec.p = &p;
  rec.L = L;
  rec.options = &options;
  rec.sys.resize(Lp);
  rec.steps.assign(Lp, 0);
  rec.results.resize(L);
  rec.failed.assign(L, 0);
  // Every lane's set-up writes its own lane of each array (and its own
  // record), so the lanes can be set up at once (options.for_each_lane);
  // the padding lanes reuse lane 0's equilibrium afterwards.
  InitialState first;  // lane 0's equilibrium (two sparse LUs), reused by the padding lanes
  auto set_up_lane = [&](std::size_t l) {
    const std::size_t from = lane_of(l);
    const System& s = *systems[from];
    rec.sys[l] = &s;
    p.profile[l] = profiles[from];
    p.speed[l] = s.speed();
    p.gravity[l] = s.params().vehicle.gravity;
    const long steps = crossing_steps(s, options);
    rec.steps[l] = steps;
    const int n_v = s.vehicle_size();
    const auto& wheels = s.wheels();
    Eigen::MatrixXd E = Eigen::MatrixXd::Zero(n_v, static_cast<Eigen::Index>(wheels.size()));
    for (std::size_t i = 0; i < wheels.size(); ++i) {
      const std::size_t at = i * Lp + l;
      p.wheel_offset[at] = wheels[i].offset;
      p.wheel_mass[at] = wheels[i].mass;
      p.wheel_k[at] = wheels[i].stiffness;
      p.wheel_c[at] = wheels[i].damping;
      p.wheel_force[at] = wheels[i].external_force;
      p.wheel_exists[at] = 1.0;
      for (auto [j, c] : wheels[i].attachment.terms) E(j - n_s_, static_cast<Eigen::Index>(i)) += c;
    }
    if (n_v > 0) {
      const Eigen::MatrixXd M = dense_block(s.M0(), n_s_, n_v), C = dense_block(s.C0(), n_s_, n_v),
                            K = dense_block(s.K0(), n_s_, n_v);
      const Eigen::LLT<Eigen::MatrixXd> A_vv(nm.cM * M + nm.cC * C + nm.cK * K);
      const Eigen::MatrixXd A_inv = A_vv.solve(Eigen::MatrixXd::Identity(n_v, n_v));
      const Eigen::MatrixXd G = E.transpose() * A_inv * E;
      for (int j = 0; j < n_v; ++j) {
        p.F_v[static_cast<std::size_t>(j) * Lp + l] = s.F0()(n_s_ + j);
        for (int k = 0; k < n_v; ++k) {
          const std::size_t at = (static_cast<std::size_t>(j) * nv + k) * Lp + l;
          p.K_vv[at] = K(j, k);
          p.C_vv[at] = C(j, k);
          p.A_vv_inv[at] = A_inv(j, k);
        }
        for (std::size_t i = 0; i < wheels.size(); ++i) p.E[(static_cast<std::size_t>(j) * W + i) * Lp + l] = E(j, i);
      }
      for (std::size_t i = 0; i < wheels.size(); ++i)
        for (std::size_t i2 = 0; i2 < wheels.size(); ++i2) p.G[(i * W + i2) * Lp + l] = G(i, i2);
    }
    const auto& dmg = damage[from];
    for (std::size_t c = 0; c < dmg.size(); ++c) {
      p.damage_lambda[c * Lp + l] = dmg[c].lambda;
      for (int a = 0; a < 4; ++a) {
        const std::size_t at = (c * 4 + a) * Lp + l;
        p.damage_dof[at] = dmg[c].dofs[a] >= 0 ? dmg[c].dofs[a] : static_cast<std::int64_t>(p.ns);
        p.damage_phi[at] = dmg[c].phi[a];
      }
    }
    if (l < L) {
      rec.results[l].steps = steps;
      rec.results[l].record.names = record_names(s);
      rec.results[l].record.data.reserve(static_cast<std::size_t>(steps + 1) * rec.results[l].record.names.size());
    }
    InitialState own;
    if (l < L) own = initial_state(s, *profiles[from]);
    if (l == 0) first = own;
    const InitialState& init = l < L ? own : first;
    if (!init.status.ok) {
      if (l < L) {
        rec.failed[l] = 1;
        rec.results[l].status = {false, "fast solver: " + init.status.message};
      }
      return;
    }
    for (std::size_t i = 0; i < p.ns; ++i) {
      p.u[i * Lp + l] = init.u[static_cast<Eigen::Index>(i)];
      p.v[i * Lp + l] = init.v[static_cast<Eigen::Index>(i)];
      p.a[i * Lp + l] = init.a[static_cast<Eigen::Index>(i)];
    }
    for (int j = 0; j < n_v; ++j) {
      p.u_v[static_cast<std::size_t>(j) * Lp + l] = init.u[n_s_ + j];
      p.v_v[static_cast<std::size_t>(j) * Lp + l] = init.v[n_s_ + j];
      p.a_v[static_cast<std::size_t>(j) * Lp + l] = init.a[n_s_ + j];
    }
  };
  if (options.for_each_lane) options.for_each_lane(L, set_up_lane);
  else
    for (std::size_t l = 0; l < L; ++l) set_up_lane(l);
  for (std::size_t l = L; l < Lp; ++l) set_up_lane(l);
  for (std::size_t l = 0; l < Lp; ++l) p.max_steps = std::max(p.max_steps, rec.steps[l]);
  // What Records reads of the structure's state: the probes' rows at every
  // step; all of it for the finiteness checks (every 256 steps and at a
  // lane's last) and for an observer.
  p.full_state_always = static_cast<bool>(options.observer);
  p.full_state_every = Records::kFiniteCheckEvery;
  p.full_state_steps.assign(rec.steps.begin(), rec.steps.begin() + static_cast<std::ptrdiff_t>(L));
  std::sort(p.full_state_steps.begin(), p.full_state_steps.end());
  p.full_state_steps.erase(std::unique(p.full_state_steps.begin(), p.full_state_steps.end()), p.full_state_steps.end());
  p.watched.clear();
  for (std::size_t l = 0; l < L; ++l)
    for (const Probe& probe : systems[l]->probes())
      for (auto [i, w] : probe.weights.terms)
        if (static_cast<std::size_t>(i) < p.ns) p.watched.push_back(i);
  std::sort(p.watched.begin(), p.watched.end());
  p.watched.erase(std::unique(p.watched.begin(), p.watched.end()), p.watched.end());
  // The lanes' common patterns of the vehicle matrices and of G.
  auto pattern = [&](std::size_t n, std::initializer_list<const std::vector<double>*> ms, std::vector<int>& start,
                     std::vector<int>& col) {
    start.assign(n + 1, 0);
    col.clear();
    for (std::size_t j = 0; j < n; ++j) {
      for (std::size_t k = 0; k < n; ++k) {
        bool any = false;
        for (const std::vector<double>* m : ms)
          for (std::size_t l = 0; l < Lp && !any; ++l) any = (*m)[(j * n + k) * Lp + l] != 0.0;
        if (any) col.push_back(static_cast<int>(k));
      }
      start[j + 1] = static_cast<int>(col.size());
    }
  };
  pattern(nv, {&p.K_vv, &p.C_vv, &p.A_vv_inv}, p.vehicle_start, p.vehicle_col);
  pattern(W, {&p.G}, p.g_start, p.g_col);
  if (!loop) {  // a time loop of its own keeps its own scratch
    std::size_t doubles = 0, indices = 0;
    lanes::kernel(isa).scratch_sizes(p, doubles, indices);
    // At least one huge page: the step walks all of it (four structure
    // vectors and the blocks' data, ~0.6 MB at 8 lanes, 1.1 MB at 16), and on
    // 4 KiB pages its 150-300 pages miss the first-level TLB all the time:
    // on one 2 MiB page the 8-lane step is 1.24x faster (docs/performance.md).
    p.scratch.reserve(std::max(doubles, HugePageAllocator<double>::kHugePage / sizeof(double)));
    p.scratch.assign(doubles, 0.0);
    p.iscratch.assign(indices, 0);
  }
  if (options.observer)
    for (Eigen::VectorXd* x : {&rec.seen_u, &rec.seen_v, &rec.seen_a}) x->setZero(systems[0]->size());
  for (std::size_t l = 0; l < L; ++l)
    if (!rec.failed[l]) {
      rec.record(l, 0.0);
      rec.observe(l, 0.0);
    }
  p.after_step = &Records::after_step;
  p.context = &rec;

  // ---- time loop: the instruction set's kernel; no allocation in it ----
  if (loop) (*loop)(p, systems);
  else lanes::kernel(isa).run(p);

  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  for (auto& r : rec.results) r.wall_seconds = wall;
  return std::move(rec.results);
}

CrossingResult simulate_fast(const System& system, const irregularity::Profile& profile,
                             const CrossingOptions& options) {
  const FastCrossingBatch batch(system, options.newmark);
  const System* s = &system;
  const irregularity::Profile* p = &profile;
  return std::move(batch.run({&s, 1}, {&p, 1}, options).front());
}

}  // namespace driveby::vtbi
