// The scenario's plant and estimator stepped from outside, in `epc run`'s order: the plant under
// the command, the estimator's prediction with it, then its correction with the new measurement.
#include <Eigen/Core>
#include <cmath>

#include "epc/runner/scenario_setup.hpp"
#include "epc/runner/scenario_trajectory.hpp"
#include "epc/sim/plant.hpp"
#include "epc_ros/bridge.hpp"
#include "loaded_scenario.hpp"

namespace epc_ros {

struct PlantBridge::Impl {
  internal::LoadedScenario scenario;
  epc::PlantSetup plant;
  std::unique_ptr<epc::StateEstimator> estimator;
  std::vector<double> lower, upper, safe;
  Eigen::VectorXd u;
  PlantSample sample;
  // Time as t_base + steps * step_dt while the step stays the same, so a fixed-step run has
  // exactly `epc run`'s times k dt (the sensors' schedules read them).
  double t_base = 0.0, step_dt = 0.0;
  long steps = 0;

  explicit Impl(const ScenarioSelection& selection)
      : scenario(internal::LoadScenario(selection)), plant(scenario.BuildPlant()) {
    const epc::ScenarioTrajectory traj =
        epc::BuildScenarioTrajectory(scenario.root.Child("trajectory"), scenario.seed);
    estimator = epc::BuildScenarioEstimator(scenario.root, plant, scenario.seed);
    internal::CopyTo(plant.input_lower, &lower);
    internal::CopyTo(plant.input_upper, &upper);
    internal::CopyTo(plant.u_nominal, &safe);
    u = plant.u_nominal;
    const int n = plant.state_size();
    const Eigen::VectorXd x0 = plant.initial_state(traj.trajectory->Evaluate(0.0));
    plant.plant->Reset(x0, 0.0);
    if (plant.prepare) plant.prepare(*plant.plant);
    if (estimator) estimator->Reset(x0, Eigen::MatrixXd::Identity(n, n) * 1e-4);
    sample.t = 0.0;
    Measure(epc::PlantStatus::kOk);
  }

  void Measure(epc::PlantStatus status) {
    const Eigen::VectorXd& x = plant.plant->state();
    internal::CopyTo(x, &sample.truth);
    if (estimator) {
      estimator->Correct(x, sample.t);
      internal::CopyTo(estimator->mean(), &sample.estimate);
      const Eigen::MatrixXd& P = estimator->covariance();
      const auto n = static_cast<std::size_t>(P.rows());
      sample.covariance.resize(n * n);
      for (std::size_t i = 0; i < n * n; ++i) {
        sample.covariance[i] =
            P(static_cast<Eigen::Index>(i / n), static_cast<Eigen::Index>(i % n));
      }
    } else {
      sample.estimate = sample.truth;
      sample.covariance.clear();
    }
    sample.ok = status == epc::PlantStatus::kOk;
    sample.status = epc::ToString(status);
  }

  const PlantSample& Step(const std::vector<double>& command, double dt) {
    for (Eigen::Index i = 0; i < u.size(); ++i) {
      const auto j = static_cast<std::size_t>(i);
      u(i) = j < command.size() && std::isfinite(command[j]) ? command[j] : safe[j];
    }
    const epc::PlantStatus status = plant.plant->Step(u, dt);
    if (estimator) estimator->Predict(u, dt);
    if (dt != step_dt) {
      t_base = sample.t;
      step_dt = dt;
      steps = 0;
    }
    ++steps;
    sample.t = t_base + static_cast<double>(steps) * step_dt;
    Measure(status);
    return sample;
  }
};

PlantBridge::PlantBridge(const ScenarioSelection& selection)
    : impl_(std::make_unique<Impl>(selection)) {}
PlantBridge::~PlantBridge() = default;

const std::vector<std::string>& PlantBridge::state_names() const {
  return impl_->plant.state_names;
}
const std::vector<std::string>& PlantBridge::input_names() const {
  return impl_->plant.input_names;
}
const std::vector<double>& PlantBridge::input_lower() const { return impl_->lower; }
const std::vector<double>& PlantBridge::input_upper() const { return impl_->upper; }
const std::vector<double>& PlantBridge::safe_command() const { return impl_->safe; }
const PlantSample& PlantBridge::sample() const { return impl_->sample; }
const PlantSample& PlantBridge::Step(const std::vector<double>& u, double dt) {
  return impl_->Step(u, dt);
}

}  // namespace epc_ros
