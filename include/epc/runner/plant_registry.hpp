#pragma once
/// @file
/// Builds the simulated plant of a scenario by name, with everything the plant-generic runner
/// needs to know about it (STYLE.md rule 3, like the controller registry): the true plant with the
/// effects the controllers' model lacks, its state and input names, its actuator box, the nominal
/// model and operating point the controllers are built on, how a flat-output trajectory becomes a
/// full-state reference, the sensors an estimator can use, and plant-specific metrics.
///
/// A new plant is one registration (a factory returning a PlantSetup) plus its model; the runner,
/// the loop structures, the log and the metrics need no edit. Built-in plants
/// (src/runner/plants/):
///  - `quadrotor` (App. A.1): the Odeint quadrotor with motor lag, rotor and quadratic drag, input
///    delay, wind fields, torque regions and parameter changes (sim/quadrotor_plant.hpp); the
///    controllers' models are the drag-free, lag-free 12-state model and its translational and
///    attitude sub-models (structures `single` and `cascade`).
///  - `skid_steer` (App. A.2, Ch. 5): eq. (A.2) with wheel slip (traction factors below 1) and
///    slower velocity loops than the model's; the controllers' model has no slip.
///  - `pendulum` (Ch. 6.2.1): a heavier bob than the model's and viscous friction at the pivot
///    that the model lacks.

#include <Eigen/Core>
#include <any>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "epc/controllers/registry.hpp"
#include "epc/io/config.hpp"
#include "epc/runner/run_log.hpp"
#include "epc/runner/state_estimator.hpp"
#include "epc/sim/plant.hpp"
#include "epc/traj/trajectory.hpp"

namespace epc {

/// What a plant registration provides to the runner.
struct PlantSetup {
  std::string type;                      ///< the registered name, e.g. "pendulum"
  std::unique_ptr<Plant> plant;          ///< the true system
  std::vector<std::string> state_names;  ///< log column names of the n states
  std::vector<std::string> input_names;  ///< log column names of the m inputs
  /// Units of the states and inputs ("m", "rad/s", ...; same order as the names; empty: none
  /// given), written to summary.json for the plots' axes.
  std::vector<std::string> state_units, input_units;
  Eigen::VectorXd input_lower;  ///< actuator box (m)
  Eigen::VectorXd input_upper;
  Eigen::VectorXd x_nominal;                 ///< operating point x* of the nominal model
  Eigen::VectorXd u_nominal;                 ///< u* (also the loops' safe command)
  std::string default_structure = "single";  ///< used when `control.structure` is absent
  double integrator_step_s = 1e-3;  ///< the plant's fine integration step (for run-size checks)

  /// The nominal model's loop at prediction step dt (structure `single`).
  std::function<ControlLoopSpec(double dt)> loop_spec;
  /// Successive linearization: the nominal model's RK4 affine model at step dt about (x, u),
  /// written in deviation coordinates about (x*, u*) (so c~ absorbs the point's offset).
  std::function<void(const Eigen::VectorXd& x, const Eigen::VectorXd& u, double dt,
                     AffineModel* out)>
      linearize;
  /// Full-state reference (size n) and nominal input u_r (size m) at a flat-output sample.
  std::function<void(const FlatState& flat, Eigen::Ref<Eigen::VectorXd> x,
                     Eigen::Ref<Eigen::VectorXd> u)>
      reference;
  /// Initial true state at the trajectory's first sample (at rest).
  std::function<Eigen::VectorXd(const FlatState& flat)> initial_state;
  /// Called after the plant is reset (e.g. the quadrotor's motors at hover thrust). Optional.
  std::function<void(Plant& plant)> prepare;

  /// The tracked output: state indices compared with the reference (e.g. px, py, pz), the
  /// indices of their rates (for cross-track and velocity-limit metrics), and how metrics name it.
  std::vector<int> tracked;
  std::vector<int> tracked_rates;
  std::string tracked_quantity = "position";  ///< metric names: `<quantity>_rmse_<unit>`
  std::string tracked_unit = "m";

  /// Disturbance truth logged each step as `dist_<name>` (may be empty).
  std::vector<std::string> disturbance_names;
  std::function<void(double* values)> disturbance_values;

  /// Sensors for `estimator.measurement`, the first being the default.
  std::vector<std::pair<std::string, MeasurementSettings>> measurements;
  Eigen::VectorXd process_noise_std;  ///< default estimator process noise (n), per step
  /// An EKF or UKF on the nominal model.
  std::function<std::unique_ptr<StateEstimator>(const EstimatorSpec&)> make_estimator;

  /// Plant-specific metrics from the finished log (optional). `primary_loop` names the loop that
  /// runs every step (its columns are `<primary_loop>_status`, ...).
  std::function<void(const RunLog& log, const std::string& primary_loop,
                     std::map<std::string, double>* metrics)>
      extra_metrics;
  /// Bounds to draw in the plots, by log column (the plant's own, e.g. torque limits).
  std::map<std::string, std::pair<double, double>> plot_bounds;

  /// Plant data that structures other than `single` need (e.g. QuadrotorParameters).
  std::any parameters;

  int state_size() const { return static_cast<int>(state_names.size()); }
  int input_size() const { return static_cast<int>(input_names.size()); }
};

/// What a plant factory reads.
struct PlantContext {
  const ConfigNode& plant;         ///< the `plant:` block
  const ConfigNode* disturbances;  ///< the `disturbances:` list, or null
  const ConfigNode& metrics;       ///< the `metrics:` block (plant-specific keys)
  std::uint64_t seed = 0;
};

using PlantFactory = std::function<PlantSetup(const PlantContext&)>;

/// The name -> plant factory table.
class PlantRegistry {
 public:
  /// The registry with the built-in plants.
  static PlantRegistry& Instance();

  /// Adds or replaces a plant.
  void Register(const std::string& name, const std::string& description, PlantFactory factory);

  /// Builds plant `context.plant.type`. @throws ConfigError for an unknown type (listing the
  ///   known ones) or bad settings; checks that the setup is complete and consistently sized.
  PlantSetup Create(const PlantContext& context) const;

  /// Registered names with their descriptions, sorted by name.
  std::vector<std::pair<std::string, std::string>> List() const;

 private:
  PlantRegistry();
  struct Entry {
    std::string description;
    PlantFactory factory;
  };
  std::vector<std::pair<std::string, Entry>> entries_;
};

}  // namespace epc
