#include "kernels/vtbi/portable_batch.hpp"

#include "kernels/vtbi/fast_solver_lanes.hpp"

#include <algorithm>

namespace driveby::vtbi {

step::StepView step_view(lanes::LaneBatch& p, StepData& data) {
  const std::size_t Lp = p.Lp, n1 = (p.ns + 1) * Lp;
  // One copy of each distinct profile's grid (lanes of one sample share theirs).
  std::vector<const irregularity::Profile*> seen;
  std::vector<std::int64_t> first_of;
  data.node_first.assign(Lp, 0);
  data.node_count.assign(Lp, 0);
  data.node_x0.assign(Lp, 0.0);
  data.node_h.assign(Lp, 1.0);
  data.nodes.clear();
  for (std::size_t l = 0; l < Lp; ++l) {
    const irregularity::Profile* prof = p.profile[l];
    auto it = std::find(seen.begin(), seen.end(), prof);
    std::int64_t first = 0;
    if (it == seen.end()) {
      first = static_cast<std::int64_t>(data.nodes.size());
      for (std::size_t k = 0; k < prof->grid_size(); ++k) data.nodes.push_back(prof->node(k));
      seen.push_back(prof);
      first_of.push_back(first);
    } else {
      first = first_of[static_cast<std::size_t>(it - seen.begin())];
    }
    data.node_first[l] = first;
    data.node_count[l] = static_cast<std::int64_t>(prof->grid_size());
    data.node_x0[l] = prof->x_begin();
    data.node_h[l] = prof->grid_step();
  }
  if (data.nodes.empty()) data.nodes.resize(1);  // a valid pointer for flat profiles
  const step::Layout layout(p.W, p.R, p.nv);
  data.vectors.assign(5 * n1, 0.0);
  data.d.assign(static_cast<std::size_t>(layout.doubles) * Lp, 0.0);
  data.i.assign(static_cast<std::size_t>(layout.indices) * Lp, 0);

  step::StepView v;
  v.Lp = static_cast<std::int64_t>(Lp);
  v.ns = static_cast<int>(p.ns);
  v.W = p.W;
  v.R = p.R;
  v.nv = p.nv;
  v.nc = static_cast<std::int64_t>(p.nc);
  v.factor = p.factor;
  v.K = p.K;
  v.C = p.C;
  v.P = p.P;
  v.coupled = p.coupled;
  v.dt = p.dt;
  v.pred_a = p.pred_a;
  v.pred_v = p.pred_v;
  v.cM = p.cM;
  v.cC = p.cC;
  v.cK = p.cK;
  v.beam_x0 = p.beam_x0;
  v.beam_h = p.beam_h;
  v.beam_elements = p.beam_elements;
  v.beam_w = p.beam_w;
  v.beam_theta = p.beam_theta;
  v.vehicle_start = p.vehicle_start.data();
  v.vehicle_col = p.vehicle_col.data();
  v.g_start = p.g_start.data();
  v.g_col = p.g_col.data();
  v.speed = p.speed.data();
  v.gravity = p.gravity.data();
  v.wheel_offset = p.wheel_offset.data();
  v.wheel_mass = p.wheel_mass.data();
  v.wheel_k = p.wheel_k.data();
  v.wheel_c = p.wheel_c.data();
  v.wheel_force = p.wheel_force.data();
  v.wheel_exists = p.wheel_exists.data();
  v.E = p.E.data();
  v.G = p.G.data();
  v.damage_dof = p.damage_dof.data();
  v.damage_phi = p.damage_phi.data();
  v.damage_lambda = p.damage_lambda.data();
  v.K_vv = p.K_vv.data();
  v.C_vv = p.C_vv.data();
  v.A_vv_inv = p.A_vv_inv.data();
  v.F_v = p.F_v.data();
  v.nodes = data.nodes.data();
  v.node_first = data.node_first.data();
  v.node_count = data.node_count.data();
  v.node_x0 = data.node_x0.data();
  v.node_h = data.node_h.data();
  v.u = p.u.data();
  v.v = p.v.data();
  v.a = p.a.data();
  v.u_v = p.u_v.data();
  v.v_v = p.v_v.data();
  v.a_v = p.a_v.data();
  v.pu = data.vectors.data();
  v.pv = v.pu + n1;
  v.r = v.pv + n1;
  v.y = v.r + n1;
  v.un = v.y + n1;
  v.d = data.d.data();
  v.i = data.i.data();
  v.failed = p.failed.data();
  return v;
}

std::vector<CrossingResult> run_portable(const FastCrossingBatch& batch, std::span<const System* const> systems,
                                         std::span<const irregularity::Profile* const> profiles,
                                         const CrossingOptions& options) {
  return batch.run_with_loop(systems, profiles, options, [](lanes::LaneBatch& p, std::span<const System* const>) {
    StepData data;
    const step::StepView v = step_view(p, data);
    const step::Layout layout(v.W, v.R, v.nv);
    for (std::int64_t l = 0; l < v.Lp; ++l) step::predict_structure(v, l);
    for (long s = 1; s <= p.max_steps; ++s) {
      for (std::int64_t l = 0; l < v.Lp; ++l) step::advance(v, layout, l, s);
      if (p.after_step) p.after_step(p.context, s, static_cast<double>(s) * p.dt);
    }
  });
}

}  // namespace driveby::vtbi
