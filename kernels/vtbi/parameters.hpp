#pragma once
// Physical parameters of the vehicle-track-bridge model, SI units.
//
// Defaults are the paper's Tables 1-3 and, for the track layers the paper
// takes from its reference [72] without printing them, Zhai, Wang & Lin,
// "Modelling and experiment of railway ballast vibrations", J. Sound Vib. 270
// (2004) 673-683, per rail seat, doubled here. Every track value is for the
// FULL cross-section (both rails, the whole sleeper), like the vehicle whose
// suspension constants Table 3 already gives for both sides: the 2D model is
// one symmetric half-train-and-track folded onto the centre plane.
//
// Vertical displacements are positive UP throughout the code; rotations are
// positive when the leading end (larger x, direction of travel) goes up.
#include <vector>

#include "kernels/common/problem.hpp"

namespace driveby::vtbi {

constexpr double kStandardGravity = 9.81;  // [m/s^2]

struct DamageRegion {
  double position = 22.5;  ///< centre, measured from the left support [m]
  double length = 1.2;     ///< l_d [m]
  double severity = 0.0;   ///< f_sr: EI multiplied by (1 - f_sr), in [0, 1)
  bool operator==(const DamageRegion&) const = default;
};

struct BridgeParams {
  double span = 45.0;               ///< L [m], Table 2
  double EI = 39.0e9 * 2.60;        ///< E I [N m^2], Table 2
  double mass_per_length = 13350.0; ///< m [kg/m], Table 2
  double mesh = 0.6;                ///< element length [m], Sec. 3
  /// Rayleigh damping ratio on two modes of the healthy bare beam. The paper
  /// states 0.5 % (Sec. 3) and 2.5 % (Sec. 3.1); driveby takes 2.5 %
  /// (docs/design.md).
  double damping_ratio = 0.025;
  int damping_mode_a = 1;
  int damping_mode_b = 2;
  std::vector<DamageRegion> damage;
  bool operator==(const BridgeParams&) const = default;
};

enum class TrackModel {
  none,       ///< wheels directly on the bridge beam, rigid ground off it
  ballasted,  ///< rail beam on pads, sleepers, ballast, sub-ballast
};

struct TrackParams {
  TrackModel model = TrackModel::ballasted;
  double approach = 40.0;  ///< track before the bridge [m], Sec. 3
  double exit = 40.0;      ///< track after the bridge [m]
  // Rail, UIC60: E = 2.059e11 Pa, I = 3.217e-5 m^4, 60.64 kg/m per rail (Table 2, [72]).
  double rail_E = 2.059e11;
  double rail_I = 2 * 3.217e-5;
  double rail_mass_per_length = 2 * 60.64;
  double rail_mesh = 0.2;  ///< Sec. 3
  // Rail pad (Zhai et al. 2004): 6.5e7 N/m, 7.5e4 N s/m per rail seat.
  double pad_stiffness = 2 * 6.5e7;
  double pad_damping = 2 * 7.5e4;
  // Sleeper: 170 kg per half sleeper at 0.6 m (Table 2).
  double sleeper_mass = 2 * 170.0;
  double sleeper_spacing = 0.6;
  // Ballast (Zhai et al. 2004): 1.3775e8 N/m, 5.88e4 N s/m, 531.4 kg per rail seat.
  double ballast_stiffness = 2 * 1.3775e8;
  double ballast_damping = 2 * 5.88e4;
  double ballast_mass = 2 * 531.4;  ///< per sleeper bay off the bridge
  // On the bridge the ballast mass per bay is rho_b A_b l_s (Table 2).
  double ballast_density = 1750.0;
  double ballast_area = 3.6315;
  // Sub-ballast / subgrade (Zhai et al. 2004): 7.75e7 N/m, 3.115e4 N s/m per rail seat.
  double subballast_stiffness = 2 * 7.75e7;
  double subballast_damping = 2 * 3.115e4;

  bool operator==(const TrackParams&) const = default;
  double ballast_mass_on_bridge() const { return ballast_density * ballast_area * sleeper_spacing; }
};

enum class VehicleModel {
  moving_force,  ///< a constant vertical force, no inertia
  sprung_mass,   ///< 1-DOF mass on a spring-dashpot, rigid massless contact
  car10,         ///< the paper's four-axle car (10 DOFs, 6 after condensing the wheels)
};

/// ICE3 Velaro, Table 3. Suspension constants already for both sides of an
/// axle; Table 3's row labels are swapped in the paper (k1 = 2.40e6 N/m,
/// c1 = 2.00e4 N s/m primary; k2 = 7.00e5 N/m, c2 = 4.00e4 N s/m secondary).
struct CarParams {
  double body_mass = 47800.0;
  double body_inertia = 1.96e6;
  double bogie_mass = 3500.0;
  double bogie_inertia = 1715.0;
  double wheelset_mass = 1800.0;
  double primary_stiffness = 2.40e6;
  double primary_damping = 2.00e4;
  double secondary_stiffness = 7.00e5;
  double secondary_damping = 4.00e4;
  double bogie_spacing = 17.375;          ///< L_c, between bogie centres of one car [m]
  double axle_spacing = 2.50;             ///< L_b, between axles of one bogie [m]
  double adjacent_bogie_spacing = 7.40;   ///< L_ac, between bogie centres of adjacent cars [m]

  /// Distance from one car's front axle to the next car's front axle.
  double pitch() const { return bogie_spacing + adjacent_bogie_spacing; }
};

struct VehicleParams {
  VehicleModel model = VehicleModel::car10;
  double speed = 40.0;        ///< [m/s] (144 km/h)
  int cars = 3;               ///< N_c, Sec. 3.1
  int instrumented_car = 1;   ///< 1-based
  /// Further cars (1-based, car10 only) whose body and bogie accelerations
  /// are recorded besides the instrumented car's, as channels "car<c>_body_acc",
  /// ...: every channel a study names comes from the one simulation.
  std::vector<int> recorded_cars;
  CarParams car;
  double force = 1.0e5;       ///< moving_force: downward force [N]
  double mass = 1.0e4;        ///< sprung_mass: [kg]
  double stiffness = 1.0e6;   ///< sprung_mass: [N/m]
  double damping = 0.0;       ///< sprung_mass: [N s/m]
  double unsprung_mass = 0.0; ///< sprung_mass: mass of the rigid contact (wheel) under the spring [kg]
  double gravity = kStandardGravity;
};

struct ModelParams {
  VehicleParams vehicle;
  TrackParams track;
  BridgeParams bridge;
  /// The ranges System's constructor checks (kernels/vtbi/system.cpp); the
  /// problem's key is the configuration key ("bridge.mesh",
  /// "bridge.damage[2].severity", "vehicle.speed_kmh" in km/h).
  bool IsValid(Problem* problem = nullptr) const;
};

}  // namespace driveby::vtbi
