#pragma once
// The assembled vehicle-track-bridge system of one (model, damage) state.
//
// Everything that does not move with the train is built once here: the
// track-bridge matrices (constant, banded once the DOFs are numbered along x),
// the vehicle matrices, the list of wheels and the probes. What moves — the
// coupling of the condensed wheels at their current positions — is evaluated
// on demand by wheel_states(); the solvers decide how to use it.
//
// Wheel condensation (paper Sec. 2.1.4, Yang & Yau's VBI element): a wheel in
// rigid contact follows y_w = N(x_w)^T u_e + r(x_w), x_w = v t - offset, so
//   ydot_w  = N^T udot + v N'^T u + v r'
//   yddot_w = N^T uddot + 2 v N'^T udot + v^2 N''^T u + v^2 r''.
// Substituting into the wheel's equation m_w yddot_w = -m_w g - P_ext + f_s + P
// (f_s the primary-suspension force from the bogie, P the contact force) and
// applying -P at x_w on the beam gives the moving terms added by
// add_moving_terms(): mass m_w N N^T, damping 2 m_w v N N'^T + c N N^T,
// stiffness m_w v^2 N N''^T + k N N^T + c v N N'^T, the beam-vehicle
// couplings -k N e^T, -c N e^T, -k e N^T - c v e N'^T, -c e N^T and the
// forces -N (m_w g + P_ext + m_w v^2 r'' + k r + c v r') and e (k r + c v r').
// The convective terms make the system matrices non-symmetric.
#include "kernels/irregularity/profile.hpp"
#include "kernels/vtbi/beam_element.hpp"
#include "kernels/vtbi/parameters.hpp"

#include <Eigen/SparseCore>

#include <array>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace driveby::vtbi {

using SparseMatrix = Eigen::SparseMatrix<double>;
using Triplets = std::vector<Eigen::Triplet<double>>;

/// A sparse linear functional on the DOF vector (e.g. the beam deflection at x).
struct DofWeights {
  std::vector<std::pair<int, double>> terms;
  template <class V>
  double apply(const V& u) const {
    double s = 0.0;
    for (auto [i, w] : terms) s += w * u[i];
    return s;
  }
};

/// A uniform Euler-Bernoulli beam mesh and the global numbers of its DOFs.
struct BeamMesh {
  double x0 = 0.0;   ///< left end [m]
  double h = 1.0;    ///< element length [m]
  int elements = 0;
  std::vector<int> w_dof, theta_dof;  ///< per node; -1 where constrained

  double x1() const { return x0 + h * elements; }
  bool contains(double x) const { return x >= x0 - 1e-12 && x <= x1() + 1e-12; }
  /// Element holding x (the right one at an interior node) and its local xi.
  std::pair<int, double> locate(double x) const;
  std::array<int, 4> element_dofs(int e) const {
    return {w_dof[e], theta_dof[e], w_dof[e + 1], theta_dof[e + 1]};
  }
  /// The beam's deflection at x as a functional of the DOFs (Hermite shape functions).
  DofWeights point(double x) const;
};

/// One wheel (or moving-force contact point) of the train.
struct Wheel {
  double offset = 0.0;       ///< distance behind the front axle [m]
  double mass = 0.0;         ///< condensed wheel mass m_w [kg]
  double stiffness = 0.0;    ///< spring to the vehicle (primary suspension) [N/m]
  double damping = 0.0;      ///< dashpot to the vehicle [N s/m]
  double external_force = 0; ///< constant downward force besides m_w g [N]
  DofWeights attachment;     ///< e: vehicle point the spring/dashpot acts on
  int car = 0;               ///< 0-based car index
};

/// A wheel at one instant: where it stands and what it couples to.
struct WheelState {
  double x = 0.0;               ///< position along the track [m]
  bool on_beam = false;         ///< on the contact beam (rail or bridge) or on rigid ground
  std::array<int, 4> dofs{};    ///< contact-element DOFs (-1 = constrained)
  HermiteShape shape;           ///< N, N', N'' at x
  irregularity::Sample irregularity;
};

/// The moving terms of one wheel in factored form. With N the contact
/// element's shape vector over `dofs` and e the wheel's vehicle attachment:
///   M[d,d] += N m_row^T     C[d,d] += N c_row^T     K[d,d] += N k_row^T
///   C[d,e] += c_att N e^T   K[d,e] += k_att N e^T
///   C[e,d] += e cv_row^T    K[e,d] += e kv_row^T
///   F[d]   += f_beam N      F[e]   += f_vehicle e
/// (only f_vehicle is non-zero for a wheel on rigid ground). Both solvers
/// consume these, so the physics lives in one place: System::moving_terms.
struct MovingWheelTerms {
  Vec4 m_row = Vec4::Zero(), c_row = Vec4::Zero(), k_row = Vec4::Zero();
  double c_att = 0.0, k_att = 0.0;
  Vec4 cv_row = Vec4::Zero(), kv_row = Vec4::Zero();
  double f_beam = 0.0, f_vehicle = 0.0;
};

/// Terms of the dynamic equation M a + C v + K u = F.
struct TermSink {
  virtual ~TermSink() = default;
  virtual void add_M(int i, int j, double value) = 0;
  virtual void add_C(int i, int j, double value) = 0;
  virtual void add_K(int i, int j, double value) = 0;
  virtual void add_F(int i, double value) = 0;
};

/// What a probe reads off the state.
enum class Quantity { displacement, velocity, acceleration };

struct Probe {
  std::string name;
  Quantity quantity = Quantity::displacement;
  DofWeights weights;
};

/// A model parameter out of its range (ModelParams::IsValid's Problem):
/// what() is "KEY: WHY", KEY the dotted configuration key ("bridge.mesh").
class ParameterError : public std::invalid_argument {
 public:
  ParameterError(std::string key, std::string why)
      : std::invalid_argument(key + ": " + why), key_(std::move(key)), why_(std::move(why)) {}
  const std::string& key() const { return key_; }
  const std::string& why() const { return why_; }

 private:
  std::string key_, why_;
};

class System {
 public:
  /// Validates and assembles; throws ParameterError naming the parameter.
  explicit System(const ModelParams& params);

  /// ModelParams::IsValid, throwing its problem as a ParameterError.
  static void validate(const ModelParams& params);

  const ModelParams& params() const { return params_; }
  int size() const { return n_; }
  int structure_size() const { return n_structure_; }
  int vehicle_size() const { return n_ - n_structure_; }
  double speed() const { return params_.vehicle.speed; }

  /// Constant parts (structure and vehicle, including the wheels' suspension
  /// acting on the vehicle), n x n.
  const SparseMatrix& M0() const { return M0_; }
  const SparseMatrix& C0() const { return C0_; }
  const SparseMatrix& K0() const { return K0_; }
  const Triplets& M0_triplets() const { return M0_t_; }
  const Triplets& C0_triplets() const { return C0_t_; }
  const Triplets& K0_triplets() const { return K0_t_; }
  /// Constant loads: gravity on the vehicle bodies.
  const Eigen::VectorXd& F0() const { return F0_; }

  const std::vector<Wheel>& wheels() const { return wheels_; }
  /// The beam the wheels roll on (the rail, or the bridge when track = none).
  const BeamMesh& contact_beam() const { return params_.track.model == TrackModel::ballasted ? rail_ : bridge_; }
  const BeamMesh& bridge_mesh() const { return bridge_; }
  const BeamMesh& rail_mesh() const { return rail_; }
  double bridge_start() const { return bridge_.x0; }
  double bridge_end() const { return bridge_.x1(); }
  double track_length() const { return track_length_; }

  /// x of the front axle at time t (it is at the track start, x = 0, at t = 0).
  double front_position(double t) const { return speed() * t; }
  /// Time at which the last axle leaves the bridge.
  double crossing_end_time() const;
  /// Front-axle position when the last axle leaves the bridge: bridge_end()
  /// plus the largest wheel offset (what every crossing's profile must cover).
  double crossing_end_position() const;
  /// Time at which the body centre of car `car` (1-based; 0 = the
  /// instrumented car) is at x.
  double body_centre_time(double x, int car = 0) const;

  /// Positions, contact elements and irregularity of every wheel at time t.
  void wheel_states(double t, const irregularity::Profile& profile, std::vector<WheelState>& out) const;

  /// Moving terms of wheel i at state s (static_only: see add_moving_terms).
  MovingWheelTerms moving_terms(std::size_t i, const WheelState& s, bool static_only = false) const;

  /// Add the moving wheel terms at the given wheel states. With static_only
  /// the velocity-dependent (convective) terms are left out: the equilibrium
  /// of the train standing at those positions.
  void add_moving_terms(const std::vector<WheelState>& states, TermSink& sink, bool static_only = false) const;

  /// Default probes: bridge mid-span and damage-region displacement and
  /// acceleration, the instrumented car's body and bogie accelerations; then
  /// those of every further car in vehicle.recorded_cars (car_channel names).
  const std::vector<Probe>& probes() const { return probes_; }
  /// Beam deflection functional at x on the bridge.
  DofWeights bridge_point(double x) const;

  /// EI multiplier of bridge element e (1 - f_sr of every region holding
  /// its centre; 1 when healthy).
  double bridge_element_factor(int e) const;

  /// Rayleigh coefficients actually used (C_B = alpha M_B + beta K_B).
  double rayleigh_alpha() const { return alpha_; }
  double rayleigh_beta() const { return beta_; }

  /// Which part of the model DOF i belongs to.
  enum class Part : char { rail, sleeper, ballast, bridge, vehicle };
  Part part(int dof) const { return part_[dof]; }

  /// Vehicle DOF indices of car c: [y_c, theta_c, y_b1, theta_b1, y_b2, theta_b2] (car10),
  /// [y] (sprung mass), empty (moving force).
  std::vector<int> car_dofs(int car) const;

  /// Bare-bridge (healthy or damaged as given) mass and stiffness, constrained DOFs removed.
  static void bare_bridge_matrices(const BridgeParams& bridge, Eigen::MatrixXd& M, Eigen::MatrixXd& K);

 private:
  void number_dofs();
  void assemble_structure(Triplets& M, Triplets& C, Triplets& K);
  void assemble_vehicle(Triplets& M, Triplets& C, Triplets& K);
  void build_probes();

  ModelParams params_;
  int n_ = 0, n_structure_ = 0;
  double track_length_ = 0.0;
  BeamMesh rail_, bridge_;
  std::vector<double> sleeper_x_;
  std::vector<int> sleeper_dof_, ballast_dof_;
  std::vector<int> vehicle_first_dof_;  // per car
  std::vector<Part> part_;
  std::vector<Wheel> wheels_;
  SparseMatrix M0_, C0_, K0_;
  Triplets M0_t_, C0_t_, K0_t_;
  Eigen::VectorXd F0_;
  std::vector<Probe> probes_;
  double alpha_ = 0.0, beta_ = 0.0;
};

/// "car<c>_": the prefix of the channels of a recorded car other than the instrumented one.
std::string car_channel_prefix(int car);
/// The record column of vehicle channel `channel` ("body_acc", ...) of car
/// `car` (1-based; 0 = the instrumented car): the bare name for the
/// instrumented car, car_channel_prefix(car) + channel for another.
std::string car_channel(const std::string& channel, int car, int instrumented_car);

/// length / mesh when that is a whole number n >= 1 (to a relative 1e-9),
/// else -1: the one rule for "is this length a whole number of elements".
/// Also -1 when n would not fit an int.
int whole_elements(double length, double mesh);

}  // namespace driveby::vtbi
