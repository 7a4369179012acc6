// The scenario's trajectory, built by the runner's reader (runner/scenario_trajectory.hpp).
#include "epc/runner/scenario_trajectory.hpp"
#include "epc_ros/bridge.hpp"
#include "loaded_scenario.hpp"

namespace epc_ros {

struct TrajectoryBridge::Impl {
  epc::ScenarioTrajectory trajectory;
  double duration = 0.0;
};

TrajectoryBridge::TrajectoryBridge(const ScenarioSelection& selection) : impl_(new Impl) {
  const internal::LoadedScenario s = internal::LoadScenario(selection);
  impl_->trajectory = epc::BuildScenarioTrajectory(s.root.Child("trajectory"), s.seed);
  impl_->duration = s.root.Get<double>("duration_s", impl_->trajectory.trajectory->duration());
}
TrajectoryBridge::~TrajectoryBridge() = default;

double TrajectoryBridge::duration_s() const { return impl_->duration; }

FlatSample TrajectoryBridge::Sample(double t) const {
  const epc::FlatState f = impl_->trajectory.trajectory->Evaluate(t);
  FlatSample s;
  s.t = t;
  for (int i = 0; i < 3; ++i) {
    s.position[i] = f.position(i);
    s.velocity[i] = f.velocity(i);
    s.acceleration[i] = f.acceleration(i);
    s.jerk[i] = f.jerk(i);
    s.snap[i] = f.snap(i);
  }
  s.yaw = f.yaw;
  s.yaw_rate = f.yaw_rate;
  s.yaw_acceleration = f.yaw_acceleration;
  return s;
}

std::vector<FlatSample> TrajectoryBridge::Window(double t0, double spacing, int count) const {
  std::vector<FlatSample> out;
  out.reserve(static_cast<std::size_t>(count > 0 ? count : 0));
  for (int i = 0; i < count; ++i) out.push_back(Sample(t0 + static_cast<double>(i) * spacing));
  return out;
}

}  // namespace epc_ros
