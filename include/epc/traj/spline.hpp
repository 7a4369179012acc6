#pragma once
/// @file
/// Minimum-snap polynomial spline through waypoints (the trajectories of Ch. 4 and 6).
///
/// Each segment i of duration @f$ T_i @f$ is a 7th-order polynomial per flat output,
/// @f$ \sigma(t) = \sum_{k=0}^{7} c_{ik} \tau^k @f$, @f$ \tau = (t - t_i)/T_i \in [0, 1] @f$.
/// Minimizing @f$ \int \|\sigma^{(4)}\|^2 dt @f$ with the waypoints fixed gives piecewise degree-7
/// polynomials that are @f$ C^6 @f$ at interior waypoints; with velocity, acceleration and jerk
/// fixed at both ends (zero by default: rest to rest), the coefficients solve one square sparse
/// linear system (shared by x, y, z and yaw):
///  - ends: @f$ \sigma = w_0, w_M @f$ and derivatives 1..3 as given;
///  - interior knot i: @f$ \sigma_{i-1}(1) = \sigma_i(0) = w_i @f$ and derivatives 1..6 continuous.
/// Time allocation for bounds (`FitWithBounds`): segment times are
/// @f$ T_i = s_i T_i^0 @f$ with the nominal @f$ T_i^0 = \max(d_i / v_{max}, \sqrt{d_i / a_{max}})
/// @f$
/// (@f$ d_i @f$ the waypoint distance). Each pass measures every segment's sampled peak ratio
/// @f$ r_i = \max(\|v\|_{max,i} / v_{max}, \sqrt{\|a\|_{max,i} / a_{max}}) @f$ and updates
/// @f$ \log s_i \mathrel{+}= \log(r_i / 0.95) @f$ (clamped to a factor 2), then raises the
/// field so that neighbouring factors differ by at most 10 %
/// (@f$ |\log s_i - \log s_{i+1}| \le \log 1.1 @f$) and neighbouring times by at most 1.5x
/// (@f$ T_i / T_{i+1} \in [2/3, 3/2] @f$): a segment stretched alone between shorter
/// neighbours overshoots its waypoints and gets faster, not slower. Passes stop when
/// every @f$ r_i \in [0.85, 1] @f$ or the field stops changing. The pass with the shortest
/// duration after the last step is kept: one uniform scale @f$ T \to \alpha T @f$,
/// @f$ \alpha = \max_i r_i @f$ (exact: derivatives of order k scale by @f$ \alpha^{-k} @f$), so
/// the sampled peaks respect @f$ \|v\| \le v_{max} @f$ and @f$ \|a\| \le a_{max} @f$ with the worst
/// segment on its bound and @f$ \alpha @f$ near 1 (the other segments keep their own factors;
/// a short segment next to a long one stays below its bound by the caps).

#include <Eigen/Core>
#include <limits>
#include <vector>

#include "epc/traj/trajectory.hpp"

namespace epc {

class MinimumSnapSpline final : public Trajectory {
 public:
  struct BoundSettings {
    double max_speed = std::numeric_limits<double>::infinity();         ///< m/s
    double max_acceleration = std::numeric_limits<double>::infinity();  ///< m/s^2
    int samples_per_segment = 64;  ///< where the peaks are measured
    double margin = 0.995;         ///< peaks are scaled to margin * bound
    int iterations = 20;           ///< at most this many per-segment reallocation passes
    void Validate() const;
  };

  /// Spline through `waypoints` (3 x (M+1)) and `yaws` (M+1, empty for zero yaw) with segment
  /// durations `segment_times` (M), at rest at both ends.
  /// @throws std::invalid_argument for mismatched sizes, fewer than 2 waypoints or times <= 0.
  MinimumSnapSpline(const Eigen::Matrix3Xd& waypoints, const Eigen::VectorXd& yaws,
                    const Eigen::VectorXd& segment_times);

  /// Spline through the waypoints with segment times allocated to respect the bounds.
  static MinimumSnapSpline FitWithBounds(const Eigen::Matrix3Xd& waypoints,
                                         const Eigen::VectorXd& yaws, const BoundSettings& bounds);

  int segment_count() const { return static_cast<int>(segment_times_.size()); }
  const Eigen::VectorXd& segment_times() const { return segment_times_; }
  /// Time of knot i (0 .. M).
  double knot_time(int i) const { return knots_[i]; }
  /// Sampled peak speed and acceleration norms of segment i.
  Eigen::Vector2d SegmentPeaks(int i, int samples) const;

 private:
  using Coefficients = Eigen::Matrix<double, 8, 4>;  // columns: x, y, z, yaw
  void Solve(const Eigen::Matrix3Xd& waypoints, const Eigen::VectorXd& yaws);
  // Segment holding t and the normalized time tau in [0, 1] within it.
  int SegmentAt(double t, double* tau) const;
  void DoEvaluate(double t, FlatState* out) const override;
  double DoDuration() const override { return knots_.back(); }

  Eigen::VectorXd segment_times_;
  std::vector<double> knots_;
  std::vector<Coefficients> coefficients_;
};

}  // namespace epc
