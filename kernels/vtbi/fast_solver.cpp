#include "kernels/vtbi/fast_solver.hpp"

#include "kernels/linalg/lane_packs.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace driveby::vtbi {

namespace {

using linalg::detail::PackTraits;

/// What one lane owns: its vehicle (dense, tiny), its wheels' moving terms
/// and the scratch of the low-rank update, all sized before the time loop.
/// `sys` and `profile` are the caller's, borrowed for the run.
struct Lane {
  const System* sys = nullptr;
  const irregularity::Profile* profile = nullptr;
  long steps = 0;
  int n_v = 0, W = 0;
  Eigen::MatrixXd M_vv, C_vv, K_vv;
  Eigen::LLT<Eigen::MatrixXd> A_vv;
  Eigen::VectorXd F_v;
  std::vector<std::vector<std::pair<int, double>>> e;  // attachments, vehicle-local indices
  Eigen::MatrixXd G;                                   // e_w^T A_vv^{-1} e_w'
  Eigen::VectorXd u_v, v_v, a_v, p_v, q_v, r_v, z;  // p, q: predictors u~, v~
  std::vector<WheelState> states;
  std::vector<MovingWheelTerms> terms;
  std::vector<Vec4> a_row, b_row;
  std::vector<double> kappa;
  std::vector<std::array<int, 4>> local;  // wheel DOF -> index in J (or -1)
  std::vector<int> J;                     // structure DOFs touched by wheels this step
  std::vector<int> local_of;              // structure DOF -> index in J, or -1
  Eigen::MatrixXd V, PU, cap;  // V (|J| x W) = (V^T)^T, so that every loop walks J contiguously
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  Eigen::VectorXd s, t;
  CrossingResult result;
  bool failed = false;
};

/// K_ss and C_ss on their merged pattern (CSR), for one pass of K u~ + C v~.
struct MergedRows {
  std::vector<int> start, col;
  std::vector<double> k, c;
};

/// Everything one run works on, allocated before the time loop. Structure
/// vectors hold all lanes interleaved: DOF i of lane l at x[i * Lp + l].
struct Workspace {
  std::size_t L = 0, Lp = 0, ns = 0;  // lanes, lanes padded to the pack width, structure DOFs
  std::vector<Lane> lanes;
  std::vector<double> u, v, a, un, P, Q, r, y;  // P, Q: predictors u~, v~; un: new acceleration
  MergedRows kc;
  long max_steps = 0;
  Eigen::VectorXd seen_u, seen_v, seen_a;  // the observed lane's full state (observer only)

  double& at(std::vector<double>& x, int dof, std::size_t l) const { return x[static_cast<std::size_t>(dof) * Lp + l]; }
  double at(const std::vector<double>& x, int dof, std::size_t l) const {
    return x[static_cast<std::size_t>(dof) * Lp + l];
  }
};

Eigen::MatrixXd dense_block(const SparseMatrix& A, int first, int size) {
  return Eigen::MatrixXd(A.block(first, first, size, size));
}

MergedRows merged_rows(const SparseMatrix& K, const SparseMatrix& C) {
  const std::size_t ns = static_cast<std::size_t>(K.rows());
  MergedRows m;
  m.start.assign(ns + 1, 0);
  const Eigen::SparseMatrix<double, Eigen::RowMajor> pattern = (K + C).eval();
  for (std::size_t i = 0; i < ns; ++i) {
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(pattern, static_cast<int>(i)); it; ++it) {
      m.col.push_back(static_cast<int>(it.col()));
      m.k.push_back(K.coeff(static_cast<int>(i), static_cast<int>(it.col())));
      m.c.push_back(C.coeff(static_cast<int>(i), static_cast<int>(it.col())));
    }
    m.start[i + 1] = static_cast<int>(m.col.size());
  }
  return m;
}

/// Sizes lane l's scratch for its vehicle and wheels and sets its state to
/// the t = 0 equilibrium (or marks it failed).
void set_up_lane(Workspace& ws, std::size_t l, const System& s, const irregularity::Profile& profile,
                 const CrossingOptions& options, const NewmarkCoefficients& nm) {
  const int n_s = static_cast<int>(ws.ns);
  Lane& ln = ws.lanes[l];
  ln.sys = &s;
  ln.profile = &profile;
  ln.steps = crossing_steps(s, options);
  ws.max_steps = std::max(ws.max_steps, ln.steps);
  ln.n_v = s.vehicle_size();
  ln.W = static_cast<int>(s.wheels().size());
  ln.M_vv = dense_block(s.M0(), n_s, ln.n_v);
  ln.C_vv = dense_block(s.C0(), n_s, ln.n_v);
  ln.K_vv = dense_block(s.K0(), n_s, ln.n_v);
  const Eigen::MatrixXd A_vv = nm.cM * ln.M_vv + nm.cC * ln.C_vv + nm.cK * ln.K_vv;
  if (ln.n_v > 0) ln.A_vv.compute(A_vv);
  ln.F_v = s.F0().tail(ln.n_v);
  ln.e.resize(ln.W);
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(ln.n_v, ln.W);
  for (int i = 0; i < ln.W; ++i)
    for (auto [j, c] : s.wheels()[i].attachment.terms) {
      ln.e[i].emplace_back(j - n_s, c);
      E(j - n_s, i) += c;
    }
  ln.G = ln.n_v > 0 ? Eigen::MatrixXd(E.transpose() * ln.A_vv.solve(E)) : Eigen::MatrixXd::Zero(ln.W, ln.W);
  for (Eigen::VectorXd* vec : {&ln.u_v, &ln.v_v, &ln.a_v, &ln.p_v, &ln.q_v, &ln.r_v, &ln.z}) vec->setZero(ln.n_v);
  ln.states.resize(ln.W);
  ln.terms.resize(ln.W);
  ln.a_row.resize(ln.W);
  ln.b_row.resize(ln.W);
  ln.kappa.resize(ln.W);
  ln.local.resize(ln.W);
  ln.J.reserve(4 * ln.W);
  ln.local_of.assign(ws.ns, -1);
  ln.V.setZero(4 * ln.W, ln.W);
  ln.PU.setZero(4 * ln.W, ln.W);
  ln.cap.setZero(ln.W, ln.W);
  ln.lu = Eigen::PartialPivLU<Eigen::MatrixXd>(ln.W);
  ln.s.setZero(ln.W);
  ln.t.setZero(ln.W);
  ln.result.steps = ln.steps;
  ln.result.record.names = record_names(s);
  ln.result.record.data.reserve(static_cast<std::size_t>(ln.steps + 1) * ln.result.record.names.size());

  InitialState init = initial_state(s, profile);
  if (!init.status.ok) {
    ln.failed = true;
    ln.result.status = {false, "fast solver: " + init.status.message};
    return;
  }
  for (std::size_t i = 0; i < ws.ns; ++i) {
    ws.u[i * ws.Lp + l] = init.u[i];
    ws.v[i * ws.Lp + l] = init.v[i];
    ws.a[i * ws.Lp + l] = init.a[i];
  }
  ln.u_v = init.u.tail(ln.n_v);
  ln.v_v = init.v.tail(ln.n_v);
  ln.a_v = init.a.tail(ln.n_v);
}

/// Newmark predictors of the structure (P = u~, Q = v~), then
/// r = -(K_ss u~ + C_ss v~), all lanes at once.
template <class Pack>
void predict_structure(Workspace& ws, const NewmarkCoefficients& nm) {
  using T = PackTraits<Pack>;
  constexpr std::size_t w = T::width;
  const std::size_t ns = ws.ns, Lp = ws.Lp;
  for (std::size_t k = 0; k < ns * Lp; k += w) {
    const Pack uu = T::load(&ws.u[k]), vv = T::load(&ws.v[k]), aa = T::load(&ws.a[k]);
    Pack up, vp;
    nm.predict(uu, vv, aa, up, vp);
    T::store(&ws.P[k], up);
    T::store(&ws.Q[k], vp);
  }
  const MergedRows& kc = ws.kc;
  for (std::size_t i = 0; i < ns; ++i)
    for (std::size_t l0 = 0; l0 < Lp; l0 += w) {
      Pack ku(0.0), cv(0.0);  // two independent chains
      for (int k = kc.start[i]; k < kc.start[i + 1]; ++k) {
        const std::size_t j = static_cast<std::size_t>(kc.col[k]) * Lp + l0;
        ku = ku + Pack(kc.k[k]) * T::load(&ws.P[j]);
        cv = cv + Pack(kc.c[k]) * T::load(&ws.Q[j]);
      }
      T::store(&ws.r[i * Lp + l0], Pack(0.0) - (ku + cv));
    }
}

/// The moving coupling of lane l at `time`: its wheels' terms, their part of
/// the right-hand side, the vehicle eliminated, and the low-rank update
/// S = A_ss + U V^T with its capacitance I + V^T A_ss^{-1} U factorised.
void couple_lane(Workspace& ws, std::size_t l, double time, const NewmarkCoefficients& nm,
                 const Eigen::MatrixXd& P_cc, const std::vector<int>& contact_index) {
  Lane& ln = ws.lanes[l];
  const System& s = *ln.sys;
  const std::vector<double>& P = ws.P;
  const std::vector<double>& Q = ws.Q;
  std::vector<double>& r = ws.r;
  s.wheel_states(time, *ln.profile, ln.states);
  nm.predict(ln.u_v, ln.v_v, ln.a_v, ln.p_v, ln.q_v);
  ln.r_v = ln.F_v;  // products one by one: no temporaries
  ln.r_v.noalias() -= ln.K_vv * ln.p_v;
  ln.r_v.noalias() -= ln.C_vv * ln.q_v;
  ln.J.clear();
  for (int i = 0; i < ln.W; ++i) {
    const WheelState& st = ln.states[i];
    MovingWheelTerms& tm = ln.terms[i];
    tm = s.moving_terms(static_cast<std::size_t>(i), st);
    double fv = tm.f_vehicle;
    if (st.on_beam) {
      // Moving parts of F - C v~ - K u~ (P = u~, Q = v~).
      double ku = 0, cv = 0, kvu = 0, cvv = 0, eu = 0, ev = 0;
      for (int b = 0; b < 4; ++b) {
        const int d = st.dofs[b];
        if (d < 0) continue;
        ku += tm.k_row(b) * ws.at(P, d, l);
        cv += tm.c_row(b) * ws.at(Q, d, l);
        kvu += tm.kv_row(b) * ws.at(P, d, l);
        cvv += tm.cv_row(b) * ws.at(Q, d, l);
      }
      for (auto [j, c] : ln.e[i]) {
        eu += c * ln.p_v[j];
        ev += c * ln.q_v[j];
      }
      const double beam = tm.f_beam - (ku + tm.k_att * eu) - (cv + tm.c_att * ev);
      for (int b = 0; b < 4; ++b)
        if (st.dofs[b] >= 0) ws.at(r, st.dofs[b], l) += st.shape.N(b) * beam;
      fv -= kvu + cvv;
      ln.a_row[i] = nm.cM * tm.m_row + nm.cC * tm.c_row + nm.cK * tm.k_row;
      ln.b_row[i] = nm.cC * tm.cv_row + nm.cK * tm.kv_row;
      ln.kappa[i] = nm.cC * tm.c_att + nm.cK * tm.k_att;
      for (int b = 0; b < 4; ++b) {
        const int d = st.dofs[b];
        if (d < 0) {
          ln.local[i][b] = -1;
          continue;
        }
        if (ln.local_of[d] < 0) {
          ln.local_of[d] = static_cast<int>(ln.J.size());
          ln.J.push_back(d);
        }
        ln.local[i][b] = ln.local_of[d];
      }
    }
    for (auto [j, c] : ln.e[i]) ln.r_v[j] += c * fv;
  }
  if (ln.n_v > 0) {
    ln.z = ln.r_v;
    ln.A_vv.solveInPlace(ln.z);
  }
  const int nJ = static_cast<int>(ln.J.size());
  ln.V.topRows(nJ).setZero();
  for (int i = 0; i < ln.W; ++i) {
    const WheelState& st = ln.states[i];
    if (!st.on_beam) continue;
    double ez = 0;
    for (auto [j, c] : ln.e[i]) ez += c * ln.z[j];
    for (int b = 0; b < 4; ++b)
      if (st.dofs[b] >= 0) ws.at(r, st.dofs[b], l) -= st.shape.N(b) * ln.kappa[i] * ez;
    for (int b = 0; b < 4; ++b)
      if (ln.local[i][b] >= 0) ln.V(ln.local[i][b], i) += ln.a_row[i](b);
    for (int i2 = 0; i2 < ln.W; ++i2) {
      const double g = ln.G(i, i2);
      if (g == 0.0 || !ln.states[i2].on_beam) continue;
      for (int b = 0; b < 4; ++b)
        if (ln.local[i2][b] >= 0) ln.V(ln.local[i2][b], i) -= ln.kappa[i] * g * ln.b_row[i2](b);
    }
  }
  // PU = A_ss^{-1} U on the rows J; cap = I + V^T PU.
  for (int jj = 0; jj < nJ; ++jj) {
    const int cj = contact_index[ln.J[jj]];
    for (int i = 0; i < ln.W; ++i) {
      const WheelState& st = ln.states[i];
      double sum = 0;
      if (st.on_beam)
        for (int b = 0; b < 4; ++b)
          if (st.dofs[b] >= 0) sum += st.shape.N(b) * P_cc(cj, contact_index[st.dofs[b]]);
      ln.PU(jj, i) = sum;
    }
  }
  for (int i = 0; i < ln.W; ++i)
    for (int i2 = 0; i2 < ln.W; ++i2) {
      double sum = i == i2 ? 1.0 : 0.0;
      for (int jj = 0; jj < nJ; ++jj) sum += ln.V(jj, i) * ln.PU(jj, i2);
      ln.cap(i, i2) = sum;
    }
  ln.lu.compute(ln.cap);
  for (int d : ln.J) ln.local_of[d] = -1;
}

/// The Woodbury correction of lane l: with y = A_ss^{-1} r, r -= U t where
/// t = cap^{-1} V^T y, so that A_ss^{-1} r is then S^{-1} of the original r.
void woodbury_update_lane(Workspace& ws, std::size_t l) {
  Lane& ln = ws.lanes[l];
  const int nJ = static_cast<int>(ln.J.size());
  for (int i = 0; i < ln.W; ++i) {
    double sum = 0;
    for (int jj = 0; jj < nJ; ++jj) sum += ln.V(jj, i) * ws.at(ws.y, ln.J[jj], l);
    ln.s[i] = sum;
  }
  ln.t = ln.lu.solve(ln.s);
  for (int i = 0; i < ln.W; ++i) {
    const WheelState& st = ln.states[i];
    if (!st.on_beam) continue;
    for (int b = 0; b < 4; ++b)
      if (st.dofs[b] >= 0) ws.at(ws.r, st.dofs[b], l) -= st.shape.N(b) * ln.t[i];
  }
}

/// The new structure acceleration of every lane, un = S^{-1} r: two banded
/// solves of the shared factor around the per-lane Woodbury corrections.
template <class Pack>
void woodbury_solve(Workspace& ws, const linalg::SkylineCholesky& chol) {
  std::copy(ws.r.begin(), ws.r.end(), ws.y.begin());
  chol.solve_in_place<Pack>(ws.y.data(), ws.Lp);
  for (std::size_t l = 0; l < ws.Lp; ++l) woodbury_update_lane(ws, l);
  chol.solve_in_place<Pack>(ws.r.data(), ws.Lp);
  std::swap(ws.un, ws.r);
}

/// Newmark correctors: the vehicle's acceleration
/// a_v = A_vv^{-1} (r_v - sum_w e_w b_w^T un[d_w]) and state per lane, then
/// the structure's state, all lanes at once.
template <class Pack>
void correct_state(Workspace& ws, const NewmarkCoefficients& nm) {
  using T = PackTraits<Pack>;
  for (std::size_t l = 0; l < ws.Lp; ++l) {
    Lane& ln = ws.lanes[l];
    if (ln.n_v == 0) continue;
    for (int i = 0; i < ln.W; ++i) {
      const WheelState& st = ln.states[i];
      if (!st.on_beam) continue;
      double bu = 0;
      for (int b = 0; b < 4; ++b)
        if (st.dofs[b] >= 0) bu += ln.b_row[i](b) * ws.at(ws.un, st.dofs[b], l);
      for (auto [j, c] : ln.e[i]) ln.r_v[j] -= c * bu;
    }
    ln.a_v = ln.r_v;
    ln.A_vv.solveInPlace(ln.a_v);
    nm.correct(ln.p_v, ln.q_v, ln.a_v, ln.u_v, ln.v_v);
  }
  for (std::size_t k = 0; k < ws.ns * ws.Lp; k += T::width) {
    const Pack an = T::load(&ws.un[k]);
    Pack uu, vv;
    nm.correct(T::load(&ws.P[k]), T::load(&ws.Q[k]), an, uu, vv);
    T::store(&ws.u[k], uu);
    T::store(&ws.v[k], vv);
    T::store(&ws.a[k], an);
  }
}

/// Appends lane l's record row at t.
void record_row(Workspace& ws, std::size_t l, double t) {
  Lane& ln = ws.lanes[l];
  const int n_s = static_cast<int>(ws.ns);
  auto value = [&](Quantity q, int i) {
    if (i < n_s) {
      const std::vector<double>& x = q == Quantity::displacement ? ws.u : (q == Quantity::velocity ? ws.v : ws.a);
      return ws.at(x, i, l);
    }
    const Eigen::VectorXd& x = q == Quantity::displacement ? ln.u_v : (q == Quantity::velocity ? ln.v_v : ln.a_v);
    return x[i - n_s];
  };
  append_record_row(*ln.sys, t, value, ln.result.record.data);
}

/// Hands lane l's full state (structure DOFs, then vehicle) to the observer.
void observe(Workspace& ws, std::size_t l, double t, const CrossingOptions& options) {
  if (!options.observer) return;
  const Lane& ln = ws.lanes[l];
  for (std::size_t i = 0; i < ws.ns; ++i) {
    ws.seen_u[i] = ws.u[i * ws.Lp + l];
    ws.seen_v[i] = ws.v[i * ws.Lp + l];
    ws.seen_a[i] = ws.a[i * ws.Lp + l];
  }
  ws.seen_u.tail(ln.n_v) = ln.u_v;
  ws.seen_v.tail(ln.n_v) = ln.v_v;
  ws.seen_a.tail(ln.n_v) = ln.a_v;
  options.observer(t, ws.seen_u, ws.seen_v, ws.seen_a);
}

/// After step `step`: every live lane's record row, its finiteness check
/// (every 256 steps and at its last), the observer, progress.
void record_step(Workspace& ws, long step, double time, const CrossingOptions& options) {
  for (std::size_t l = 0; l < ws.L; ++l) {
    Lane& ln = ws.lanes[l];
    if (ln.failed || step > ln.steps) continue;
    record_row(ws, l, time);
    if (step % 256 == 0 || step == ln.steps) {
      bool finite = ln.u_v.allFinite();
      for (std::size_t i = 0; i < ws.ns && finite; ++i) finite = std::isfinite(ws.u[i * ws.Lp + l]);
      if (!finite) {
        ln.failed = true;
        ln.result.status = {false, "fast solver: non-finite state at t = " + std::to_string(time) + " s"};
        continue;
      }
    }
    observe(ws, l, time, options);
  }
  if (options.progress && (step % 256 == 0 || step == ws.max_steps)) options.progress(step, ws.max_steps);
}

}  // namespace

std::size_t FastCrossingBatch::simd_width() { return xsimd::batch<double>::size; }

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
  C_ss_ = structure.C0().topLeftCorner(n_s_, n_s_);
  kc_nonzeros_ = static_cast<std::size_t>(SparseMatrix(K_ss_ + C_ss_).nonZeros());

  // A_ss^{-1} between the DOFs of the beam the wheels roll on.
  const BeamMesh& beam = structure.contact_beam();
  std::vector<int> contact;
  for (std::size_t i = 0; i < beam.w_dof.size(); ++i)
    for (int d : {beam.w_dof[i], beam.theta_dof[i]})
      if (d >= 0) contact.push_back(d);
  contact_index_.assign(n_s_, -1);
  for (std::size_t k = 0; k < contact.size(); ++k) contact_index_[contact[k]] = static_cast<int>(k);
  const std::size_t nc = contact.size();
  P_cc_.resize(nc, nc);
  constexpr std::size_t B = 8;  // right-hand sides per batched solve
  std::vector<double> x(static_cast<std::size_t>(n_s_) * B);
  for (std::size_t k0 = 0; k0 < nc; k0 += B) {
    std::fill(x.begin(), x.end(), 0.0);
    for (std::size_t l = 0; l < B && k0 + l < nc; ++l) x[contact[k0 + l] * B + l] = 1.0;
    linalg::dispatch_lane_pack(B, true, [&](auto pack) {
      chol_.solve_in_place<decltype(pack)>(x.data(), B);
      return 0;
    });
    for (std::size_t l = 0; l < B && k0 + l < nc; ++l)
      for (std::size_t k = 0; k < nc; ++k) P_cc_(k, k0 + l) = x[contact[k] * B + l];
  }
}

double FastCrossingBatch::flops_per_lane_step(int W) const {
  const double n = n_s_, od = static_cast<double>(chol_.stored_off_diagonal());
  const double solves = 2 * (4 * od + 3 * n);         // forward 2 od + 2 n, backward 2 od + n
  const double matvec = 4.0 * static_cast<double>(kc_nonzeros_);
  const double newmark = 6 * n + 4 * n;                // predictors, correctors
  const double J = 4.0 * W;
  const double coupling = 8 * J * W + 2.0 * W * W * J + 2.0 / 3.0 * W * W * W + 4 * J * W;
  return solves + matvec + newmark + coupling;
}

bool FastCrossingBatch::accepts(const System& s) const {
  return s.structure_size() == n_s_ && s.params().track == track_ && s.params().bridge == bridge_;
}

std::vector<CrossingResult> FastCrossingBatch::run(std::span<const System* const> lanes,
                                                   std::span<const irregularity::Profile* const> profiles,
                                                   const CrossingOptions& options, bool simd) const {
  if (lanes.empty() || lanes.size() != profiles.size())
    throw std::invalid_argument("fast solver: need one profile per lane and at least one lane");
  for (const System* s : lanes) {
    if (!accepts(*s))
      throw std::invalid_argument("fast solver: every lane must share the batch's track and bridge");
  }
  if (options.newmark.dt != newmark_.dt || options.newmark.gamma != newmark_.gamma ||
      options.newmark.beta != newmark_.beta)
    throw std::invalid_argument("fast solver: Newmark options differ from those it was factorised for");
  if (options.observer && lanes.size() > 1)
    throw std::invalid_argument("fast solver: an observer sees one crossing: run one lane (got " +
                                std::to_string(lanes.size()) + ")");
  return linalg::dispatch_lane_pack(lanes.size(), simd, [&](auto pack) {
    using Pack = decltype(pack);
    const std::size_t width = linalg::pack_width<Pack>();
    const std::size_t padded = (lanes.size() + width - 1) / width * width;
    return run_impl<Pack>(lanes, profiles, options, padded);
  });
}

template <class Pack>
std::vector<CrossingResult> FastCrossingBatch::run_impl(std::span<const System* const> systems,
                                                        std::span<const irregularity::Profile* const> profiles,
                                                        const CrossingOptions& options, std::size_t Lp) const {
  const auto start = std::chrono::steady_clock::now();
  const NewmarkCoefficients nm(options.newmark);
  const std::size_t L = systems.size();
  if (!status_.ok) {
    std::vector<CrossingResult> failed(L);
    for (auto& r : failed) r.status = status_;
    return failed;
  }

  // ---- set-up: lanes and scratch (allocation happens here only) ----
  Workspace ws;
  ws.L = L;
  ws.Lp = Lp;
  ws.ns = static_cast<std::size_t>(n_s_);
  ws.lanes.resize(Lp);
  for (std::vector<double>* x : {&ws.u, &ws.v, &ws.a, &ws.un, &ws.P, &ws.Q, &ws.r, &ws.y}) x->assign(ws.ns * Lp, 0.0);
  for (std::size_t l = 0; l < Lp; ++l) {
    const std::size_t from = l < L ? l : 0;  // padding lanes repeat lane 0
    set_up_lane(ws, l, *systems[from], *profiles[from], options, nm);
  }
  ws.kc = merged_rows(K_ss_, C_ss_);
  if (options.observer)
    for (Eigen::VectorXd* x : {&ws.seen_u, &ws.seen_v, &ws.seen_a}) x->setZero(systems[0]->size());
  for (std::size_t l = 0; l < L; ++l)
    if (!ws.lanes[l].failed) {
      record_row(ws, l, 0.0);
      observe(ws, l, 0.0, options);
    }

  // ---- time loop: no allocation below ----
  for (long step = 1; step <= ws.max_steps; ++step) {
    const double time = static_cast<double>(step) * nm.dt;
    predict_structure<Pack>(ws, nm);
    for (std::size_t l = 0; l < Lp; ++l) couple_lane(ws, l, time, nm, P_cc_, contact_index_);
    woodbury_solve<Pack>(ws, chol_);
    correct_state<Pack>(ws, nm);
    record_step(ws, step, time, options);
  }

  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::vector<CrossingResult> out;
  out.reserve(L);
  for (std::size_t l = 0; l < L; ++l) {
    ws.lanes[l].result.wall_seconds = wall;
    out.push_back(std::move(ws.lanes[l].result));
  }
  return out;
}

CrossingResult simulate_fast(const System& system, const irregularity::Profile& profile,
                             const CrossingOptions& options) {
  const FastCrossingBatch batch(system, options.newmark);
  const System* s = &system;
  const irregularity::Profile* p = &profile;
  return std::move(batch.run({&s, 1}, {&p, 1}, options).front());
}

}  // namespace driveby::vtbi
