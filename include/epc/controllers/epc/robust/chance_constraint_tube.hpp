#pragma once
/// @file
/// The chance-constrained tube of Robust EPC (Ch. 5, Sect. 5.1.2-5.1.3).
///
/// Ancillary gains (5.16). The unconstrained MPC that drives the state to the predicted mean has
/// the time-varying feedback law @f$ u_k = S_k (x_k - \mu_k) @f$ of the finite-horizon LQR with the
/// MPC's weights (the same optimum as (5.16), whose first block row is the gain on
/// @f$ \bar x_0 @f$): with @f$ P_N = Q_N @f$,
/// @f[ S_k = -(R_k + B^T P_{k+1} B)^{-1} B^T P_{k+1} A, \qquad
///     P_k = Q_k + A^T P_{k+1} (A + B S_k) . @f]
///
/// Belief propagation (5.3) with the ancillary gain in the prediction (Sect. 5.1.2) and the
/// maximum-likelihood measurement of Platt et al.: from @f$ \Sigma_0 @f$, the estimator's
/// covariance now,
/// @f[ P_k = (A + B S_k)\Sigma_k (A + B S_k)^T + W, \quad L_k = C P_k C^T + V, \quad
///     \Sigma_{k+1} = P_k - P_k C^T L_k^{-1} C P_k , @f]
/// with the measurement matrix C and covariance V the estimator reports now (the future sensor is
/// assumed to behave as the present one). Without a sensor (C empty) @f$ \Sigma_{k+1} = P_k @f$.
///
/// Learned process noise (Sect. 7.2): the model learner's predictive uncertainty of the
/// one-step perturbation enters (5.1) as a further process noise term. With the diagonal
/// variance @f$ W_{learn} = \mathrm{diag}(\sigma_{learn}^2) @f$ set by SetLearnedProcessVariance,
/// the propagation above uses @f$ W_k = W + W_{learn} @f$ at every step k of the horizon (the
/// learner is queried once, at the current z = [x_0; u_{-1}]; its uncertainty at the future
/// states is not predicted, so the current one is held, as the current sensor is). Only the
/// belief tube uses W; the two baselines ignore both terms.
///
/// Tightening (5.7)-(5.8): with @f$ \chi^2 = \chi^2_d(\alpha) @f$, the @f$ 1-\alpha @f$ quantile
/// of the chi-square distribution with d degrees of freedom (d = n in the thesis),
/// @f[ \delta^x_{k+1} = \sqrt{\chi^2\,\mathrm{diag}(\Sigma_{k+1})}, \qquad
///     \delta^u_k = \sqrt{\chi^2\,\mathrm{diag}(S_k \Sigma_k S_k^T)} , @f]
/// the half-widths of the bounding box of the @f$ 1-\alpha @f$ ellipsoid.
///
/// Input margin of the estimate (InputMargin::kEstimate, beyond the thesis). The ancillary law
/// (5.4) is applied to the state estimate, so what it adds to the command is
/// @f$ S_k(\hat x_k - \mu_k) @f$: the estimate's deviation from the nominal mean, not the
/// estimation error. With the maximum-likelihood propagation above the estimate moves only by
/// its innovations, whose covariance is the information the sensor adds,
/// @f$ P_k - \Sigma_{k+1} = P_k C^T L_k^{-1} C P_k @f$, so
/// @f[ E_{k+1} = (A + B S_k) E_k (A + B S_k)^T + P_k - \Sigma_{k+1}, \qquad
///     \delta^u_k = \sqrt{\chi^2\,\mathrm{diag}(S_k E_k S_k^T)} , @f]
/// with @f$ E_0 @f$ the block of @f$ \Sigma_0 @f$ on the bounded states (the only components in
/// which (5.18) moves @f$ \mu_0 @f$ away from the estimate) and zero elsewhere. In a direction
/// no measurement sees, E stays zero while @f$ \Sigma @f$ grows without bound: (5.8) then
/// spends the whole input interval on a feedback the estimate can never produce (the ground
/// robot's corridor, Sect. 5.2.1), whereas E spends none. The state tightening (5.7) is the
/// thesis's in both modes. kBelief, the thesis's (5.8), is the default. The box constraints of
/// (5.9) move inwards by them: @f$ x^{lo} + \delta \le x \le x^{hi} - \delta @f$ (for a box,
/// tightening by the bounding box equals tightening by the ellipsoid's suprema, Sect. 5.1.2; the
/// sign of (5.9) is written for the upper rows). A delta larger than half the interval would
/// empty it: it is capped there (the tightened interval shrinks to its midpoint) and counted as
/// saturated.
///
/// Two baselines share the interface (Sect. 5.2.2):
///  - kFixed (Fig. 5.11): constant deltas, e.g. the largest bound Robust EPC applied in a run;
///  - kSetPropagation (Fig. 5.12): recursive Pontryagin differences with the uncertainty box
///    @f$ E = Box(\delta_0) @f$, @f$ \delta_0 = \sqrt{\chi^2\,\mathrm{diag}(\Sigma_0)} @f$: the
///    error @f$ e_{k+1} = (A + B S_k) e_k + w_k @f$ with @f$ e_0, w_k \in E @f$ gives
///    @f$ \delta^x_k = \sum_{j=0}^{k} |\Phi_j|\,\delta_0 @f$, @f$ \Phi_0 = I @f$,
///    @f$ \Phi_{j+1} = (A + B S_j)\Phi_j @f$, and @f$ \delta^u_k = |S_k|\,\delta^x_k @f$. It
///    grows with the horizon and empties the tightened set where the belief tube does not.
///
/// Reuse of a dominating tube (TubeSettings::reuse_tolerance tau > 0, beyond the thesis; 0, the
/// default, recomputes every Update as the thesis does). The belief tube is monotone and
/// sub-homogeneous in the belief and the sensor noise: with W, C and the gains fixed,
/// @f$ \Sigma_0 \preceq \bar\Sigma_0 @f$ and @f$ V \preceq \bar V @f$ give
/// @f$ \Sigma_k \preceq \bar\Sigma_k @f$ at every k (each stage
/// @f$ P = A_{cl}\Sigma A_{cl}^T + W @f$ and @f$ \Sigma^+ = (P^{-1} + C^T V^{-1} C)^{-1} @f$ is
/// monotone), and for c >= 1, @f$ \Sigma_k(c\Sigma_0, cV) \preceq c\,\Sigma_k(\Sigma_0, V) @f$.
/// So an Update computes the tube for @f$ \bar\Sigma_0 = (1+\tau)\Sigma_0 @f$,
/// @f$ \bar V = (1+\tau) V @f$ and the next ones keep it while the new belief and sensor satisfy
/// @f[ \Sigma_0' \preceq \bar\Sigma_0 \preceq (1+\tau)^2 \Sigma_0', \qquad
///     V' \preceq \bar V \preceq (1+\tau)^2 V' @f]
/// (two LDL' tests each) with the same C, W and model: every delta it keeps is then at least the
/// exact one (the chance constraints still hold) and at most (1+tau) times it. The state delta
/// of the current belief (initial_state_delta, (5.17)) is always the exact one. Only the belief
/// tube with the thesis's input margin reuses (the estimate margin's E recursion is not
/// monotone in the same way); reused_updates() counts the Updates that reused.
///
/// Independent state groups (TubeSettings::split_groups, an exact rearrangement of (5.3)). When
/// no closed-loop matrix @f$ A + B S_k @f$, no gain @f$ S_k @f$, no sensor row of C and no entry
/// of V couples two groups of states (exact zeros; W is diagonal), and @f$ \Sigma_0 @f$ has no
/// entry between them, every @f$ \Sigma_k @f$ stays block-diagonal in those groups and (5.3)
/// splits into one recursion per group with that group's sensor channels (the Ch. 5
/// translational problem: three 2 x 2 recursions instead of one 6 x 6). The groups are the
/// connected components of the union of those sparsity patterns and of @f$ \Sigma_0 @f$'s,
/// found again after SetModel and whenever the sensor's or @f$ \Sigma_0 @f$'s pattern changes
/// (checked in O(n^2) each Update; an estimator that correlates every state gives one group).
/// Each group runs its whole horizon in turn, with products of its own size on the stack (fixed
/// at compile time for 1-3 and 6 states and up to 3 channels, so a 2 x 2 recursion unrolls), so
/// one group of all states still avoids the full recursion's general kernels. Where some group's L
/// is not positive definite at a step (the full recursion then skips the measurement update of
/// every group at that step), or a group exceeds kMaxSplitGroup states or channels, the full
/// recursion runs instead. The two differ by rounding only (the same nonzero terms, summed by other
/// kernels). Belief tubes with the thesis's input margin only; state_groups() reports the groups
/// the last Update used.
///
/// `Update` does not allocate once the sensor's channel count has been seen.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <string>
#include <vector>

#include "epc/mpc/mpc_problem.hpp"
#include "epc/mpc/riccati.hpp"

namespace epc {

/// How the tube is computed.
enum class TubeType {
  kBelief,          ///< belief propagation (5.3) and chance constraints (5.7)-(5.8): Robust EPC
  kFixed,           ///< constant deltas (the fixed-bound baseline of Fig. 5.11)
  kSetPropagation,  ///< recursive Pontryagin differences (the baseline of Fig. 5.12)
};

/// What the input tightening of the belief tube covers (kBelief tubes only).
enum class InputMargin {
  kBelief,    ///< (5.8): the ancillary gain on the belief covariance Sigma_k (the thesis)
  kEstimate,  ///< the ancillary gain on E_k, the estimate's deviation from the mean (above)
};

/// Name of an InputMargin ("belief", "estimate").
const char* ToString(InputMargin margin);
/// @throws std::invalid_argument naming the known margins for an unknown name.
InputMargin ParseInputMargin(const std::string& name);

/// Name of a TubeType ("belief", "fixed", "set_propagation").
const char* ToString(TubeType type);
/// @throws std::invalid_argument naming the known types for an unknown name.
TubeType ParseTubeType(const std::string& name);

/// Tunables of the tube.
struct TubeSettings {
  TubeType type = TubeType::kBelief;
  /// Chance-constraint parameter: each constraint holds with probability 1 - alpha (5.6).
  double alpha = 0.001;
  /// Degrees of freedom d of chi^2_d(alpha); 0 takes the state size n (as in (5.7)).
  int chi_square_dof = 0;
  /// What the input deltas of the belief tube cover (InputMargin; the thesis's (5.8) default).
  InputMargin input_margin = InputMargin::kBelief;
  /// Standard deviations of the process noise w_k per prediction step (n), W = diag(std^2);
  /// empty: W = 0.
  Eigen::VectorXd process_noise_std;
  /// Relative slack tau >= 0 (< 1) with which a belief tube is reused (see "Reuse of a dominating
  /// tube" above); 0 recomputes every Update (the thesis).
  double reuse_tolerance = 0.0;
  /// Split the belief recursion into independent state groups when the model, the sensor and
  /// the belief allow it (see "Independent state groups" above; the same tube to rounding).
  bool split_groups = true;
  /// kFixed: delta of each bounded state component (|S|) and of each input (m), at every step.
  Eigen::VectorXd fixed_state_delta;
  Eigen::VectorXd fixed_input_delta;

  /// @throws std::invalid_argument naming the first invalid field for a problem of n states,
  ///   m inputs and nb bounded state components.
  void Validate(int n, int m, int nb) const;
};

/// The deltas of one step (Model/Data split: the problem and settings are fixed).
class ChanceConstraintTube {
 public:
  /// The largest group (states, and sensor channels) the split recursion runs; a grouping with
  /// a larger one runs the full recursion.
  static constexpr int kMaxSplitGroup = 12;

  /// @throws std::invalid_argument on an invalid problem or settings.
  ChanceConstraintTube(MpcProblem problem, TubeSettings settings);

  /// New model (A, B): recomputes the ancillary gains S_0..S_{N-1} (5.16). Does not allocate.
  /// @throws std::invalid_argument on a size mismatch.
  void SetModel(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B);

  /// The tube for the belief now: Sigma_0 (n x n; empty for a known state), the sensor's C
  /// (channels x n; may have 0 rows) and V (channels x channels).
  /// @throws std::invalid_argument on a size mismatch (a non-finite or indefinite Sigma_0 is
  ///   not an error: the tube is then the widest one, every interval at its midpoint).
  void Update(const Eigen::MatrixXd& Sigma0, const Eigen::MatrixXd& C, const Eigen::MatrixXd& V);

  /// The diagonal of W_learn (n, variances per prediction step, finite and >= 0) added to W in
  /// the next Updates' propagation (kBelief), until replaced; empty clears it. Does not
  /// allocate. @throws std::invalid_argument naming `variance` on a wrong size or an entry that
  ///   is not finite or negative.
  void SetLearnedProcessVariance(const Eigen::Ref<const Eigen::VectorXd>& variance);
  /// diag(W_learn) in use (n; zero when none).
  const Eigen::VectorXd& learned_process_variance() const { return w_learn_; }
  /// diag(W + W_learn): the process noise variance of every prediction step (n).
  const Eigen::VectorXd& process_variance() const { return w_diag_; }

  /// chi^2_d(alpha).
  double chi_square() const { return chi_square_; }
  /// Updates that kept the previous tube (TubeSettings::reuse_tolerance > 0), since construction.
  long reused_updates() const { return reused_updates_; }
  /// Independent state groups the last belief propagation ran in (1: the full recursion).
  int state_groups() const { return state_groups_; }
  /// Whether the last Update kept the previous tube.
  bool last_update_reused() const { return last_reused_; }
  /// S_k (m x n), k = 0..N-1: u = S_k (x - mu_k).
  const std::vector<Eigen::MatrixXd>& gains() const { return S_; }
  /// Input rows at step 0 whose tightened interval shrank to its midpoint in the last Update:
  /// the tube left the first command no room (its optimizer's u_0 is pinned there).
  int emptied_first_inputs() const { return emptied_first_inputs_; }
  /// Sigma_0..Sigma_N of the tube in use (kBelief; the others keep Sigma_0 only): of the
  /// inflated belief when reuse_tolerance > 0.
  const std::vector<Eigen::MatrixXd>& covariances() const { return Sigma_; }
  /// |S| x N: column k-1 tightens the bounds of x_k (capped).
  const Eigen::MatrixXd& state_delta() const { return delta_x_; }
  /// m x N: column k tightens the bounds of u_k (capped).
  const Eigen::MatrixXd& input_delta() const { return delta_u_; }
  /// |S|: the uncapped delta of the current state, delta_0 = sqrt(chi^2 diag(Sigma_0)) (5.17).
  const Eigen::VectorXd& initial_state_delta() const { return delta_0_; }
  /// State and input rows whose delta reached half their interval in the last Update.
  int saturated_rows() const { return saturated_; }
  /// The first step k (1..N) whose tightened state set is empty (a delta reached half an
  /// interval), or 0 if none: where the set-propagation tube gives up (Fig. 5.12).
  int first_empty_step() const { return first_empty_; }
  const MpcProblem& problem() const { return problem_; }
  const TubeSettings& settings() const { return settings_; }

 private:
  void Cap();
  void Widest();
  // Reuse of a dominating tube: whether the cached one covers (Sigma0, C, V), and the inflated
  // belief and sensor noise a recomputed tube is built for.
  bool CachedTubeCovers(const Eigen::MatrixXd& Sigma0, const Eigen::MatrixXd& C,
                        const Eigen::MatrixXd& V);
  // upper - scale * lower is positive semidefinite (an LDL' test on the given workspace).
  static bool Dominates(const Eigen::MatrixXd& upper, const Eigen::MatrixXd& lower, double scale,
                        Eigen::MatrixXd* difference, Eigen::LDLT<Eigen::MatrixXd>* ldlt);
  void CacheInflated(const Eigen::MatrixXd& C, const Eigen::MatrixXd& V);
  // Independent state groups: the grouping for the model, the sensor (C, V) and the belief
  // Sigma0 (n x n), whether their nonzero patterns changed since, and the blocked belief
  // propagation (5.3), (5.7)-(5.8).
  bool SensorPatternChanged(const Eigen::MatrixXd& C, const Eigen::MatrixXd& V) const;
  bool BeliefPatternChanged(const Eigen::MatrixXd& Sigma0) const;
  void Regroup(const Eigen::MatrixXd& C, const Eigen::MatrixXd& V, const Eigen::MatrixXd& Sigma0);
  int Root(int i);
  void Join(int a, int b);
  // False (Sigma_k partly written) when some group's L was not positive definite at a step.
  bool PropagateInGroups(const Eigen::MatrixXd& C, const Eigen::MatrixXd& V);

  MpcProblem problem_;
  TubeSettings settings_;
  double chi_square_ = 0.0;
  Eigen::VectorXd w_fixed_, w_learn_, w_diag_;  // diag(W), diag(W_learn), their sum
  std::vector<Eigen::MatrixXd> S_, Acl_, Sigma_;
  Eigen::MatrixXd delta_x_, delta_u_, half_x_, half_u_;
  Eigen::VectorXd delta_0_;
  int saturated_ = 0;
  int first_empty_ = 0;
  int emptied_first_inputs_ = 0;
  // The cached tube's inflated belief and sensor (reuse_tolerance > 0).
  bool cache_valid_ = false;
  bool last_reused_ = false;
  long reused_updates_ = 0;
  Eigen::MatrixXd cache_C_, cache_V_;
  Eigen::MatrixXd difference_, difference_v_;  // n x n and channels x channels
  // Sized by their first test (built apart then: a failed allocation leaves them as they were).
  Eigen::LDLT<Eigen::MatrixXd> ldlt_, ldlt_v_;
  // Independent state groups: group g has the states order_[group_begin_(g), group_begin_(g+1))
  // (ascending), the channels channel_order_[channel_begin_(g), ...) and the inputs
  // group_inputs_[input_begin_(g), ...); its blocks of A + B S_k (s x s, column-major) and its
  // inputs' rows of S_k (row-major) for k = 0..N-1 follow one another in acl_blocks_ from
  // acl_offset_(g) and in gain_blocks_ from gain_offset_(g).
  bool groups_valid_ = false;    // for the model in use and the pattern of sensor_C_, sensor_V_
  bool groups_fit_ = false;      // every group and its channels within kMaxSplitGroup
  bool off_group_zero_ = false;  // Sigma_1..Sigma_N are zero between the groups
  int num_groups_ = 1;
  int state_groups_ = 1;
  Eigen::VectorXi parent_, group_of_, order_;  // n
  Eigen::VectorXi group_run_;  // n: the groups by class (size, channels), equal ones adjacent
  Eigen::VectorXi group_begin_, channel_begin_, input_begin_;  // n + 1
  Eigen::VectorXi channel_order_, channel_rep_;                // channels
  Eigen::VectorXi input_group_, group_inputs_;  // m; input_group_: the group its gain reads, or -1
  Eigen::Matrix<std::ptrdiff_t, Eigen::Dynamic, 1> acl_offset_, gain_offset_;  // n
  std::vector<double> acl_blocks_, gain_blocks_;  // N n^2 and N m n: room for any grouping
  Eigen::MatrixXd sensor_C_, sensor_V_;
  Eigen::MatrixXd belief_;  // n x n: Sigma0 at the last Regroup (its nonzeros join groups)
  // Workspace.
  Eigen::MatrixXd P_, PCt_, L_, T_, Phi_, Phi_next_, Sn_, M_, E_, gain_;
  Eigen::VectorXd box_, sum_;
  Eigen::LLT<Eigen::MatrixXd> llt_{Eigen::MatrixXd::Identity(1, 1)};
  Eigen::MatrixXd riccati_P_;
  RiccatiWorkspace riccati_;
};

}  // namespace epc
