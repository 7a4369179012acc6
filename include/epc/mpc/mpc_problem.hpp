#pragma once
/// @file
/// Description of the linear MPC problem (2.1)/(4.2) that every controller in epc condenses:
/// @f[ \min_{\bar u} \sum_{k=0}^{N-1} \tfrac12 (\bar x_{k+1} - \bar r_{k+1})^T Q_{k+1}
///     (\bar x_{k+1} - \bar r_{k+1}) + \tfrac12 (\bar u_k - \bar u_p)^T R_k (\bar u_k - \bar u_p)
/// @f]
/// @f[ \text{s.t.}\; \bar x_{k+1} = A \bar x_k + B \bar u_k + \tilde c, \quad
///     x^{lo}_{k+1} \le S x_{k+1} \le x^{hi}_{k+1}, \quad u^{lo}_k \le u_k \le u^{hi}_k, @f]
/// with deviations @f$ \bar x = x - x^* @f$, @f$ \bar u = u - u^* @f$ from a nominal point.
/// `S` selects a chosen subset of the state components (box constraints; Sect. 4.1.2 uses
/// @f$ G_x = [S; -S] @f$). Bounds are given in absolute coordinates; the builder moves them to
/// deviation coordinates. Infinite bounds are allowed and produce inactive rows.

#include <Eigen/Core>
#include <vector>

namespace epc {

/// Horizon, weights and box constraints of a linear MPC problem (configuration, immutable once
/// handed to a builder).
struct MpcProblem {
  int state_size = 0;  ///< n
  int input_size = 0;  ///< m
  int horizon = 0;     ///< N
  double dt = 0.0;     ///< control step, s

  std::vector<Eigen::MatrixXd> Q;  ///< Q_1..Q_N (n x n each; Q_N is the terminal weight)
  std::vector<Eigen::MatrixXd> R;  ///< R_0..R_{N-1} (m x m each, positive definite)

  std::vector<int> bounded_states;  ///< indices of state components with box bounds (S)
  Eigen::MatrixXd state_lower;      ///< |S| x N; column k-1 bounds S x_k (absolute)
  Eigen::MatrixXd state_upper;      ///< |S| x N
  Eigen::MatrixXd input_lower;      ///< m x N; column k bounds u_k (absolute)
  Eigen::MatrixXd input_upper;      ///< m x N

  /// Penalize u_k - u_r,k, with u_r the trajectory's nominal input (Sect. 6.1.1), instead of
  /// u_k - u*: the feedforward a trajectory needs (e.g. the flatness force m (a + g e3) of a
  /// translational loop) is then not fought by R. Off by default (the hover-centred cost).
  bool track_input_reference = false;

  /// A problem with the same Q on steps 1..N-1, terminal weight Qf on step N, the same R on every
  /// step, no state bounds and unbounded inputs.
  static MpcProblem Uniform(int horizon, double dt, const Eigen::MatrixXd& Q,
                            const Eigen::MatrixXd& R, const Eigen::MatrixXd& Qf);

  /// Same bounds on the chosen state components at every step 1..N.
  void SetStateBounds(const std::vector<int>& indices, const Eigen::VectorXd& lower,
                      const Eigen::VectorXd& upper);
  /// Same input bounds at every step 0..N-1.
  void SetInputBounds(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper);

  int num_bounded_states() const { return static_cast<int>(bounded_states.size()); }
  int num_variables() const { return input_size * horizon; }
  /// Rows of S B (one per bounded state component and step).
  int num_state_rows() const { return num_bounded_states() * horizon; }

  /// @throws std::invalid_argument naming the first inconsistent field.
  void Validate() const;
};

}  // namespace epc
