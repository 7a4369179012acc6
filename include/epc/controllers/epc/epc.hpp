#pragma once
/// @file
/// Experience-driven Predictive Control, Alg. 4.1 (Ch. 4.1).
///
/// Each step, with the current affine model (4.1)
/// @f$ \bar x_{k+1} = A\bar x_k + B\bar u_k + \tilde c @f$ about the nominal (x*, u*), the
/// condensed QP (4.3) of the receding-horizon problem (4.2) is formed, and the database
/// @f$ \mathcal{M} @f$ (ExperienceDatabase) is walked in importance order. The first element whose
/// parameterized law (4.5) and multipliers (4.7) pass the KKT test (KktQuery) gives the command
/// @f$ u^* + u_0 @f$ and has its importance set to the current time (lines 6-12). On a miss
/// (lines 14-21) the command comes from the intermediate controller: the short-horizon
/// (@f$ \tilde N \le N @f$) soft-constrained MPC (3.12)-(3.13) with the current model, hard input
/// bounds and slack on the state bounds (SoftQpSolver); meanwhile the full-horizon QP is solved by
/// DenseQpSolver on the BackgroundWorker and its optimal active set becomes a new element (merged
/// if already stored; the least important element is evicted when the table is full).
///
/// Adaptation. `SetOffset(c~, u_p)` changes only the offset and the compensating input of (4.2):
/// H and Gamma are unchanged, so every element keeps its precomputed law and a hit costs a few
/// small matrix-vector products. `SetModel(model)` with a new (A, B) rebuilds the QP and
/// refactorizes H at the next step, and the query runs the per-step setup path (laws stale) until
/// `PrecomputeLaws()` rebuilds the laws for the model then current. New elements learned while
/// (A, B) stay fixed get their law computed on the worker.
///
/// Per-step offsets. A learned perturbation p_hat(z) evaluated along the predicted trajectory
/// gives one offset per horizon step; `SetStepOffsets(C~, U_p)` makes the prediction model of
/// (4.2) @f$ \bar x_{j+1} = A\bar x_j + B\bar u_j + \tilde c_j @f$ and its input cost
/// @f$ (\bar u_j - u_{\hat p,j})^T R_j (\bar u_j - u_{\hat p,j}) @f$, j = 0..N-1. The offsets enter
/// the condensed QP (4.3) only through c (@f$ c_{j+1} = A c_j + \tilde c_j @f$), h and
/// @f$ \gamma @f$, affinely, exactly like the reference: H and @f$ \Gamma @f$ are unchanged, so the
/// precomputed laws (4.5)-(4.7) and the KKT test stay valid and only their parameter vector
/// changes (see condensed_qp.hpp). `SetOffset(c~, u_p)` is SetStepOffsets with every column equal
/// (the controller holds the per-step form in both cases, with bit-identical arithmetic). The
/// intermediate controller uses the first N~ columns, and a background solve the QP formed with
/// all N, so a stored law is learned with the offsets of the step that missed.
///
/// Per-step setup. With (A, B) fixed for a step, a set-point reference (one column over the
/// window) and one offset (SetOffset, or step offsets whose columns are all equal), the data the
/// KKT tests share come from one precomputed linear map
/// (UnconstrainedOptimumMap, built once the structure has survived a step and such a window
/// appears, four of its 3n + m columns per step so that no step pays the whole build); until
/// then, otherwise, and with
/// `EpcSettings::optimum_map` off, from the condensed offsets (CondensedQpBuilder::UpdateOffsets,
/// then H^-1 h). Both give the same decisions; the condensed offsets of the full QP are then
/// formed only when a miss hands the QP to the worker. The map has a single c~ and u_p, so a step
/// whose step offsets differ between columns takes the condensed offsets (the general path: a
/// step then costs what a moving-reference step costs).
///
/// Shifted candidates. Tracking a moving reference, a bound that binds over a run of horizon
/// steps moves the run one step earlier every control step, so each step may lie in a critical
/// region of its own, visited for one step; a background result, computed for the step that
/// missed, then arrives after the region has been left. With `shifted_candidate` on, a miss first
/// tests the shift (ShiftActiveSet) of the last active set known optimal - the last hit, or the
/// last background result, by the control steps (of dt) since the step it was optimal at - with
/// the KKT test on the per-step setup path. If it passes it is applied (it is the optimum of (4.3))
/// and stored as a new element (law computed, importance now), and it becomes the set the next
/// miss shifts. A loaded database starts from its most important element at its importance. This
/// extends Alg. 4.1 (whose elements come only from the worker's QPs); the command is the same
/// optimum, found without waiting for the worker.
///
/// Real-time properties. A hit step with fixed (A, B) does not allocate (tested), SetOffset or
/// SetStepOffsets included. The control path
/// never waits for the worker: hand-off is the lock-free one-slot protocol of BackgroundWorker,
/// and a job is submitted only when the worker is idle (a miss while it is busy just uses the
/// intermediate command). Commands are clamped to the input box, so neither a hit (feasible within
/// the primal tolerance) nor the intermediate controller can exceed the input bounds.
///
/// Persistence. `SaveDatabase`/`LoadDatabase` write and read a versioned JSON file (atomically
/// replaced) holding the model name and sizes, the horizon, the constraint layout (number of
/// one-sided rows and bounded state indices), the elements with their statistics, and an FNV-1a
/// checksum; a file of another model, horizon or layout, or a truncated or corrupted one, is
/// refused with a message saying which, and the current database is left untouched.

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "epc/controllers/background_worker.hpp"
#include "epc/controllers/controller.hpp"
#include "epc/controllers/epc/experience_database.hpp"
#include "epc/controllers/epc/kkt_query.hpp"
#include "epc/controllers/epc/successor_order.hpp"
#include "epc/core/linearize.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/mpc/unconstrained_optimum_map.hpp"
#include "epc/qp/soft_qp_solver.hpp"

namespace epc {

/// What EPC controls: the MPC problem (4.2) on an affine model about (x*, u*).
struct EpcSetup {
  std::string model_name;     ///< recorded in database files (e.g. "attitude")
  MpcProblem problem;         ///< horizon N, weights, box constraints
  AffineModel model;          ///< initial (A, B, c~) about (x*, u*)
  Eigen::VectorXd x_nominal;  ///< x*
  Eigen::VectorXd u_nominal;  ///< u* (clamped to the input box, the safe command)
};

/// Tunables of Epc.
struct EpcSettings {
  /// Largest number of elements in the database (Alg. 4.1 line 18).
  int max_table_size = 200;
  /// Tolerances of the KKT test.
  KktQuerySettings kkt;
  /// Horizon N~ of the intermediate controller (3.12), 1 <= N~ <= N.
  int intermediate_horizon = 5;
  /// Quadratic slack weight S of (3.13).
  double slack_quadratic_weight = 1e4;
  /// Exact-penalty (L1) slack weight of the intermediate QP (>= 0).
  double slack_linear_weight = 1e2;
  /// Solve missed QPs in the background and store their active sets.
  bool learn = true;
  /// On a miss, test the receding-horizon shift of the last optimal active set
  /// (shifted_active_set.hpp) before the intermediate controller; a hit is stored (see the file
  /// comment). Off (the default): Alg. 4.1 as printed, the database grows only by background
  /// solves.
  bool shifted_candidate = false;
  /// The order of the database search (successor_order.hpp). kSuccessors, the default, tries
  /// the previous law and its observed successors first, then the rest by importance; kImportance
  /// is Alg. 4.1's walk (`search_order: importance`). The KKT test decides a hit either way, so
  /// both apply the same optimal command; only the candidates tested per query differ (on the
  /// attitude closed loop's constrained steps 2.2 instead of 33.5, README "Speed").
  SearchOrder search_order = SearchOrder::kSuccessors;
  /// Where and when background solves run.
  BackgroundWorkerSettings worker;
  /// Settings of the intermediate and background QP solvers.
  QpSettings qp;
  /// Per-step setup by the precomputed UnconstrainedOptimumMap on set-point steps (see the file
  /// comment); off: always the condensed offsets.
  bool optimum_map = true;

  /// @throws std::invalid_argument naming the first invalid field.
  void Validate() const;
};

/// What the last Compute did.
struct EpcStepInfo {
  KktQueryInfo query;              ///< the database walk
  bool hit = false;                ///< a stored law was applied
  bool structure_changed = false;  ///< (A, B) changed: QP rebuilt and H refactorized
  bool optimum_map = false;        ///< the per-step setup used the UnconstrainedOptimumMap
  bool map_built = false;          ///< the map's build completed this step
  bool submitted = false;          ///< the full QP was handed to the worker
  bool absorbed = false;           ///< a worker result was collected at the start of the step
  InsertResult inserted;           ///< what the absorbed result did to the database
  /// The hit was the shifted active set (not stored before this step; `inserted` says where it
  /// went).
  bool shifted = false;
  QpStatus intermediate_status = QpStatus::kSolved;  ///< on a miss
  int intermediate_iterations = 0;
};

class Epc final : public Controller {
 public:
  /// @throws std::invalid_argument on an inconsistent setup or invalid settings (naming the
  ///   field), or if the condensed Hessian is not positive definite.
  explicit Epc(EpcSetup setup, EpcSettings settings = {});
  ~Epc() override;

  /// New affine model. If (A, B) differ from the current ones, the next step rebuilds the QP
  /// (setup path); otherwise only c~ is taken (as SetOffset: every step's offset becomes c~; the
  /// compensating inputs are kept).
  /// @throws std::invalid_argument on a size mismatch or a non-finite entry.
  void SetModel(const AffineModel& model);

  /// New offset c~ (size n) and compensating input u_p (size m, deviation coordinates; may be
  /// empty for zero) of (4.2), the same at every horizon step. Keeps the precomputed laws.
  /// Equivalent to SetStepOffsets with every column c~ (and u_p). Does not allocate.
  /// @throws std::invalid_argument on a size mismatch or a non-finite entry.
  void SetOffset(const Eigen::VectorXd& c_tilde, const Eigen::VectorXd& u_p);

  /// New offsets per horizon step, from the next Compute on (until the next SetStepOffsets,
  /// SetOffset or SetModel): column j of `c_tilde` (n x N) is the offset of the prediction step
  /// x_{j+1} = A x_j + B u_j + c~_j (model units of x per step, as AffineModel::c), and column j
  /// of `u_p` (m x N, deviation coordinates, or empty for zero) centres the input cost of step j,
  /// (u_j - u_p,j)' R_j (u_j - u_p,j), j = 0..N-1. Keeps the precomputed laws. With every column
  /// equal it is SetOffset (same commands, bit for bit); otherwise the step takes the condensed
  /// offsets instead of the UnconstrainedOptimumMap (file comment). `model().c` becomes column 0.
  /// Does not allocate.
  /// @throws std::invalid_argument naming `c_tilde` or `u_p` on a wrong size or a non-finite
  ///   entry (the controller is then unchanged).
  void SetStepOffsets(const Eigen::MatrixXd& c_tilde, const Eigen::MatrixXd& u_p);

  /// The per-step offsets c~_0..c~_{N-1} (n x N) and compensating inputs (m x N) the next step
  /// uses (SetOffset fills every column).
  const Eigen::MatrixXd& step_offsets() const { return data_.step_offsets; }
  const Eigen::MatrixXd& step_compensation() const { return data_.step_compensation; }

  /// Tightened constraints (5.9) of Robust EPC: from the next step on, every state bound of step
  /// k (k = 1..N) moves inwards by `delta_state(s, k-1)` for bounded component s, and every input
  /// bound of step k (k = 0..N-1) by `delta_input(j, k)`, in the full QP, the intermediate QP and
  /// the background solves. Only the right-hand side gamma changes, so the precomputed laws stay
  /// valid (the deltas enter the offsets of (5.13)/(5.15)). Empty matrices remove the tightening.
  /// The caller keeps each tightened interval non-empty. Does not allocate once sized.
  /// @throws std::invalid_argument on a size mismatch, a negative or non-finite entry.
  void SetTightening(const Eigen::MatrixXd& delta_state, const Eigen::MatrixXd& delta_input);

  /// The next step skips the database and applies the intermediate controller (Alg. 5.1: a state
  /// outside the nominal set X_0 is recovered by the soft-constrained QP).
  void RequestIntermediate() { intermediate_requested_ = true; }

  /// Rebuilds the law of every element for the current (A, B) (growth call; allocates). Elements
  /// whose rows are dependent for this model keep no law and never hit.
  void PrecomputeLaws();

  /// Adds an active set (sorted one-sided rows of (4.5)) with importance `time`, computing its
  /// law when (A, B) are fixed. Growth call; allocates.
  InsertResult InsertActiveSet(std::span<const int> rows, double time);

  /// Writes the database (see the file comment) atomically to `path`.
  /// @throws std::runtime_error if the file cannot be written.
  void SaveDatabase(const std::string& path) const;

  /// Replaces the database by the one in `path`.
  /// @throws std::runtime_error if the file cannot be read; std::invalid_argument naming the
  ///   problem if it is truncated, corrupted, of another version, model, horizon or constraint
  ///   layout, or holds more elements than max_table_size. The database is unchanged then.
  void LoadDatabase(const std::string& path);

  /// Blocks until the background job (if any) has finished; its result is absorbed by the next
  /// Compute. For tests and shutdown, not for the control path.
  void WaitForWorker();

  const ExperienceDatabase& database() const { return database_; }
  const KktQuery& query() const { return query_; }
  const EpcStepInfo& last_step() const { return info_; }
  /// The full input sequence (deviation coordinates, size mN) of the last hit.
  const Eigen::VectorXd& last_solution() const { return query_.solution(); }
  /// The full QP (4.3) as last formed in full: every step on the condensed offsets, and a step
  /// on the UnconstrainedOptimumMap only when it missed and submitted the QP to the worker.
  const CondensedQp& qp() const { return qp_; }
  const AffineModel& model() const { return model_; }
  const EpcSetup& setup() const { return setup_; }
  const EpcSettings& settings() const { return settings_; }
  /// Wall time of each solved background QP (4.3), microseconds (the first 65536; the QP time
  /// of Sect. 4.2 beside the query time).
  const std::vector<double>& qp_solve_times_us() const { return qp_solve_times_us_; }
  /// Database searches so far (steps that queried) and the elements they evaluated: their ratio
  /// is the mean number of candidates per query (Alg. 4.1's cost; Sect. 6.2's Table 6.2 for the
  /// explicit database).
  long queries() const { return queries_; }
  long candidates_evaluated() const { return candidates_total_; }
  const SuccessorOrder& successor_order() const { return successors_; }
  /// True while the stored laws belong to the current (A, B).
  bool laws_current() const { return !structure_dirty_ && laws_version_ == query_.model_version(); }

 private:
  struct WorkerJob;

  void DoCompute(const ControllerInput& input, ControllerOutput* out) override;
  bool DoSetAffineModel(const AffineModel& model) override {
    SetModel(model);
    return true;
  }
  void Absorb(double time);
  void Submit(double time);
  // On a miss: the shifted candidate (file comment); true if it hit and produced `out`.
  bool TryShiftedCandidate(double time, ControllerOutput* out);
  // Alg. 4.1's walk in the settings' search order; the hit's position in database_.order(), or
  // -1 on a miss (info_.query says what was tested).
  int SearchDatabase(ControllerOutput* out);
  // The hit's output from the query's solution.
  void ApplySolution(ControllerOutput* out, int slot) const;
  // Records `rows` as the last active set known optimal, at `time`.
  void SetShiftSource(std::span<const int> rows, double time);
  void Intermediate(const ControllerInput& input, ControllerOutput* out);
  void ApplyStructureChange();
  // The shared data of the KKT tests for data_: by the map when it applies (building it when
  // due), else by the condensed offsets.
  void SetQueryOffsets();
  // Moves the bounds of `qp` (horizon `steps`) inwards by the tightening.
  void Tighten(CondensedQp* qp, int steps) const;
  // The same on bounds stacked step-major as CondensedQp's (|S| per step, m per step).
  void TightenBounds(int steps, Eigen::Ref<Eigen::VectorXd> state_lower,
                     Eigen::Ref<Eigen::VectorXd> state_upper,
                     Eigen::Ref<Eigen::VectorXd> input_lower,
                     Eigen::Ref<Eigen::VectorXd> input_upper) const;
  // qp_'s offsets for data_ (UpdateOffsets, then the tightening).
  void FormFullOffsets();

  EpcSetup setup_;
  EpcSettings settings_;
  ConstraintLayout layout_;
  AffineModel model_;
  bool structure_dirty_ = false;
  long laws_version_ = -1;
  bool intermediate_requested_ = false;
  Eigen::MatrixXd tighten_state_;  // |S| x N, or empty
  Eigen::MatrixXd tighten_input_;  // m x N, or empty

  CondensedQpBuilder builder_;
  MpcStepData data_;
  CondensedQp qp_;
  bool qp_offsets_stale_ = false;  // qp_'s offsets are not those of data_ (map step)
  UnconstrainedOptimumMap optimum_map_;
  long map_version_ = -1;                  // model version the map was built for
  int steps_on_structure_ = 0;             // steps since the last structure change
  Eigen::VectorXd map_lower_, map_upper_;  // the map's bounds, without tightening
  Eigen::VectorXd kkt_lower_, kkt_upper_;  // with tightening
  // query_ holds kkt_lower_/kkt_upper_ for the current structure and tightening.
  bool query_has_map_bounds_ = false;
  ExperienceDatabase database_;
  KktQuery query_;
  SuccessorOrder successors_;
  long queries_ = 0, candidates_total_ = 0;

  // Intermediate controller (3.12)-(3.13).
  CondensedQpBuilder short_builder_;
  MpcStepData short_data_;
  CondensedQp short_qp_;
  SoftQpSolver soft_;
  std::vector<ActiveConstraint> short_warm_;
  long short_version_ = -1;

  // Shifted candidates: the last set known optimal, the time it was optimal at, and workspace
  // (reserved once: a miss does not allocate for them until a hit is stored).
  std::vector<int> shift_source_, shift_rows_;
  double shift_source_time_ = 0.0;
  bool has_shift_source_ = false;
  ExperienceElement shift_candidate_;

  EpcStepInfo info_;
  std::vector<double> qp_solve_times_us_;  // reserved once: Absorb does not allocate
  std::unique_ptr<WorkerJob> job_;
  std::unique_ptr<BackgroundWorker> worker_;  // last: stopped before the job it may be running
};

}  // namespace epc
