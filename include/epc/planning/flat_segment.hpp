#pragma once
/// @file
/// One smooth polynomial segment of flat outputs from a flat state in motion to a target flat
/// state (the branch reference of CL-RRT, Sect. 6.1.2, Alg. 6.1 line 6).
///
/// Per position channel, @f$ \sigma(t) = \sum_{k=0}^{7} a_k \tau^k @f$, @f$ \tau = t / T @f$: the
/// start fixes position, velocity, acceleration and jerk (so a branch continues its parent
/// smoothly, @f$ C^3 @f$), the end is the target's position and velocity with acceleration and
/// jerk zero. The
/// duration T is the shortest (from a nominal guess, stretched by the sampled peak ratio) whose
/// sampled speed and acceleration norms stay within the bounds, and at least `min_duration`.
/// Beyond T the segment holds the target's position at rest.

#include <Eigen/Core>

#include "epc/traj/trajectory.hpp"

namespace epc {

class FlatSegment {
 public:
  /// Bounds on the segment's speed and acceleration norms.
  struct Bounds {
    double max_speed = 1.0;         ///< |sigma'| bound
    double max_acceleration = 1.0;  ///< |sigma''| bound
    double min_duration = 0.2;      ///< s
    void Validate() const;
  };

  /// From `start` (position, velocity, acceleration, jerk are used) to `target` (position and
  /// velocity are used). @throws std::invalid_argument for non-finite input or invalid bounds.
  FlatSegment(const FlatState& start, const FlatState& target, const Bounds& bounds);

  /// Flat outputs at t (clamped to [0, duration]; at rest after the end). Allocation-free.
  FlatState Evaluate(double t) const;
  double duration() const { return duration_; }

  /// Sampled peak speed and acceleration norms.
  Eigen::Vector2d Peaks(int samples = 64) const;

 private:
  void Fit(double duration);
  void EvaluateInto(double t, FlatState* out) const;

  FlatState start_;
  FlatState target_;
  double duration_ = 1.0;
  Eigen::Matrix<double, 8, 3> a_;  // coefficients in tau, per channel
};

}  // namespace epc
