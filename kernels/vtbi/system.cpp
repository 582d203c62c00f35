#include "kernels/vtbi/system.hpp"

#include "kernels/common/format.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <limits>
#include <tuple>

namespace driveby::vtbi {

namespace {

bool positive(Problem* problem, const std::string& key, double v) {
  return (v > 0.0 && std::isfinite(v)) || fail(problem, key, "must be > 0 (got " + readable_number(v) + ")");
}
bool non_negative(Problem* problem, const std::string& key, double v) {
  return (v >= 0.0 && std::isfinite(v)) || fail(problem, key, "must be >= 0 (got " + readable_number(v) + ")");
}

/// k (a - b)(a - b)^T: a spring between two linear functionals of the DOFs
/// (an empty functional is rigid ground).
void add_spring(Triplets& T, const DofWeights& a, const DofWeights& b, double k) {
  if (k == 0.0) return;
  std::vector<std::pair<int, double>> d = a.terms;
  for (auto [i, w] : b.terms) d.emplace_back(i, -w);
  for (auto [i, wi] : d)
    for (auto [j, wj] : d) T.emplace_back(i, j, k * wi * wj);
}

DofWeights single(int dof) { return DofWeights{{{dof, 1.0}}}; }

/// Local bare-bridge numbering: w and theta per node, the end deflections removed.
BeamMesh bare_bridge_mesh(const BridgeParams& b, int& n) {
  BeamMesh mesh;
  mesh.x0 = 0.0;
  mesh.elements = whole_elements(b.span, b.mesh);
  mesh.h = b.span / mesh.elements;
  n = 0;
  for (int i = 0; i <= mesh.elements; ++i) {
    const bool support = (i == 0 || i == mesh.elements);
    mesh.w_dof.push_back(support ? -1 : n++);
    mesh.theta_dof.push_back(n++);
  }
  return mesh;
}

/// EI factor of bridge element e: (1 - f_sr) of every region whose centre-interval
/// holds the element centre (regions may overlap; their reductions multiply).
double damage_factor(const BridgeParams& b, double h, int e) {
  const double xc = (e + 0.5) * h;
  double f = 1.0;
  for (const auto& d : b.damage)
    if (std::abs(xc - d.position) < 0.5 * d.length - 1e-9 * h) f *= (1.0 - d.severity);
  return f;
}

template <class Add>
void scatter(const std::array<int, 4>& dofs, const Mat4& m, Add&& add) {
  for (int a = 0; a < 4; ++a) {
    if (dofs[a] < 0) continue;
    for (int b = 0; b < 4; ++b)
      if (dofs[b] >= 0 && m(a, b) != 0.0) add(dofs[a], dofs[b], m(a, b));
  }
}

}  // namespace

int whole_elements(double length, double mesh) {
  if (!(mesh > 0.0) || !(length > 0.0)) return -1;
  const double n = std::round(length / mesh);
  if (!(n >= 1 && n <= std::numeric_limits<int>::max()) || std::abs(n * mesh - length) > 1e-9 * std::max(1.0, length)) return -1;
  return static_cast<int>(n);
}

std::pair<int, double> BeamMesh::locate(double x) const {
  int e = static_cast<int>(std::floor((x - x0) / h));
  e = std::clamp(e, 0, elements - 1);
  double xi = (x - x0 - e * h) / h;
  return {e, std::clamp(xi, 0.0, 1.0)};
}

System::System(const ModelParams& params) : params_(params) {
  validate(params_);
  number_dofs();
  Triplets M, C, K;
  assemble_structure(M, C, K);
  assemble_vehicle(M, C, K);
  M0_t_ = M;
  C0_t_ = C;
  K0_t_ = K;
  M0_.resize(n_, n_);
  C0_.resize(n_, n_);
  K0_.resize(n_, n_);
  M0_.setFromTriplets(M.begin(), M.end());
  C0_.setFromTriplets(C.begin(), C.end());
  K0_.setFromTriplets(K.begin(), K.end());
  build_probes();
}

void System::validate(const ModelParams& params) {
  if (Problem p; !params.IsValid(&p)) throw ParameterError(p.key, p.what);
}

bool ModelParams::IsValid(Problem* problem) const {
  const auto& b = bridge;
  const auto& t = track;
  const auto& v = vehicle;
  if (!positive(problem, "bridge.span", b.span)) return false;
  if (!positive(problem, "bridge.EI", b.EI)) return false;
  if (!positive(problem, "bridge.mass_per_length", b.mass_per_length)) return false;
  if (!positive(problem, "bridge.mesh", b.mesh)) return false;
  if (whole_elements(b.span, b.mesh) < 2)
    return fail(problem, "bridge.mesh", "must divide bridge.span into a whole number (>= 2) of elements (span " + readable_number(b.span) +
                            " m / mesh " + readable_number(b.mesh) + " m = " + readable_number(b.span / b.mesh) + ")");
  if (!(b.damping_ratio >= 0.0 && b.damping_ratio < 1.0))
    return fail(problem, "bridge.damping_ratio", "must be in [0, 1) (got " + readable_number(b.damping_ratio) + ")");
  const int n_el = whole_elements(b.span, b.mesh);
  if (b.damping_mode_a < 1 || b.damping_mode_b < 1 || b.damping_mode_a == b.damping_mode_b ||
      std::max(b.damping_mode_a, b.damping_mode_b) > n_el)
    return fail(problem, "bridge.damping_modes", "must be two different mode numbers in [1, " + std::to_string(n_el) + "]");
  for (std::size_t i = 0; i < b.damage.size(); ++i) {
    const auto& d = b.damage[i];
    const std::string key = "bridge.damage[" + std::to_string(i + 1) + "]";
    if (!(d.severity >= 0.0 && d.severity < 1.0))
      return fail(problem, key + ".severity", "must be in [0, 1) (got " + readable_number(d.severity) + ")");
    if (!positive(problem, key + ".length", d.length)) return false;
    if (!(d.position - 0.5 * d.length >= -1e-12 && d.position + 0.5 * d.length <= b.span + 1e-12))
      return fail(problem, key + ".position", "region [" + readable_number(d.position - 0.5 * d.length) + ", " +
                                  readable_number(d.position + 0.5 * d.length) + "] m must lie inside the span [0, " +
                                  readable_number(b.span) + "] m");
    bool covers = false;
    const double h = b.span / n_el;
    for (int e = 0; e < n_el && !covers; ++e)
      covers = std::abs((e + 0.5) * h - d.position) < 0.5 * d.length - 1e-9 * h;
    if (!covers)
      return fail(problem, key + ".length", "region holds no bridge element centre (mesh " + readable_number(h) +
                                " m): make it longer or refine bridge.mesh");
  }
  if (!non_negative(problem, "track.approach", t.approach)) return false;
  if (!non_negative(problem, "track.exit", t.exit)) return false;
  if (t.model == TrackModel::ballasted) {
    if (!positive(problem, "track.rail_mesh", t.rail_mesh)) return false;
    for (auto [key, len] : {std::pair{"track.approach", t.approach}, {"bridge.span", b.span}, {"track.exit", t.exit}})
      if (len > 0 && whole_elements(len, t.rail_mesh) < 1)
        return fail(problem, key, "must be a whole number of track.rail_mesh = " + readable_number(t.rail_mesh) + " m (got " + readable_number(len) + " m)");
    if (!positive(problem, "track.rail_E", t.rail_E)) return false;
    if (!positive(problem, "track.rail_I", t.rail_I)) return false;
    if (!positive(problem, "track.rail_mass_per_length", t.rail_mass_per_length)) return false;
    if (!positive(problem, "track.pad_stiffness", t.pad_stiffness)) return false;
    if (!non_negative(problem, "track.pad_damping", t.pad_damping)) return false;
    if (!positive(problem, "track.sleeper_mass", t.sleeper_mass)) return false;
    if (!positive(problem, "track.sleeper_spacing", t.sleeper_spacing)) return false;
    if (!positive(problem, "track.ballast_stiffness", t.ballast_stiffness)) return false;
    if (!non_negative(problem, "track.ballast_damping", t.ballast_damping)) return false;
    if (!positive(problem, "track.ballast_mass", t.ballast_mass)) return false;
    if (!positive(problem, "track.ballast_density", t.ballast_density)) return false;
    if (!positive(problem, "track.ballast_area", t.ballast_area)) return false;
    if (!positive(problem, "track.subballast_stiffness", t.subballast_stiffness)) return false;
    if (!non_negative(problem, "track.subballast_damping", t.subballast_damping)) return false;
  }
  if (!positive(problem, "vehicle.speed_kmh", v.speed * 3.6)) return false;  // the key is in km/h, the model in m/s
  if (!positive(problem, "vehicle.gravity", v.gravity)) return false;
  switch (v.model) {
    case VehicleModel::moving_force:
      if (!std::isfinite(v.force)) return fail(problem, "vehicle.force", "must be finite");
      break;
    case VehicleModel::sprung_mass:
      if (!positive(problem, "vehicle.mass", v.mass)) return false;
      if (!positive(problem, "vehicle.stiffness", v.stiffness)) return false;
      if (!non_negative(problem, "vehicle.damping", v.damping)) return false;
      if (!non_negative(problem, "vehicle.unsprung_mass", v.unsprung_mass)) return false;
      break;
    case VehicleModel::car10: {
      const auto& c = v.car;
      if (v.cars < 1 || v.cars > 64) return fail(problem, "vehicle.cars", "must be in [1, 64] (got " + std::to_string(v.cars) + ")");
      if (!positive(problem, "vehicle.body_mass", c.body_mass)) return false;
      if (!positive(problem, "vehicle.body_inertia", c.body_inertia)) return false;
      if (!positive(problem, "vehicle.bogie_mass", c.bogie_mass)) return false;
      if (!positive(problem, "vehicle.bogie_inertia", c.bogie_inertia)) return false;
      if (!non_negative(problem, "vehicle.wheelset_mass", c.wheelset_mass)) return false;
      if (!positive(problem, "vehicle.primary_stiffness", c.primary_stiffness)) return false;
      if (!non_negative(problem, "vehicle.primary_damping", c.primary_damping)) return false;
      if (!positive(problem, "vehicle.secondary_stiffness", c.secondary_stiffness)) return false;
      if (!non_negative(problem, "vehicle.secondary_damping", c.secondary_damping)) return false;
      if (!positive(problem, "vehicle.axle_spacing", c.axle_spacing)) return false;
      if (!(c.bogie_spacing > c.axle_spacing))
        return fail(problem, "vehicle.bogie_spacing", "must exceed vehicle.axle_spacing (got " + readable_number(c.bogie_spacing) + ")");
      if (!(c.adjacent_bogie_spacing >= c.axle_spacing))
        return fail(problem, "vehicle.adjacent_bogie_spacing", "must be >= vehicle.axle_spacing (got " +
                                                   readable_number(c.adjacent_bogie_spacing) + ")");
      break;
    }
  }
  const int cars = v.model == VehicleModel::car10 ? v.cars : 1;
  if (v.instrumented_car < 1 || v.instrumented_car > cars)
    return fail(problem, "vehicle.instrumented_car", "must be in [1, " + std::to_string(cars) + "] (got " +
                                         std::to_string(v.instrumented_car) + ")");
  for (int c : v.recorded_cars) {
    if (v.model != VehicleModel::car10)
      return fail(problem, "vehicle.recorded_cars", "further cars are recorded only with vehicle.model = 'car10'");
    if (c < 1 || c > cars)
      return fail(problem, "vehicle.recorded_cars", "car " + std::to_string(c) + " must be in [1, " + std::to_string(cars) + "]");
  }
  return true;
}

void System::number_dofs() {
  const auto& b = params_.bridge;
  const auto& t = params_.track;
  const bool ballasted = t.model == TrackModel::ballasted;
  track_length_ = t.approach + b.span + t.exit;

  bridge_.x0 = t.approach;
  bridge_.elements = whole_elements(b.span, b.mesh);
  bridge_.h = b.span / bridge_.elements;
  bridge_.w_dof.assign(bridge_.elements + 1, -1);
  bridge_.theta_dof.assign(bridge_.elements + 1, -1);

  // Every structural DOF gets a key (x, layer, sub); numbering them in key
  // order makes the track-bridge matrices banded.
  struct Key {
    double x;
    int layer, sub;
    int* slot;
  };
  std::vector<Key> keys;
  for (int i = 0; i <= bridge_.elements; ++i) {
    const double x = bridge_.x0 + i * bridge_.h;
    if (i != 0 && i != bridge_.elements) keys.push_back({x, 3, 0, &bridge_.w_dof[i]});
    keys.push_back({x, 3, 1, &bridge_.theta_dof[i]});
  }
  if (ballasted) {
    rail_.x0 = 0.0;
    rail_.elements = whole_elements(track_length_, t.rail_mesh);
    rail_.h = track_length_ / rail_.elements;
    rail_.w_dof.assign(rail_.elements + 1, -1);
    rail_.theta_dof.assign(rail_.elements + 1, -1);
    for (int i = 0; i <= rail_.elements; ++i) {
      const double x = i * rail_.h;
      keys.push_back({x, 0, 0, &rail_.w_dof[i]});
      keys.push_back({x, 0, 1, &rail_.theta_dof[i]});
    }
    // Sleepers sit at bridge_start + k * spacing, so that the bridge supports
    // fall on sleepers; they cover the whole track.
    const double s = t.sleeper_spacing;
    const int k_min = static_cast<int>(std::ceil(-bridge_.x0 / s - 1e-9));
    const int k_max = static_cast<int>(std::floor((track_length_ - bridge_.x0) / s + 1e-9));
    for (int k = k_min; k <= k_max; ++k) sleeper_x_.push_back(bridge_.x0 + k * s);
    sleeper_dof_.assign(sleeper_x_.size(), -1);
    ballast_dof_.assign(sleeper_x_.size(), -1);
    for (std::size_t k = 0; k < sleeper_x_.size(); ++k) {
      keys.push_back({sleeper_x_[k], 1, 0, &sleeper_dof_[k]});
      keys.push_back({sleeper_x_[k], 2, 0, &ballast_dof_[k]});
    }
  }
  std::stable_sort(keys.begin(), keys.end(), [](const Key& a, const Key& c) {
    return std::tie(a.x, a.layer, a.sub) < std::tie(c.x, c.layer, c.sub);
  });
  int n = 0;
  for (auto& k : keys) {
    *k.slot = n++;
    part_.push_back(static_cast<Part>(k.layer));  // layers 0..3 are rail, sleeper, ballast, bridge
  }
  n_structure_ = n;

  const auto& v = params_.vehicle;
  const int cars = v.model == VehicleModel::car10 ? v.cars : 1;
  const int per_car = v.model == VehicleModel::car10 ? 6 : (v.model == VehicleModel::sprung_mass ? 1 : 0);
  for (int c = 0; c < cars; ++c) {
    vehicle_first_dof_.push_back(n);
    n += per_car;
  }
  n_ = n;
  part_.resize(n_, Part::vehicle);
  F0_ = Eigen::VectorXd::Zero(n_);
}

void System::bare_bridge_matrices(const BridgeParams& b, Eigen::MatrixXd& M, Eigen::MatrixXd& K) {
  int n = 0;
  const BeamMesh mesh = bare_bridge_mesh(b, n);
  M = Eigen::MatrixXd::Zero(n, n);
  K = Eigen::MatrixXd::Zero(n, n);
  const Mat4 me = beam_consistent_mass(b.mass_per_length, mesh.h);
  for (int e = 0; e < mesh.elements; ++e) {
    const Mat4 ke = beam_stiffness(b.EI * damage_factor(b, mesh.h, e), mesh.h);
    const auto d = mesh.element_dofs(e);
    scatter(d, me, [&](int i, int j, double v) { M(i, j) += v; });
    scatter(d, ke, [&](int i, int j, double v) { K(i, j) += v; });
  }
}

void System::assemble_structure(Triplets& M, Triplets& C, Triplets& K) {
  const auto& b = params_.bridge;
  const auto& t = params_.track;

  // Rayleigh coefficients from the HEALTHY bare beam, so that damage changes
  // stiffness only and not the damping the DI would also see.
  {
    BridgeParams healthy = b;
    healthy.damage.clear();
    Eigen::MatrixXd Mb, Kb;
    bare_bridge_matrices(healthy, Mb, Kb);
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> eig(Kb, Mb, Eigen::EigenvaluesOnly);
    const double wa = std::sqrt(eig.eigenvalues()(b.damping_mode_a - 1));
    const double wb = std::sqrt(eig.eigenvalues()(b.damping_mode_b - 1));
    alpha_ = 2.0 * b.damping_ratio * wa * wb / (wa + wb);
    beta_ = 2.0 * b.damping_ratio / (wa + wb);
  }
  auto sink = [](Triplets& T) { return [&T](int i, int j, double v) { T.emplace_back(i, j, v); }; };

  const Mat4 mb = beam_consistent_mass(b.mass_per_length, bridge_.h);
  for (int e = 0; e < bridge_.elements; ++e) {
    const auto d = bridge_.element_dofs(e);
    const Mat4 k_healthy = beam_stiffness(b.EI, bridge_.h);
    const Mat4 k_damaged = beam_stiffness(b.EI * damage_factor(b, bridge_.h, e), bridge_.h);
    scatter(d, mb, sink(M));
    scatter(d, k_damaged, sink(K));
    scatter(d, Mat4(alpha_ * mb + beta_ * k_healthy), sink(C));
  }
  if (t.model != TrackModel::ballasted) return;

  const Mat4 mr = beam_consistent_mass(t.rail_mass_per_length, rail_.h);
  const Mat4 kr = beam_stiffness(t.rail_E * t.rail_I, rail_.h);
  for (int e = 0; e < rail_.elements; ++e) {
    const auto d = rail_.element_dofs(e);
    scatter(d, mr, sink(M));
    scatter(d, kr, sink(K));
  }
  const DofWeights ground;
  for (std::size_t k = 0; k < sleeper_x_.size(); ++k) {
    const double x = sleeper_x_[k];
    const DofWeights rail = rail_.point(x);
    const DofWeights sleeper = single(sleeper_dof_[k]);
    const DofWeights ballast = single(ballast_dof_[k]);
    const bool on_bridge = x >= bridge_.x0 - 1e-9 && x <= bridge_.x1() + 1e-9;
    const DofWeights base = on_bridge ? bridge_.point(x) : ground;
    M.emplace_back(sleeper_dof_[k], sleeper_dof_[k], t.sleeper_mass);
    M.emplace_back(ballast_dof_[k], ballast_dof_[k], on_bridge ? t.ballast_mass_on_bridge() : t.ballast_mass);
    add_spring(K, rail, sleeper, t.pad_stiffness);
    add_spring(C, rail, sleeper, t.pad_damping);
    add_spring(K, sleeper, ballast, t.ballast_stiffness);
    add_spring(C, sleeper, ballast, t.ballast_damping);
    add_spring(K, ballast, base, t.subballast_stiffness);
    add_spring(C, ballast, base, t.subballast_damping);
  }
}

void System::assemble_vehicle(Triplets& M, Triplets& C, Triplets& K) {
  const auto& v = params_.vehicle;
  const double g = v.gravity;
  switch (v.model) {
    case VehicleModel::moving_force: {
      Wheel w;
      w.external_force = v.force;
      wheels_.push_back(w);
      break;
    }
    case VehicleModel::sprung_mass: {
      const int p = vehicle_first_dof_[0];
      M.emplace_back(p, p, v.mass);
      F0_[p] = -v.mass * g;
      Wheel w;
      w.mass = v.unsprung_mass;
      w.stiffness = v.stiffness;
      w.damping = v.damping;
      w.attachment = single(p);
      wheels_.push_back(w);
      break;
    }
    case VehicleModel::car10: {
      const auto& c = v.car;
      for (int car = 0; car < v.cars; ++car) {
        const int p = vehicle_first_dof_[car];
        const double front_axle = car * c.pitch();
        const double bogie_offset[2] = {front_axle + 0.5 * c.axle_spacing,
                                        front_axle + 0.5 * c.axle_spacing + c.bogie_spacing};
        const double body_offset = 0.5 * (bogie_offset[0] + bogie_offset[1]);
        const double masses[6] = {c.body_mass, c.body_inertia, c.bogie_mass, c.bogie_inertia, c.bogie_mass,
                                  c.bogie_inertia};
        for (int i = 0; i < 6; ++i) M.emplace_back(p + i, p + i, masses[i]);
        F0_[p] = -c.body_mass * g;
        for (int bogie = 0; bogie < 2; ++bogie) {
          const int yb = p + 2 + 2 * bogie, tb = yb + 1;
          F0_[yb] = -c.bogie_mass * g;
          // A point at offset o of a body centred at offset o_c moves by y + (o_c - o) theta.
          const DofWeights body_point{{{p, 1.0}, {p + 1, body_offset - bogie_offset[bogie]}}};
          add_spring(K, body_point, single(yb), c.secondary_stiffness);
          add_spring(C, body_point, single(yb), c.secondary_damping);
          for (int axle = 0; axle < 2; ++axle) {
            Wheel w;
            w.offset = bogie_offset[bogie] + (axle == 0 ? -0.5 : 0.5) * c.axle_spacing;
            w.mass = c.wheelset_mass;
            w.stiffness = c.primary_stiffness;
            w.damping = c.primary_damping;
            w.attachment = DofWeights{{{yb, 1.0}, {tb, bogie_offset[bogie] - w.offset}}};
            w.car = car;
            // The suspension's action on the vehicle does not depend on where the wheel is.
            add_spring(K, w.attachment, DofWeights{}, w.stiffness);
            add_spring(C, w.attachment, DofWeights{}, w.damping);
            wheels_.push_back(w);
          }
        }
      }
      break;
    }
  }
  if (v.model == VehicleModel::sprung_mass) {
    add_spring(K, wheels_[0].attachment, DofWeights{}, v.stiffness);
    add_spring(C, wheels_[0].attachment, DofWeights{}, v.damping);
  }
}

std::vector<int> System::car_dofs(int car) const {
  const auto& v = params_.vehicle;
  const int per_car = v.model == VehicleModel::car10 ? 6 : (v.model == VehicleModel::sprung_mass ? 1 : 0);
  std::vector<int> d;
  for (int i = 0; i < per_car; ++i) d.push_back(vehicle_first_dof_.at(car) + i);
  return d;
}

double System::crossing_end_position() const {
  double last = 0.0;
  for (const auto& w : wheels_) last = std::max(last, w.offset);
  return bridge_end() + last;
}

double System::crossing_end_time() const { return crossing_end_position() / speed(); }

double System::body_centre_time(double x, int car) const {
  const auto& v = params_.vehicle;
  double offset = 0.0;
  if (v.model == VehicleModel::car10) {
    const auto& c = v.car;
    const int k = car > 0 ? car : v.instrumented_car;
    offset = (k - 1) * c.pitch() + 0.5 * c.axle_spacing + 0.5 * c.bogie_spacing;
  }
  return (x + offset) / speed();
}

DofWeights BeamMesh::point(double x) const {
  const auto [e, xi] = locate(x);
  const auto d = element_dofs(e);
  const HermiteShape s = HermiteShape::at(xi, h);
  DofWeights w;
  for (int a = 0; a < 4; ++a)
    if (d[a] >= 0 && s.N(a) != 0.0) w.terms.emplace_back(d[a], s.N(a));
  return w;
}

DofWeights System::bridge_point(double x) const { return bridge_.point(x); }

void System::wheel_states(double t, const irregularity::Profile& profile, std::vector<WheelState>& out) const {
  out.resize(wheels_.size());
  const BeamMesh& beam = contact_beam();
  const double front = front_position(t);
  for (std::size_t i = 0; i < wheels_.size(); ++i) {
    WheelState& s = out[i];
    s.x = front - wheels_[i].offset;
    s.on_beam = beam.contains(s.x);
    if (s.on_beam) {
      const auto [e, xi] = beam.locate(s.x);
      s.dofs = beam.element_dofs(e);
      s.shape = HermiteShape::at(xi, beam.h);
    }
    s.irregularity = profile.at(s.x);
  }
}

MovingWheelTerms System::moving_terms(std::size_t i, const WheelState& s, bool static_only) const {
  const Wheel& w = wheels_[i];
  const double v = static_only ? 0.0 : speed();
  const double g = params_.vehicle.gravity;
  const double r = s.irregularity.r, dr = s.irregularity.dr, ddr = s.irregularity.ddr;
  const double m = w.mass, k = w.stiffness, c = w.damping;
  // Off the beam the shape is zero and only the force on the vehicle is left.
  HermiteShapeOf<double> shape{};
  if (s.on_beam)
    for (int b = 0; b < 4; ++b) {
      shape.N[b] = s.shape.N(b);
      shape.dN[b] = s.shape.dN(b);
      shape.ddN[b] = s.shape.ddN(b);
    }
  const WheelTermsOf<double> wt = wheel_terms(m, k, c, w.external_force, v, g, shape, r, dr, ddr);
  MovingWheelTerms t;
  t.f_vehicle = wt.f_vehicle;
  if (!s.on_beam) return t;
  for (int b = 0; b < 4; ++b) {
    t.m_row(b) = wt.m_row[b];
    t.c_row(b) = wt.c_row[b];
    t.k_row(b) = wt.k_row[b];
    t.cv_row(b) = wt.cv_row[b];
    t.kv_row(b) = wt.kv_row[b];
  }
  t.c_att = wt.c_att;
  t.k_att = wt.k_att;
  t.f_beam = wt.f_beam;
  return t;
}

double System::bridge_element_factor(int e) const { return damage_factor(params_.bridge, bridge_.h, e); }

void System::add_moving_terms(const std::vector<WheelState>& states, TermSink& sink, bool static_only) const {
  for (std::size_t i = 0; i < wheels_.size(); ++i) {
    const Wheel& w = wheels_[i];
    const WheelState& s = states[i];
    const MovingWheelTerms t = moving_terms(i, s, static_only);
    for (auto [j, e] : w.attachment.terms) sink.add_F(j, e * t.f_vehicle);
    if (!s.on_beam) continue;
    const Vec4& N = s.shape.N;
    for (int a = 0; a < 4; ++a) {
      const int ia = s.dofs[a];
      if (ia < 0) continue;
      for (int b = 0; b < 4; ++b) {
        const int ib = s.dofs[b];
        if (ib < 0) continue;
        sink.add_M(ia, ib, N(a) * t.m_row(b));
        sink.add_C(ia, ib, N(a) * t.c_row(b));
        sink.add_K(ia, ib, N(a) * t.k_row(b));
      }
      for (auto [j, e] : w.attachment.terms) {
        sink.add_K(ia, j, t.k_att * N(a) * e);
        sink.add_C(ia, j, t.c_att * N(a) * e);
        sink.add_K(j, ia, e * t.kv_row(a));
        sink.add_C(j, ia, e * t.cv_row(a));
      }
      sink.add_F(ia, N(a) * t.f_beam);
    }
  }
}

void System::build_probes() {
  const auto& b = params_.bridge;
  const DofWeights mid = bridge_point(bridge_.x0 + 0.5 * b.span);
  probes_.push_back({"bridge_mid_disp", Quantity::displacement, mid});
  probes_.push_back({"bridge_mid_acc", Quantity::acceleration, mid});
  auto car_probes = [&](int car, const std::string& prefix) {
    const auto d = car_dofs(car - 1);
    if (!d.empty()) probes_.push_back({prefix + "body_acc", Quantity::acceleration, single(d[0])});
    if (d.size() == 6) {
      probes_.push_back({prefix + "body_pitch_acc", Quantity::acceleration, single(d[1])});
      probes_.push_back({prefix + "front_bogie_acc", Quantity::acceleration, single(d[2])});
      probes_.push_back({prefix + "rear_bogie_acc", Quantity::acceleration, single(d[4])});
    }
  };
  const int instrumented = params_.vehicle.instrumented_car;
  car_probes(instrumented, "");
  for (std::size_t i = 0; i < b.damage.size(); ++i)
    probes_.push_back({"bridge_disp_damage" + std::to_string(i + 1), Quantity::displacement,
                       bridge_point(bridge_.x0 + b.damage[i].position)});
  // After every default probe, so that a record's existing columns keep their places.
  std::vector<int> more = params_.vehicle.recorded_cars;
  std::sort(more.begin(), more.end());
  more.erase(std::unique(more.begin(), more.end()), more.end());
  for (int c : more)
    if (c != instrumented) car_probes(c, car_channel_prefix(c));
}

std::string car_channel_prefix(int car) { return "car" + std::to_string(car) + "_"; }

std::string car_channel(const std::string& channel, int car, int instrumented_car) {
  return car <= 0 || car == instrumented_car ? channel : car_channel_prefix(car) + channel;
}

}  // namespace driveby::vtbi
