#pragma once
// One train crossing: options, recorded channels and the solver entry points.
#include "kernels/irregularity/profile.hpp"
#include "kernels/simd/instruction_set.hpp"
#include "kernels/vtbi/newmark.hpp"
#include "kernels/vtbi/system.hpp"

#include <Eigen/Core>

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace driveby::vtbi {

struct CrossingOptions {
  NewmarkOptions newmark;
  /// Simulated time [s]; 0 = until the last axle has left the bridge.
  double duration = 0.0;
  /// Called every few hundred steps with (steps done, steps total); may be empty.
  std::function<void(long, long)> progress;
  /// Sees the full state (t, u, v, a) after every step, t = 0 included
  /// (System DOF order: structure, then vehicle); for tests and diagnostics
  /// (energy, contact forces). Both solvers call it; FastCrossingBatch::run
  /// only for a single lane. May be empty.
  std::function<void(double, const Eigen::VectorXd&, const Eigen::VectorXd&, const Eigen::VectorXd&)> observer;
  /// The fast solver's instruction set; empty = simd::active() (the widest
  /// the CPU has, or DRIVEBY_SIMD).
  std::optional<simd::InstructionSet> instruction_set;
  /// Runs body(0), ..., body(count - 1), in any order and possibly at once
  /// (the engine passes a TBB loop); empty = in order on the calling thread.
  /// The fast solver sets its lanes up with it: each lane's static
  /// equilibrium is two sparse LU factorisations (~10 ms), which a GPU batch
  /// of thousands of lanes would otherwise make one after another.
  std::function<void(std::size_t count, const std::function<void(std::size_t)>& body)> for_each_lane;
};

/// Recorded channels, one row per time step (t = 0 included), row-major.
/// Columns: t [s], x_front [m], then the System's probes (SI, positive up).
struct CrossingRecord {
  std::vector<std::string> names;
  std::vector<double> data;

  std::size_t columns() const { return names.size(); }
  std::size_t rows() const { return names.empty() ? 0 : data.size() / names.size(); }
  double at(std::size_t row, std::size_t col) const { return data[row * names.size() + col]; }
  /// Column by name; throws std::out_of_range listing the names if absent.
  std::vector<double> column(const std::string& name) const;
  int index(const std::string& name) const;
};

/// Status instead of silent failure: ok, or what went wrong and when.
struct SolverStatus {
  bool ok = true;
  std::string message;
};

struct CrossingResult {
  CrossingRecord record;
  SolverStatus status;
  long steps = 0;
  double wall_seconds = 0.0;
};

/// The state at t = 0: the train standing in static equilibrium (convective
/// terms left out), zero velocity, and the acceleration consistent with the
/// full moving equation of motion. Shared by every solver.
struct InitialState {
  Eigen::VectorXd u, v, a;
  SolverStatus status;
};
InitialState initial_state(const System& system, const irregularity::Profile& profile);

/// Appends one record row (t, x_front, probes) to `out`; `value(quantity, dof)`
/// reads the state. Shared by every solver, so their records line up.
template <class Value>
void append_record_row(const System& system, double t, Value&& value, std::vector<double>& out) {
  out.push_back(t);
  out.push_back(system.front_position(t));
  for (const auto& p : system.probes()) {
    double s = 0.0;
    for (auto [i, w] : p.weights.terms) s += w * value(p.quantity, i);
    out.push_back(s);
  }
}

/// Column names of a record: t, x_front, then the probes.
std::vector<std::string> record_names(const System& system);

/// Number of Newmark steps a crossing takes with these options.
long crossing_steps(const System& system, const CrossingOptions& options);

/// The reference solver: assemble the global sparse M, C, K at every step and
/// factorise the effective matrix with a general sparse LU (the method of
/// public MATLAB VTBI codes). Slow by design; the oracle for faster solvers.
CrossingResult simulate_reference(const System& system, const irregularity::Profile& profile,
                                  const CrossingOptions& options);

/// The fast solver for one crossing (see kernels/vtbi/fast_solver.hpp for
/// the batched form); equals simulate_reference to rounding.
CrossingResult simulate_fast(const System& system, const irregularity::Profile& profile,
                             const CrossingOptions& options);

/// Which solver integrates a crossing.
enum class SolverKind {
  reference,  ///< simulate_reference
  fast,       ///< simulate_fast: constant banded factorisation + low-rank moving coupling
};

/// Either solver; both integrate the same equations from the same System.
CrossingResult simulate(const System& system, const irregularity::Profile& profile, const CrossingOptions& options,
                        SolverKind solver);

/// Static equilibrium of the train standing at its positions at time t
/// (convective terms left out), solved with a sparse LU.
Eigen::VectorXd static_equilibrium(const System& system, const irregularity::Profile& profile, double t);

}  // namespace driveby::vtbi
