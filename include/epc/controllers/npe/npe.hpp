#pragma once
/// @file
/// Nonlinear Partial Enumeration (NPE), Alg. 3.1 and 3.2 of Ch. 3.
///
/// Each control step (Alg. 3.1) walks the elements of the table @f$ \mathcal{M} @f$
/// (npe_element.hpp) by decreasing importance and, for each, evaluates the affine law (3.9)-(3.10)
/// at the current
/// @f$ (x_0, r) @f$, giving the full input sequence u and the active multipliers
/// @f$ \lambda_a @f$. The element is accepted iff
///  1. (3.4) for the local QP: @f$ \lambda_a \ge -\text{dual\_tolerance} @f$;
///  2. (3.5) for the local QP: @f$ \Gamma \bar u \le \gamma(\bar x_0) + \text{primal\_tolerance}
///  @f$
///     (all rows of (3.7): linearized state bounds and input bounds);
///  3. (3.11) on the *nonlinear* problem (3.1) at @f$ (x_0, r, u) @f$: the states are simulated
///     with the RK4 model along u, the NLP sensitivities (A_k, B_k) are computed along that
///     trajectory, and with the signed multipliers @f$ \lambda @f$ (from @f$ \lambda_a @f$, zero
///     off the active set) we require
///     @f$ \|\nabla_u J(u) + (\partial S x/\partial u)^T \lambda_x + \lambda_u\|_\infty \le
///     \epsilon @f$ and @f$ \max_i |\lambda_i \, g_i(x(u), u)| \le \delta @f$, where g_i is the
///     nonlinear constraint of row i on its active side (SqpSolver::KktAt). The nonlinear primal
///     residual (bound violation of the simulated states) is computed and reported in
///     Check::nonlinear but, as in the thesis, not part of the acceptance test.
///
/// The query reaches the same decisions as CheckElement (the reference path, kept for tests and
/// diagnostics) at a fraction of its cost: r is stacked and its nonzero entries found once per
/// query (the columns of K2, L2 at zero entries are skipped by every element); per element, (3.4)
/// is tested on lambda_a before u is formed, the input rows of (3.5) before the state rows; and
/// (3.11) is evaluated by NpeNonlinearTest (npe_nonlinear_test.hpp): one recorded simulation and
/// one reverse sweep for grad_u L instead of the full Jacobians (A_k, B_k) of every step, with
/// early exits that cannot change the decision.
/// The first accepted element is applied (its first input) and its importance set to the current
/// time (status kOk). If none is accepted (a miss), the intermediate controller, a LinearMpc
/// (3.12)-(3.13) about hover with horizon @f$ \tilde N < N @f$, soft state and hard input bounds,
/// gives the command (status kIntermediate), and if the background worker is idle Alg. 3.2 is
/// submitted: the NLP (3.1) at @f$ x_0 @f$ (SqpSolver), then the local QP about
/// @f$ (x_0, u_{NL}) @f$, its active set and law. Finished jobs are collected at the start of a
/// later step and their element inserted (evicting the least important one when the table is
/// full). The control path never waits for the worker.
///
/// Timing per component (Table 3.1): query, intermediate controller, NLP, local QP and add
/// element, in microseconds (`timing()`).
///
/// A hit does not allocate (tests/npe/npe_no_malloc_test.cpp); a miss may (the intermediate
/// QP's first use, a job submission) and so does collecting a finished job (the named growth).
///
/// Persistence: SaveTable/LoadTable write and read a versioned JSON file (atomically). Only
/// (x*, u_NL, active set, importance, creation time, hits) are stored; the laws are rebuilt from
/// the model on load. A file of another model, horizon, step or constraint layout is refused with a
/// message naming the mismatch.
#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "epc/controllers/background_worker.hpp"
#include "epc/controllers/baselines/linear_mpc.hpp"
#include "epc/controllers/controller.hpp"
#include "epc/controllers/npe/npe_element.hpp"
#include "epc/controllers/npe/npe_nonlinear_test.hpp"
#include "epc/core/statistics.hpp"
#include "epc/nlp/sqp_solver.hpp"

namespace epc {

/// Tunables of Npe.
struct NpeSettings {
  double epsilon = 0.05;            ///< (3.11): bound on ||grad_u L||_inf
  double delta = 0.05;              ///< (3.11): bound on |lambda_i g_i|
  double dual_tolerance = 1e-6;     ///< (3.4) for the local QP
  double primal_tolerance = 1e-4;   ///< (3.5) for the local QP
  int table_capacity = 50;          ///< maximum table size (Alg. 3.2 line 5)
  int intermediate_horizon = 5;     ///< N~ of the intermediate LinearMpc, 1 <= N~ <= N
  LinearMpcSettings intermediate;   ///< settings of the intermediate LinearMpc
  NlpSettings nlp;                  ///< settings of the background NLP solver
  BackgroundWorkerSettings worker;  ///< thread or deterministic worker
  long reserve_steps = 200000;      ///< timing samples reserved per component
  /// @throws std::invalid_argument naming the first invalid field.
  void Validate() const;
};

/// Per-component wall times of NPE (Table 3.1), microseconds.
struct NpeTiming {
  std::vector<double> query;         ///< every control step's table query
  std::vector<double> intermediate;  ///< every miss's intermediate controller
  std::vector<double> nlp;           ///< every background NLP
  std::vector<double> local_qp;      ///< every background local QP and law
  std::vector<double> add_element;   ///< every insertion into the table
};

/// Counters of what NPE did.
struct NpeInfo {
  long hits = 0;             ///< steps served by a table element
  long misses = 0;           ///< steps served by the intermediate controller
  long jobs_submitted = 0;   ///< Alg. 3.2 runs started
  long elements_added = 0;   ///< successful Alg. 3.2 runs
  long jobs_failed = 0;      ///< NLP or local QP failed (or the job threw)
  long evictions = 0;        ///< elements removed to make room
  long nonlinear_tests = 0;  ///< evaluations of (3.11) by the query (elements passing (3.4), (3.5))
  NlpStatus last_nlp_status = NlpStatus::kBadInput;  ///< of the last collected job
};

/// The NPE controller for a dynamics model (Alg. 3.1/3.2).
template <DynamicsModel Model>
class Npe final : public Controller {
 public:
  /// @param problem the NLP (3.1): horizon, step, weights and bounds.
  /// @param input_reference u^ref used in the cost on every step (size m), e.g. hover.
  /// @param x_hover, u_hover equilibrium about which the intermediate controller is linearized.
  /// @throws std::invalid_argument on inconsistent sizes or settings.
  Npe(Model model, MpcProblem problem, Eigen::VectorXd input_reference, Eigen::VectorXd x_hover,
      Eigen::VectorXd u_hover, NpeSettings settings = {});
  ~Npe() override;

  const NpeTable& table() const { return table_; }
  const NpeTiming& timing() const { return timing_; }
  const NpeInfo& info() const { return info_; }
  const NpeSettings& settings() const { return settings_; }
  /// Blocks until a submitted job has finished (not for the control path; tests and shutdown).
  void WaitForWorker() { worker_.Wait(); }

  /// Writes the table to `path` atomically.
  /// @throws std::runtime_error if the file cannot be written.
  void SaveTable(const std::string& path) const;
  /// Replaces the table by the one in `path` (laws rebuilt from the model).
  /// @throws std::invalid_argument naming the mismatch if the file belongs to another model,
  ///   horizon, step or constraint layout, is of another format/version or corrupted;
  ///   std::runtime_error if it cannot be read.
  void LoadTable(const std::string& path);

  /// Result of the acceptance test of one element (for tests and diagnostics).
  struct Check {
    bool dual_ok = false;       ///< (3.4) on the local QP
    bool primal_ok = false;     ///< (3.5) on the local QP
    NlpKktResiduals nonlinear;  ///< (3.11) residuals (only computed when dual_ok && primal_ok)
    bool accepted = false;
  };
  /// Evaluates the element at `position` for (x0, r) by the reference path (every residual of
  /// (3.11) through SqpSolver::KktAt on the full linearization); writes u (stacked). The query
  /// accepts exactly the elements this accepts, by a faster path (file comment).
  Check CheckElement(int position, const Eigen::VectorXd& x0, const Eigen::MatrixXd& reference,
                     Eigen::VectorXd* u);

  /// Builds an element about (x*, u_NL) with the given active set (used by LoadTable).
  /// @returns false if the active constraints are dependent or a row is invalid.
  bool MakeElement(const Eigen::VectorXd& x_nominal, const Eigen::VectorXd& u_nominal,
                   const std::vector<int>& rows, NpeElement* out) const;

 private:
  void DoCompute(const ControllerInput& input, ControllerOutput* out) override;
  void Collect(double now);
  void RunJob();  // Alg. 3.2, on the worker
  // The query's test of the element at `position` (same decision as CheckElement); writes u_.
  // r_stacked_ must hold the stacked reference and r_nonzero_ its first r_count_ nonzero entries.
  bool Accepts(int position, const Eigen::VectorXd& x0, const Eigen::MatrixXd& reference);

  Model model_;
  MpcProblem problem_;
  NpeSettings settings_;
  ConstraintLayout layout_;
  Eigen::MatrixXd input_reference_;  // m x N
  SqpSolver<Model> query_solver_;    // control thread: KKT (3.11) only
  TrajectoryQpBuilder builder_;
  NpeNonlinearTest<Model> nonlinear_test_;  // control thread: the query's (3.11)
  std::unique_ptr<LinearMpc> intermediate_;
  NpeTable table_;
  NpeTiming timing_;
  NpeInfo info_;
  long next_id_ = 0;
  // Query workspace.
  Eigen::VectorXd r_stacked_, xbar0_, u_, lambda_a_, lam_state_, lam_input_, ubar_, slack_;
  std::vector<int> r_nonzero_;  // indices of the nonzero entries of r_stacked_ (first r_count_)
  int r_count_ = 0;
  TrajectoryLinearization lin_;
  ControllerInput short_input_;
  // Job storage (owned by the job between TrySubmit and TryCollect).
  struct Job {
    Eigen::VectorXd x0;
    Eigen::MatrixXd reference;
    bool ok = false;
    NlpStatus nlp_status = NlpStatus::kBadInput;
    double nlp_us = 0.0;
    double local_qp_us = 0.0;
    NpeElement element;
  };
  Job job_;
  std::unique_ptr<SqpSolver<Model>> job_solver_;
  BackgroundWorker worker_;  // last: destroyed (joined) first
};

extern template class Npe<Quadrotor>;

}  // namespace epc
