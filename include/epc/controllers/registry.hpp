#pragma once
/// @file
/// Builds controllers by name from YAML settings, so scenarios pick them by name (STYLE.md
/// rule 3). A factory receives the loop it runs in (model, rate, nominal point, actuator box)
/// and its settings node; every key it does not read is reported as unknown by the caller.
///
/// Built-in names: `pd`, `lqr`, `linear_mpc`, `l1_adaptive` (augments a `nominal` controller),
/// `npe` (Ch. 3; needs the 12-state quadrotor loop: epsilon, delta, table_capacity,
/// intermediate_horizon, nlp: {max_iterations}, worker),
/// `epc` (with a `learner:` block, see learner_config.hpp, it adapts its model online:
/// AdaptiveEpc). Settings shared by the MPC-based ones (see ParseMpcProblem):
/// @code
/// horizon: 15                     # 1 .. kMaxHorizon (200)
/// Q: [400, 400, 100, 4, 4, 1]      # diagonal, or a list of rows
/// R: [10, 10, 100]
/// Qf: [...]                         # terminal weight, default Q
/// state_bounds: [{index: 0, lower: -0.35, upper: 0.35}, ...]
/// input_bounds: {lower: [...], upper: [...]}   # default (and widest): the actuator box
/// @endcode

#include <any>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "epc/controllers/controller.hpp"
#include "epc/core/linearize.hpp"
#include "epc/io/config.hpp"
#include "epc/mpc/mpc_problem.hpp"
#include "epc/traj/trajectory.hpp"

namespace epc {

/// The control loop a controller is built for.
struct ControlLoopSpec {
  std::string model_name;       ///< e.g. "quadrotor_attitude"
  double dt = 0.0;              ///< prediction step of the model below, s
  double period = 0.0;          ///< control period, s (0: equal to dt)
  bool relinearize = false;     ///< the loop relinearizes the model each step (`relinearize`)
  AffineModel model;            ///< discrete linearization about (x*, u*) at dt
  Eigen::VectorXd x_nominal;    ///< x*
  Eigen::VectorXd u_nominal;    ///< u*
  Eigen::VectorXd input_lower;  ///< actuator box
  Eigen::VectorXd input_upper;
  /// The loop's nonlinear model object (e.g. a Quadrotor), for NLP-based controllers (`npe`).
  std::any nonlinear_model;
  /// What ControllerInput::context holds in this loop (e.g. {"x", "y", "z"}), empty for nothing;
  /// a learner with `context: true` appends it to its query z.
  std::vector<std::string> context_names;

  // What offline closed-loop simulation of this loop needs (the CL-RRT of Alg. 6.1); each may be
  // empty when the loop does not provide it.
  /// The nominal nonlinear model integrated over `duration` from x with u held: `next` = x(t+T).
  std::function<void(const Eigen::VectorXd& x, const Eigen::VectorXd& u, double duration,
                     Eigen::VectorXd* next)>
      simulate;
  /// Successive linearization about (x, u) at step dt, in deviation coordinates about (x*, u*).
  std::function<void(const Eigen::VectorXd& x, const Eigen::VectorXd& u, double dt,
                     AffineModel* out)>
      linearize;
  /// The loop's flat-output map: its state reference and nominal input at a flat sample.
  std::function<void(const FlatState& flat, Eigen::Ref<Eigen::VectorXd> x,
                     Eigen::Ref<Eigen::VectorXd> u)>
      flat_reference;
  /// Which FlatState::position channels carry this loop's flat outputs (e.g. {0} for the
  /// pendulum's angle, {0, 1, 2} for a position or for roll, pitch, yaw).
  std::vector<int> flat_channels;
  /// Log names of those channels (e.g. {"theta"}).
  std::vector<std::string> flat_names;
  /// How the loop's reference window is filled when it runs: false, a preview of the trajectory
  /// (r_1..r_N along the flat outputs); true, a setpoint held over the window with zero
  /// derivatives (a cascade's inner loop, fed the outer loop's command). Alg. 6.1 presents its
  /// synthetic references the same way, so the database holds the laws the loop will need.
  bool reference_hold = false;
};

/// Factory signature.
using ControllerFactory =
    std::function<std::unique_ptr<Controller>(const ControlLoopSpec&, const ConfigNode&)>;

/// Longest MPC horizon the registry builds (the condensed QP has m N variables and its
/// factorizations grow as (m N)^3; `epc qp-export` has the same cap).
inline constexpr int kMaxHorizon = 200;

/// Parses the MPC settings above into a problem for `spec`.
/// @throws ConfigError naming the file, line and key.
MpcProblem ParseMpcProblem(const ConfigNode& settings, const ControlLoopSpec& spec);

/// The name -> factory table.
class ControllerRegistry {
 public:
  /// The registry with the built-in controllers.
  static ControllerRegistry& Instance();

  /// Adds or replaces a factory.
  void Register(const std::string& name, const std::string& description, ControllerFactory factory);

  /// Builds controller `name`. @throws ConfigError for an unknown name (listing the known ones)
  /// or bad settings.
  std::unique_ptr<Controller> Create(const std::string& name, const ControlLoopSpec& spec,
                                     const ConfigNode& settings) const;

  /// Registered names with their descriptions, sorted by name.
  std::vector<std::pair<std::string, std::string>> List() const;

 private:
  ControllerRegistry();
  struct Entry {
    std::string description;
    ControllerFactory factory;
  };
  std::vector<std::pair<std::string, Entry>> entries_;
};

}  // namespace epc
