#pragma once
// The reference window received from the trajectory node as a Trajectory, so the loop structures
// evaluate it exactly as they evaluate the scenario's own trajectory in `epc run`.
//
// Between samples i and i+1 each quantity is the cubic Hermite interpolant of its value and its
// next derivative at both ends (position with velocity, ..., jerk with snap; yaw with its rate);
// snap and the yaw acceleration are linear. The interpolant is exact at the samples, so a window
// sampled at the loops' query times reproduces the scenario's trajectory there; between samples
// its error is O(h^4) in the spacing h. Outside the window it holds the first/last sample.
#include <vector>

#include "epc/traj/trajectory.hpp"
#include "epc_ros/bridge.hpp"

namespace epc_ros::internal {

class WindowTrajectory final : public epc::Trajectory {
 public:
  /// Replaces the samples (increasing t). Allocates only when the window grows.
  void Assign(const std::vector<FlatSample>& samples);
  bool empty() const { return samples_.empty(); }

 private:
  void DoEvaluate(double t, epc::FlatState* out) const override;
  // The window decides what lies past the scenario's end (the trajectory node holds it at rest).
  double DoDuration() const override;

  std::vector<FlatSample> samples_;
};

}  // namespace epc_ros::internal
