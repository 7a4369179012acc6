#include "epc/controllers/epc/epc.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "epc/controllers/epc/shifted_active_set.hpp"
#include "epc/core/check.hpp"
#include "epc/core/failsafe_eigen.hpp"
#include "epc/mpc/step_offsets.hpp"
#include "epc/qp/dense_qp_solver.hpp"

namespace epc {

// The background job's slot: a snapshot of the full QP (input) and the learned element (output).
// Owned by the control thread except between TrySubmit and the TryCollect that returns true.
struct Epc::WorkerJob {
  ConstraintLayout layout;
  double dependency_tolerance = 1e-6;
  // Input.
  long version = -1;  // model version of H and SB
  double time = 0.0;  // the control step whose QP this is
  Eigen::MatrixXd H, SB;
  Eigen::VectorXd h, state_lower, state_upper, input_lower, input_upper;
  // Workspace.
  long solver_version = -1;
  DenseQpSolver solver;
  // Computed at its final size (a default LLT leaves its status unset, and copying it is UB;
  // recomputing it at another size would reallocate in place, core/failsafe_eigen.hpp).
  Eigen::LLT<Eigen::MatrixXd> llt;

  explicit WorkerJob(int num_variables)
      : llt(Eigen::MatrixXd::Identity(num_variables, num_variables)) {}
  // Output.
  QpStatus status = QpStatus::kBadInput;
  double solve_time_us = 0.0;  // the full QP (4.3) alone
  bool law_ok = false;
  ExperienceElement element;  // rows, pair, sign and the law

  void Run() {
    law_ok = false;
    if (solver_version != version) {
      // H and the rows SB are fixed per model version: checked and transformed once, and the
      // solver's pivot rule is then the same for every solve of the version.
      if (!solver.SetHessian(H) || !solver.SetConstraints(SB)) {
        status = QpStatus::kBadInput;
        return;
      }
      llt.compute(H);
      solver_version = version;
    }
    // Cold start: the stored active set then depends on this QP only, never on the history of
    // the worker (degenerate QPs have several optimal active sets), so a run continued from a
    // saved database learns exactly what the uninterrupted run learns.
    const auto t0 = std::chrono::steady_clock::now();
    const QpResult& r = solver.Solve(h, state_lower, state_upper, input_lower, input_upper);
    solve_time_us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    status = r.status;
    if (status != QpStatus::kSolved) return;
    ToOneSidedRows(r.active_set, layout, &element.rows);
    element.SetRows(element.rows, layout);
    law_ok = ComputeKktLaw(llt, SB, dependency_tolerance, &element);
  }
};

namespace {

// Columns of the UnconstrainedOptimumMap computed per step while it is being built (each about
// one offset update and one solve with H; the Crazyflie at N = 15 builds in 10 steps).
constexpr int kMapColumnsPerStep = 4;

MpcProblem ShortProblem(const MpcProblem& p, int horizon) {
  MpcProblem s = p;
  s.horizon = horizon;
  s.Q.assign(p.Q.begin(), p.Q.begin() + horizon);
  s.Q.back() = p.Q.back();  // the terminal weight closes the short horizon
  s.R.assign(p.R.begin(), p.R.begin() + horizon);
  // Failsafe: `s` is destroyed while an allocation failure unwinds (core/failsafe_eigen.hpp).
  FailsafeAssign(&s.state_lower, p.state_lower.leftCols(horizon));
  FailsafeAssign(&s.state_upper, p.state_upper.leftCols(horizon));
  FailsafeAssign(&s.input_lower, p.input_lower.leftCols(horizon));
  FailsafeAssign(&s.input_upper, p.input_upper.leftCols(horizon));
  return s;
}

const EpcSetup& CheckedSetup(const EpcSetup& s) {
  s.problem.Validate();
  const int n = s.problem.state_size;
  const int m = s.problem.input_size;
  EPC_CHECK(!s.model_name.empty(), "EpcSetup.model_name must not be empty");
  CheckSize(s.model.A, n, n, "EpcSetup.model.A");
  CheckSize(s.model.B, n, m, "EpcSetup.model.B");
  CheckSize(s.model.c, n, 1, "EpcSetup.model.c");
  EPC_CHECK(s.model.A.allFinite() && s.model.B.allFinite() && s.model.c.allFinite(),
            "EpcSetup.model must be finite");
  CheckSize(s.x_nominal, n, 1, "EpcSetup.x_nominal");
  CheckSize(s.u_nominal, m, 1, "EpcSetup.u_nominal");
  return s;
}

int ShortHorizon(const EpcSettings& settings, const MpcProblem& problem) {
  EPC_CHECK(settings.intermediate_horizon <= problem.horizon,
            "EpcSettings.intermediate_horizon must be <= the horizon "
                << problem.horizon << ", got " << settings.intermediate_horizon);
  return settings.intermediate_horizon;
}

Eigen::VectorXd ClampedNominal(const EpcSetup& s) {
  CheckedSetup(s);
  return s.u_nominal.cwiseMax(s.problem.input_lower.col(0)).cwiseMin(s.problem.input_upper.col(0));
}

// The step offsets are always held (sized once here): SetOffset fills every column with its one
// offset, SetStepOffsets one column per step, and neither allocates.
MpcStepData StepData(const EpcSetup& s, int horizon) {
  MpcStepData d;
  d.x0 = s.x_nominal;
  d.x_nominal = s.x_nominal;
  d.u_nominal = s.u_nominal;
  d.reference = s.x_nominal.replicate(1, horizon);
  d.u_compensation = Eigen::VectorXd::Zero(s.problem.input_size);
  d.step_offsets = s.model.c.replicate(1, horizon);
  d.step_compensation = Eigen::MatrixXd::Zero(s.problem.input_size, horizon);
  return d;
}

void SetColumns(const Eigen::VectorXd& v, Eigen::MatrixXd* M) {
  for (Eigen::Index k = 0; k < M->cols(); ++k) M->col(k) = v;
}

}  // namespace

void EpcSettings::Validate() const {
  EPC_CHECK(max_table_size >= 1, "EpcSettings.max_table_size must be >= 1, got " << max_table_size);
  kkt.Validate();
  EPC_CHECK(intermediate_horizon >= 1,
            "EpcSettings.intermediate_horizon must be >= 1, got " << intermediate_horizon);
  EPC_CHECK(
      std::isfinite(slack_quadratic_weight) && slack_quadratic_weight > 0.0,
      "EpcSettings.slack_quadratic_weight must be finite and > 0, got " << slack_quadratic_weight);
  EPC_CHECK(std::isfinite(slack_linear_weight) && slack_linear_weight >= 0.0,
            "EpcSettings.slack_linear_weight must be finite and >= 0, got " << slack_linear_weight);
  worker.Validate();
  qp.Validate();
}

Epc::Epc(EpcSetup setup, EpcSettings settings)
    : Controller("epc", setup.problem.state_size, setup.problem.input_size, setup.problem.horizon,
                 ClampedNominal(setup)),
      setup_(std::move(setup)),
      settings_((settings.Validate(), settings)),
      layout_{setup_.problem.num_state_rows(), setup_.problem.num_variables()},
      model_(setup_.model),
      builder_(setup_.problem),
      data_(StepData(setup_, setup_.problem.horizon)),
      optimum_map_(setup_.problem),
      database_(layout_, settings_.max_table_size),
      query_(layout_, settings_.kkt),
      successors_(settings_.max_table_size),
      short_builder_(ShortProblem(setup_.problem, ShortHorizon(settings_, setup_.problem))),
      short_data_(StepData(setup_, settings_.intermediate_horizon)),
      job_(std::make_unique<WorkerJob>(layout_.num_variables)) {
  data_.model = &model_;
  short_data_.model = &model_;
  builder_.Build(data_, &qp_);
  EPC_CHECK(query_.SetStructure(qp_), "Epc: the condensed Hessian is not positive definite");
  query_.SetOffsets(qp_);
  laws_version_ = query_.model_version();
  UnconstrainedOptimumMap::Bounds(setup_.problem, setup_.x_nominal, setup_.u_nominal, &map_lower_,
                                  &map_upper_);
  kkt_lower_ = map_lower_;
  kkt_upper_ = map_upper_;

  short_builder_.Build(short_data_, &short_qp_);
  SoftConstraintSettings soft;
  soft.rows.resize(static_cast<std::size_t>(short_qp_.num_state_rows()));
  for (int i = 0; i < short_qp_.num_state_rows(); ++i) soft.rows[i] = i;
  soft.quadratic_weight = settings_.slack_quadratic_weight;
  soft.linear_weight = settings_.slack_linear_weight;
  soft_.Setup(short_qp_.num_variables(), short_qp_.num_state_rows(), soft, settings_.qp);
  EPC_CHECK(soft_.SetHessian(short_qp_.H),
            "Epc: the intermediate condensed Hessian is not positive definite");
  EPC_CHECK(soft_.SetConstraints(short_qp_.SB),
            "Epc: the intermediate condensed state rows are not finite");
  short_version_ = query_.model_version();
  short_warm_.reserve(static_cast<std::size_t>(2 * short_qp_.num_one_sided_rows()));

  WorkerJob& j = *job_;
  j.layout = layout_;
  j.dependency_tolerance = settings_.kkt.dependency_tolerance;
  j.solver.Setup(layout_.num_variables, layout_.num_state_rows, settings_.qp);
  j.H = qp_.H;
  j.SB = qp_.SB;
  j.h = qp_.h;
  j.state_lower = qp_.state_lower;
  j.state_upper = qp_.state_upper;
  j.input_lower = qp_.input_lower;
  j.input_upper = qp_.input_upper;
  qp_solve_times_us_.reserve(65536);
  const auto nv = static_cast<std::size_t>(layout_.num_variables);
  shift_source_.reserve(nv);
  shift_rows_.reserve(2 * nv);
  shift_candidate_.rows.reserve(2 * nv);
  shift_candidate_.pair.reserve(2 * nv);
  shift_candidate_.sign.resize(static_cast<Eigen::Index>(nv));
  worker_ = std::make_unique<BackgroundWorker>(settings_.worker);
}

Epc::~Epc() = default;

void Epc::SetModel(const AffineModel& model) {
  const int n = state_size();
  const int m = input_size();
  CheckSize(model.A, n, n, "Epc::SetModel: model.A");
  CheckSize(model.B, n, m, "Epc::SetModel: model.B");
  CheckSize(model.c, n, 1, "Epc::SetModel: model.c");
  EPC_CHECK(model.A.allFinite() && model.B.allFinite() && model.c.allFinite(),
            "Epc::SetModel: model must be finite");
  if (model.A != model_.A || model.B != model_.B) {
    model_.A = model.A;
    model_.B = model.B;
    structure_dirty_ = true;
  }
  model_.c = model.c;
  SetColumns(model_.c, &data_.step_offsets);
}

void Epc::SetOffset(const Eigen::VectorXd& c_tilde, const Eigen::VectorXd& u_p) {
  const int m = input_size();
  CheckSize(c_tilde, state_size(), 1, "Epc::SetOffset: c_tilde");
  EPC_CHECK(u_p.size() == 0 || u_p.size() == m,
            "Epc::SetOffset: u_p must be empty or have " << m << " entries, got " << u_p.size());
  EPC_CHECK(c_tilde.allFinite() && u_p.allFinite(), "Epc::SetOffset: offsets must be finite");
  model_.c = c_tilde;
  if (u_p.size() == m) {
    data_.u_compensation = u_p;
  } else {
    data_.u_compensation.setZero();
  }
  short_data_.u_compensation = data_.u_compensation;
  SetColumns(model_.c, &data_.step_offsets);
  SetColumns(data_.u_compensation, &data_.step_compensation);
}

void Epc::SetStepOffsets(const Eigen::MatrixXd& c_tilde, const Eigen::MatrixXd& u_p) {
  AssignStepOffsets("Epc::SetStepOffsets", c_tilde, u_p, state_size(), input_size(), horizon(),
                    &data_, &model_.c);
  short_data_.u_compensation = data_.u_compensation;
}

void Epc::SetTightening(const Eigen::MatrixXd& delta_state, const Eigen::MatrixXd& delta_input) {
  const MpcProblem& p = setup_.problem;
  const auto check = [&](const Eigen::MatrixXd& d, int rows, const char* what) {
    EPC_CHECK(d.size() == 0 || (d.rows() == rows && d.cols() == p.horizon),
              "Epc::SetTightening: " << what << " must be empty or " << rows << " x " << p.horizon
                                     << ", got " << d.rows() << " x " << d.cols());
    // One pass (the real-time path calls this every step): finite and >= 0, NaN included.
    const double* v = d.data();
    bool valid = true;
    for (Eigen::Index i = 0; i < d.size(); ++i) {
      valid &= v[i] >= 0.0 && v[i] <= std::numeric_limits<double>::max();
    }
    EPC_CHECK(valid, "Epc::SetTightening: " << what << " must be finite and >= 0");
  };
  check(delta_state, p.num_bounded_states(), "delta_state");
  check(delta_input, p.input_size, "delta_input");
  tighten_state_ = delta_state;
  tighten_input_ = delta_input;
  query_has_map_bounds_ = false;
}

void Epc::Tighten(CondensedQp* qp, int steps) const {
  TightenBounds(steps, qp->state_lower, qp->state_upper, qp->input_lower, qp->input_upper);
}

void Epc::TightenBounds(int steps, Eigen::Ref<Eigen::VectorXd> state_lower,
                        Eigen::Ref<Eigen::VectorXd> state_upper,
                        Eigen::Ref<Eigen::VectorXd> input_lower,
                        Eigen::Ref<Eigen::VectorXd> input_upper) const {
  const int nb = setup_.problem.num_bounded_states();
  const int m = setup_.problem.input_size;
  // Column k of a delta matrix tightens block k of the bounds: the first steps * rows entries,
  // in the same order (plain loops: per-step segments cost more than the sums at these sizes).
  const auto tighten = [steps](const Eigen::MatrixXd& delta, int rows, double* lower,
                               double* upper) {
    if (delta.size() == 0) return;
    const double* d = delta.data();
    for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(steps) * rows; ++i) {
      lower[i] += d[i];
      upper[i] -= d[i];
    }
  };
  tighten(tighten_state_, nb, state_lower.data(), state_upper.data());
  tighten(tighten_input_, m, input_lower.data(), input_upper.data());
}

void Epc::FormFullOffsets() {
  builder_.UpdateOffsets(data_, &qp_);
  Tighten(&qp_, setup_.problem.horizon);
  qp_offsets_stale_ = false;
}

void Epc::ApplyStructureChange() {
  builder_.Build(data_, &qp_);
  query_.SetStructure(qp_);
  structure_dirty_ = false;
  qp_offsets_stale_ = false;
  steps_on_structure_ = 0;
  query_has_map_bounds_ = false;  // the tolerances of the bounds depend on SB
  optimum_map_.Invalidate();
}

void Epc::SetQueryOffsets() {
  const long version = query_.model_version();
  bool use_map = settings_.optimum_map && query_.structure_ok() && steps_on_structure_ >= 1;
  if (use_map && !optimum_map_.built()) {
    // Built once the structure has survived a step and a set-point window appears, a few
    // columns per step, so that no step pays the whole build.
    use_map = false;
    if (map_version_ != version && UnconstrainedOptimumMap::IsSetPoint(data_)) {
      optimum_map_.Start(data_);
      map_version_ = version;
    }
    if (map_version_ == version &&
        optimum_map_.Continue(&builder_, qp_, query_.factorization(), kMapColumnsPerStep)) {
      info_.map_built = true;
      use_map = true;
    }
  }
  use_map = use_map && optimum_map_.Applies(data_);
  ++steps_on_structure_;
  if (!use_map) {
    FormFullOffsets();
    query_.SetOffsets(qp_);
    query_has_map_bounds_ = false;
    return;
  }
  if (!query_has_map_bounds_) {
    // The problem's bounds in the map's coordinates, tightened like the full QP's.
    const int ns = setup_.problem.num_state_rows();
    const int nv = setup_.problem.num_variables();
    kkt_lower_ = map_lower_;
    kkt_upper_ = map_upper_;
    TightenBounds(setup_.problem.horizon, kkt_lower_.head(ns), kkt_upper_.head(ns),
                  kkt_lower_.tail(nv), kkt_upper_.tail(nv));
    query_.SetConstraintBounds(kkt_lower_, kkt_upper_);
    query_has_map_bounds_ = true;
  }
  query_.SetConstraintValues(optimum_map_.Evaluate(data_));
  qp_offsets_stale_ = true;
  info_.optimum_map = true;
}

void Epc::PrecomputeLaws() {
  if (structure_dirty_) {
    ApplyStructureChange();
    query_.SetOffsets(qp_);
  }
  for (int slot : database_.order()) query_.ComputeLaw(&database_.mutable_element(slot));
  laws_version_ = query_.model_version();
}

InsertResult Epc::InsertActiveSet(std::span<const int> rows, double time) {
  InsertResult r = database_.Insert(rows, time);
  if (r.slot >= 0 && !r.merged && laws_current()) {
    query_.ComputeLaw(&database_.mutable_element(r.slot));
  }
  return r;
}

void Epc::WaitForWorker() { worker_->Wait(); }

void Epc::Absorb(double time) {
  info_.absorbed = true;
  WorkerJob& j = *job_;
  if (worker_->last_job_failed() || j.status != QpStatus::kSolved) return;
  if (qp_solve_times_us_.size() < qp_solve_times_us_.capacity()) {
    qp_solve_times_us_.push_back(j.solve_time_us);
  }
  const bool same_model = j.version == query_.model_version() && !structure_dirty_;
  if (same_model && !j.law_ok) return;  // dependent rows: could never hit
  if (!has_shift_source_ || j.time > shift_source_time_) SetShiftSource(j.element.rows, j.time);
  info_.inserted = database_.Insert(j.element.rows, time);
  const InsertResult& r = info_.inserted;
  if (r.slot < 0 || r.merged) return;
  ExperienceElement& e = database_.mutable_element(r.slot);
  if (same_model && laws_current()) {
    FailsafeAssign(&e.Minv, j.element.Minv);
    e.inactive = j.element.inactive;
    FailsafeAssign(&e.R, j.element.R);
    e.law_version = j.version;
  } else if (laws_current()) {
    query_.ComputeLaw(&e);
  }
}

void Epc::Submit(double time) {
  if (!settings_.learn || !worker_->idle()) return;
  WorkerJob& j = *job_;
  if (qp_offsets_stale_) FormFullOffsets();
  const long version = query_.model_version();
  if (j.version != version) {
    j.H = qp_.H;
    j.SB = qp_.SB;
    j.version = version;
  }
  j.time = time;
  j.h = qp_.h;
  j.state_lower = qp_.state_lower;
  j.state_upper = qp_.state_upper;
  j.input_lower = qp_.input_lower;
  j.input_upper = qp_.input_upper;
  WorkerJob* job = &j;
  info_.submitted = worker_->TrySubmit([job] { job->Run(); }, time);
}

void Epc::Intermediate(const ControllerInput& input, ControllerOutput* out) {
  const int m = input_size();
  const int Ns = settings_.intermediate_horizon;
  short_data_.x0 = input.x;
  short_data_.reference = input.reference.leftCols(Ns);
  // The first N~ of the full horizon's step offsets (same sizes: no allocation).
  short_data_.step_offsets = data_.step_offsets.leftCols(Ns);
  short_data_.step_compensation = data_.step_compensation.leftCols(Ns);
  SetInputReference(short_builder_.problem(), input.reference_input, &short_data_);
  if (short_version_ != query_.model_version()) {
    short_builder_.Build(short_data_, &short_qp_);
    // H and the rows S B change only with the model; a failure shows as the solve's status.
    soft_.SetHessian(short_qp_.H);
    soft_.SetConstraints(short_qp_.SB);
    short_version_ = query_.model_version();
    short_warm_.clear();
  } else {
    short_builder_.UpdateOffsets(short_data_, &short_qp_);
  }
  Tighten(&short_qp_, Ns);
  const SoftQpResult& r = soft_.Solve(short_qp_.h, short_qp_.state_lower, short_qp_.state_upper,
                                      short_qp_.input_lower, short_qp_.input_upper, short_warm_);
  info_.intermediate_status = r.status;
  info_.intermediate_iterations = r.iterations;
  out->qp_iterations = r.iterations;
  const auto lo = setup_.problem.input_lower.col(0);
  const auto hi = setup_.problem.input_upper.col(0);
  if (r.status == QpStatus::kSolved) {
    short_warm_.assign(r.active_set.begin(), r.active_set.end());
    out->u_unclamped = setup_.u_nominal + r.z.head(m);
    out->u = out->u_unclamped.cwiseMax(lo).cwiseMin(hi);
    out->status = ControllerStatus::kIntermediate;
  } else {
    // The unconstrained full-horizon optimum, saturated: finite whenever the data are.
    short_warm_.clear();
    out->u_unclamped = setup_.u_nominal + query_.unconstrained().head(m);
    out->u = out->u_unclamped.cwiseMax(lo).cwiseMin(hi);
    out->status = ControllerStatus::kFallback;
  }
}

void Epc::DoCompute(const ControllerInput& input, ControllerOutput* out) {
  const double time = input.time;
  info_ = EpcStepInfo{};
  if (worker_->TryCollect(time)) Absorb(time);

  data_.x0 = input.x;
  data_.reference = input.reference;
  SetInputReference(setup_.problem, input.reference_input, &data_);
  if (structure_dirty_) {
    ApplyStructureChange();
    info_.structure_changed = true;
    Tighten(&qp_, setup_.problem.horizon);
    query_.SetOffsets(qp_);
    ++steps_on_structure_;
  } else {
    SetQueryOffsets();
  }

  const bool skip_query = intermediate_requested_;
  intermediate_requested_ = false;
  const int pos = skip_query ? -1 : SearchDatabase(out);
  if (pos >= 0) {
    const int slot = info_.query.hit_slot;
    database_.Touch(pos, time);
    if (settings_.search_order == SearchOrder::kSuccessors) successors_.Observe(database_, slot);
    info_.hit = true;
    SetShiftSource(database_.element(info_.query.hit_slot).rows, time);
    ApplySolution(out, info_.query.hit_slot);
    return;
  }
  if (!skip_query && TryShiftedCandidate(time, out)) {
    return;
  }
  Intermediate(input, out);
  Submit(time);
}

int Epc::SearchDatabase(ControllerOutput* out) {
  int pos = -1;
  if (settings_.search_order == SearchOrder::kSuccessors) {
    // The previous law and its successors first, then the rest by importance.
    const std::span<const int> head = successors_.Prefix(database_);
    if (!head.empty() && query_.FindFirst(&database_, head, true, &info_.query) >= 0) {
      pos = database_.PositionOf(info_.query.hit_slot);
    } else {
      const KktQueryInfo first = info_.query;
      pos = query_.FindFirst(&database_, database_.order(), true, &info_.query, head);
      info_.query.candidates += first.candidates;
      info_.query.precomputed += first.precomputed;
      info_.query.dependent += first.dependent;
    }
  } else {
    pos = query_.FindFirst(&database_, database_.order(), true, &info_.query);
  }
  ++queries_;
  candidates_total_ += info_.query.candidates;
  out->candidates = info_.query.candidates;
  return pos;
}

void Epc::ApplySolution(ControllerOutput* out, int slot) const {
  const int m = input_size();
  out->u_unclamped = setup_.u_nominal + query_.solution().head(m);
  out->u = out->u_unclamped.cwiseMax(setup_.problem.input_lower.col(0))
               .cwiseMin(setup_.problem.input_upper.col(0));
  out->status = ControllerStatus::kOk;
  out->controller_index = slot;
}

void Epc::SetShiftSource(std::span<const int> rows, double time) {
  shift_source_.assign(rows.begin(), rows.end());
  shift_source_time_ = time;
  has_shift_source_ = true;
}

bool Epc::TryShiftedCandidate(double time, ControllerOutput* out) {
  if (!settings_.shifted_candidate || !has_shift_source_) return false;
  const MpcProblem& p = setup_.problem;
  // Control steps since the source was optimal (times are multiples of dt up to rounding).
  const double age = std::round((time - shift_source_time_) / p.dt);
  if (age < 1 || age > p.horizon) return false;
  const HorizonRows horizon{p.horizon, p.num_bounded_states(), p.input_size};
  if (!ShiftActiveSet(shift_source_, layout_, horizon, static_cast<int>(age), &shift_rows_)) {
    return false;
  }
  if (database_.Find(shift_rows_) >= 0) return false;  // stored: the walk has just rejected it
  // The candidate's rows, pairs and signs in reserved storage (no allocation until it is stored).
  ExperienceElement& c = shift_candidate_;
  c.rows.assign(shift_rows_.begin(), shift_rows_.end());
  c.pair.resize(c.rows.size());
  for (std::size_t i = 0; i < c.rows.size(); ++i) {
    c.pair[i] = layout_.PairOf(c.rows[i]);
    c.sign[static_cast<Eigen::Index>(i)] = layout_.IsUpper(c.rows[i]) ? 1.0 : -1.0;
  }
  c.law_version = -1;
  c.last_violated = c.last_dual = c.last_violated_pair = -1;
  if (!query_.Evaluate(&c, false)) return false;
  // Optimal now: store it (a growth event, as Absorb's) and apply the solution just found.
  info_.inserted = database_.Insert(shift_rows_, time);
  const int slot = info_.inserted.slot;
  if (slot < 0) return false;
  if (laws_current()) query_.ComputeLaw(&database_.mutable_element(slot));
  database_.Touch(0, time);  // the new element is at the front: count its hit
  if (settings_.search_order == SearchOrder::kSuccessors) successors_.Observe(database_, slot);
  SetShiftSource(shift_rows_, time);
  info_.hit = true;
  info_.shifted = true;
  ApplySolution(out, slot);
  return true;
}

}  // namespace epc
