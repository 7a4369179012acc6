// NPE (Alg. 3.1/3.2). The query runs on the control thread with its own SqpSolver (used only for
// the const KKT evaluation), the job on the worker with another one, so the two never share
// mutable state; the job's input and output live in job_, owned by the job between TrySubmit and
// TryCollect (background_worker.hpp).
#include "epc/controllers/npe/npe.hpp"

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "../../io/table_file.hpp"
#include "epc/core/check.hpp"
#include "epc/core/linearize.hpp"

namespace epc {
namespace {

using Clock = std::chrono::steady_clock;
double MicrosecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

void Record(std::vector<double>* samples, double value) {
  if (samples->size() < samples->capacity()) samples->push_back(value);
}

const table_file::Format kTableFormat{"NPE table file", "an NPE table", "epc-npe-table", 1};

// Problem of the intermediate controller: the first N~ steps of the NLP's weights and bounds.
MpcProblem Truncate(const MpcProblem& p, int steps) {
  MpcProblem q = p;
  q.horizon = steps;
  q.Q.resize(steps);
  q.R.resize(steps);
  q.Q.back() = p.Q.back();  // keep the terminal weight at the end of the shorter horizon
  q.state_lower = p.state_lower.leftCols(steps);
  q.state_upper = p.state_upper.leftCols(steps);
  q.input_lower = p.input_lower.leftCols(steps);
  q.input_upper = p.input_upper.leftCols(steps);
  return q;
}

// The hover input clamped to the first step's input box (zero if the sizes are inconsistent; the
// constructor then throws naming the field).
Eigen::VectorXd SafeCommand(const MpcProblem& p, const Eigen::VectorXd& u_hover, int m) {
  if (u_hover.size() != m || p.input_lower.rows() != m || p.input_upper.rows() != m ||
      p.input_lower.cols() < 1 || p.input_upper.cols() < 1) {
    return Eigen::VectorXd::Zero(m);
  }
  return u_hover.cwiseMax(p.input_lower.col(0)).cwiseMin(p.input_upper.col(0));
}

// `v` if it has `size` finite entries, else zeros (the constructor then throws naming the field).
Eigen::VectorXd ProbeOr(const Eigen::VectorXd& v, int size) {
  if (v.size() == size && v.allFinite()) return v;
  return Eigen::VectorXd::Zero(size);
}

}  // namespace

void NpeSettings::Validate() const {
  EPC_CHECK(epsilon > 0.0, "NpeSettings.epsilon must be > 0, got " << epsilon);
  EPC_CHECK(delta > 0.0, "NpeSettings.delta must be > 0, got " << delta);
  EPC_CHECK(dual_tolerance >= 0.0,
            "NpeSettings.dual_tolerance must be >= 0, got " << dual_tolerance);
  EPC_CHECK(primal_tolerance >= 0.0,
            "NpeSettings.primal_tolerance must be >= 0, got " << primal_tolerance);
  EPC_CHECK(table_capacity >= 1, "NpeSettings.table_capacity must be >= 1, got " << table_capacity);
  EPC_CHECK(intermediate_horizon >= 1,
            "NpeSettings.intermediate_horizon must be >= 1, got " << intermediate_horizon);
  EPC_CHECK(reserve_steps >= 0, "NpeSettings.reserve_steps must be >= 0, got " << reserve_steps);
  intermediate.Validate();
  nlp.Validate();
  worker.Validate();
}

template <DynamicsModel Model>
Npe<Model>::Npe(Model model, MpcProblem problem, Eigen::VectorXd input_reference,
                Eigen::VectorXd x_hover, Eigen::VectorXd u_hover, NpeSettings settings)
    : Controller("npe", Model::kStateSize, Model::kInputSize, problem.horizon,
                 SafeCommand(problem, u_hover, Model::kInputSize), settings.reserve_steps),
      model_(std::move(model)),
      problem_(std::move(problem)),
      settings_(std::move(settings)),
      layout_{problem_.num_state_rows(), problem_.num_variables()},
      query_solver_(model_, problem_, settings_.nlp),
      builder_(problem_),
      nonlinear_test_(model_, problem_, settings_.nlp.integrator_substeps,
                      ProbeOr(x_hover, Model::kStateSize), ProbeOr(u_hover, Model::kInputSize)),
      table_(std::max(1, settings_.table_capacity)),
      worker_(settings_.worker) {
  settings_.Validate();
  const int n = Model::kStateSize, m = Model::kInputSize, N = problem_.horizon;
  EPC_CHECK(settings_.intermediate_horizon <= N, "NpeSettings.intermediate_horizon ("
                                                     << settings_.intermediate_horizon
                                                     << ") must not exceed the horizon " << N);
  CheckSize(input_reference, m, 1, "Npe input_reference");
  CheckSize(x_hover, n, 1, "Npe x_hover");
  CheckSize(u_hover, m, 1, "Npe u_hover");
  EPC_CHECK(input_reference.allFinite() && x_hover.allFinite() && u_hover.allFinite(),
            "Npe: input_reference, x_hover and u_hover must be finite");
  input_reference_ = input_reference.replicate(1, N);
  LinearMpcSetup setup;
  setup.problem = Truncate(problem_, settings_.intermediate_horizon);
  setup.model = LinearizeDiscrete<Model>(model_, x_hover, u_hover, problem_.dt,
                                         settings_.nlp.integrator_substeps);
  setup.x_nominal = x_hover;
  setup.u_nominal = u_hover;
  intermediate_ = std::make_unique<LinearMpc>(std::move(setup), settings_.intermediate);
  job_solver_ = std::make_unique<SqpSolver<Model>>(model_, problem_, settings_.nlp);
  const auto reserve = static_cast<std::size_t>(settings_.reserve_steps);
  timing_.query.reserve(reserve);
  timing_.intermediate.reserve(reserve);
  timing_.nlp.reserve(reserve);
  timing_.local_qp.reserve(reserve);
  timing_.add_element.reserve(reserve);
  r_stacked_.resize(n * N);
  xbar0_.resize(n);
  u_.resize(problem_.num_variables());
  lambda_a_.resize(problem_.num_variables());  // an active set has at most mN rows
  lam_state_.resize(problem_.num_state_rows());
  lam_input_.resize(problem_.num_variables());
  ubar_.resize(problem_.num_variables());
  r_nonzero_.resize(static_cast<std::size_t>(n * N));
  slack_.resize(problem_.num_state_rows());
  short_input_.reference.resize(n, settings_.intermediate_horizon);
  job_.x0.resize(n);
  job_.reference.resize(n, N);
}

template <DynamicsModel Model>
Npe<Model>::~Npe() {
  worker_.Wait();
}

template <DynamicsModel Model>
bool Npe<Model>::MakeElement(const Eigen::VectorXd& x_nominal, const Eigen::VectorXd& u_nominal,
                             const std::vector<int>& rows, NpeElement* out) const {
  TrajectoryLinearization lin;
  query_solver_.Linearize(x_nominal, u_nominal, &lin);
  if (!lin.x.allFinite()) return false;
  TrajectoryQp tqp;
  builder_.Condense(lin, &tqp);
  builder_.UpdateOffsets(lin, x_nominal,
                         Eigen::MatrixXd::Zero(problem_.state_size, problem_.horizon),
                         input_reference_, &tqp);
  return BuildNpeElement(tqp, layout_, x_nominal, u_nominal, rows, out);
}

template <DynamicsModel Model>
void Npe<Model>::RunJob() {
  job_.ok = false;
  auto t0 = Clock::now();
  const NlpResult& nlp = job_solver_->Solve(job_.x0, job_.reference, input_reference_);
  job_.nlp_us = MicrosecondsSince(t0);
  job_.nlp_status = nlp.status;
  if (!nlp.ok()) return;
  t0 = Clock::now();
  // Local QP (3.7) about (x0, u_NL) at the job's reference: its active set defines the element.
  TrajectoryLinearization lin;
  job_solver_->Linearize(job_.x0, nlp.u, &lin);
  TrajectoryQp tqp;
  builder_.Condense(lin, &tqp);
  builder_.UpdateOffsets(lin, job_.x0, job_.reference, input_reference_, &tqp);
  DenseQpSolver qp(tqp.qp.num_variables(), tqp.qp.num_state_rows(), settings_.nlp.qp);
  const QpResult& q =
      qp.Solve(tqp.qp.H, tqp.qp.h, tqp.qp.SB, tqp.qp.state_lower, tqp.qp.state_upper,
               tqp.qp.input_lower, tqp.qp.input_upper, nlp.active_set);
  if (q.status != QpStatus::kSolved) {
    job_.local_qp_us = MicrosecondsSince(t0);
    return;
  }
  std::vector<int> rows;
  const int ns = tqp.qp.num_state_rows();
  for (const ActiveConstraint& a : q.active_set) {
    const int pair = a.index < ns ? a.index : ns + (a.index - ns);
    rows.push_back(layout_.RowOf(pair, a.upper));
  }
  std::sort(rows.begin(), rows.end());
  // The constant term of h is needed at a zero reference (the reference enters through K2).
  builder_.UpdateOffsets(lin, job_.x0, Eigen::MatrixXd::Zero(problem_.state_size, problem_.horizon),
                         input_reference_, &tqp);
  job_.ok = BuildNpeElement(tqp, layout_, job_.x0, nlp.u, rows, &job_.element);
  job_.local_qp_us = MicrosecondsSince(t0);
}

template <DynamicsModel Model>
void Npe<Model>::Collect(double now) {
  if (!worker_.TryCollect(now)) return;
  info_.last_nlp_status = job_.nlp_status;
  Record(&timing_.nlp, job_.nlp_us);
  if (job_.nlp_status == NlpStatus::kConverged) Record(&timing_.local_qp, job_.local_qp_us);
  if (worker_.last_job_failed() || !job_.ok) {
    ++info_.jobs_failed;
    return;
  }
  const auto t0 = Clock::now();
  job_.element.created = now;
  job_.element.hits = 0;
  job_.element.id = next_id_++;
  if (table_.Insert(std::move(job_.element), now)) ++info_.evictions;
  ++info_.elements_added;
  Record(&timing_.add_element, MicrosecondsSince(t0));
}

template <DynamicsModel Model>
typename Npe<Model>::Check Npe<Model>::CheckElement(int position, const Eigen::VectorXd& x0,
                                                    const Eigen::MatrixXd& reference,
                                                    Eigen::VectorXd* u) {
  EPC_CHECK(position >= 0 && position < table_.size(),
            "Npe::CheckElement: position " << position << " outside [0, " << table_.size() << ")");
  CheckSize(x0, problem_.state_size, 1, "Npe::CheckElement x0");
  CheckSize(reference, problem_.state_size, problem_.horizon, "Npe::CheckElement reference");
  r_stacked_ = Eigen::Map<const Eigen::VectorXd>(reference.data(), reference.size());
  const NpeElement& e = table_.at(position);
  Check c;
  xbar0_ = x0 - e.x_nominal;
  u->resize(problem_.num_variables());
  const auto lambda_a = lambda_a_.head(e.size());
  e.EvaluateDeviation(xbar0_, r_stacked_, *u, lambda_a);
  c.dual_ok = e.LocalDualOk(lambda_a, settings_.dual_tolerance);
  if (!c.dual_ok) return c;
  c.primal_ok = e.LocalPrimalOk(x0, *u, settings_.primal_tolerance);
  if (!c.primal_ok) return c;
  e.SignedMultipliers(lambda_a, &lam_state_, &lam_input_);
  query_solver_.Linearize(x0, *u, &lin_);
  c.nonlinear = query_solver_.KktAt(lin_, reference, input_reference_, lam_state_, lam_input_);
  c.accepted = c.nonlinear.stationarity <= settings_.epsilon &&
               c.nonlinear.complementarity <= settings_.delta;
  return c;
}

template <DynamicsModel Model>
bool Npe<Model>::Accepts(int position, const Eigen::VectorXd& x0,
                         const Eigen::MatrixXd& reference) {
  const NpeElement& e = table_.at(position);
  xbar0_ = x0 - e.x_nominal;
  const auto lambda_a = lambda_a_.head(e.size());
  e.EvaluateMultipliersSparse(xbar0_, r_stacked_, r_nonzero_.data(), r_count_, lambda_a);
  if (!e.LocalDualOk(lambda_a, settings_.dual_tolerance)) return false;  // (3.4)
  e.EvaluateInputsSparse(xbar0_, r_stacked_, r_nonzero_.data(), r_count_, u_);
  if (!e.LocalPrimalOkAt(xbar0_, u_, settings_.primal_tolerance, ubar_, slack_)) return false;
  ++info_.nonlinear_tests;
  e.SignedMultipliers(lambda_a, &lam_state_, &lam_input_);
  using Outcome = typename NpeNonlinearTest<Model>::Outcome;
  const Outcome outcome = nonlinear_test_.Accepts(x0, reference, input_reference_, u_, lam_state_,
                                                  lam_input_, settings_.epsilon, settings_.delta);
  if (outcome != Outcome::kTapeFull) return outcome == Outcome::kAccepted;
  query_solver_.Linearize(x0, u_, &lin_);
  const NlpKktResiduals kkt =
      query_solver_.KktAt(lin_, reference, input_reference_, lam_state_, lam_input_);
  return kkt.stationarity <= settings_.epsilon && kkt.complementarity <= settings_.delta;
}

template <DynamicsModel Model>
void Npe<Model>::DoCompute(const ControllerInput& input, ControllerOutput* out) {
  const int m = Model::kInputSize;
  Collect(input.time);
  // Alg. 3.1 lines 7-15.
  auto t0 = Clock::now();
  r_stacked_ = Eigen::Map<const Eigen::VectorXd>(input.reference.data(), input.reference.size());
  r_count_ = 0;
  for (int j = 0; j < r_stacked_.size(); ++j) {
    if (r_stacked_(j) != 0.0) r_nonzero_[static_cast<std::size_t>(r_count_++)] = j;
  }
  for (int pos = 0; pos < table_.size(); ++pos) {
    if (!Accepts(pos, input.x, input.reference)) continue;
    const long id = table_.at(pos).id;
    table_.Touch(pos, input.time);
    out->u_unclamped = u_.head(m);
    out->u = out->u_unclamped.cwiseMax(problem_.input_lower.col(0))
                 .cwiseMin(problem_.input_upper.col(0));
    out->status = ControllerStatus::kOk;
    out->controller_index = static_cast<int>(id);
    ++info_.hits;
    Record(&timing_.query, MicrosecondsSince(t0));
    return;
  }
  Record(&timing_.query, MicrosecondsSince(t0));
  ++info_.misses;
  // Alg. 3.1 lines 16-21: start Alg. 3.2 unless it is running, apply the intermediate control.
  if (worker_.idle()) {
    job_.x0 = input.x;
    job_.reference = input.reference;
    if (worker_.TrySubmit([this] { RunJob(); }, input.time)) ++info_.jobs_submitted;
  }
  t0 = Clock::now();
  short_input_.x = input.x;
  short_input_.reference = input.reference.leftCols(settings_.intermediate_horizon);
  short_input_.time = input.time;
  const ControllerOutput& im = intermediate_->Compute(short_input_);
  out->u = im.u;
  out->u_unclamped = im.u_unclamped;
  out->status = ControllerStatus::kIntermediate;
  out->controller_index = -1;
  out->qp_iterations = im.qp_iterations;
  Record(&timing_.intermediate, MicrosecondsSince(t0));
}

template <DynamicsModel Model>
void Npe<Model>::SaveTable(const std::string& path) const {
  using table_file::Json;
  Json payload;
  table_file::PutHeader({Model::kName, Model::kStateSize, Model::kInputSize, problem_.horizon,
                         layout_.num_state_rows, layout_.num_variables, problem_.bounded_states},
                        &payload);
  payload["dt"] = problem_.dt;
  Json elements = Json::array();
  for (int pos = 0; pos < table_.size(); ++pos) {
    const NpeElement& e = table_.at(pos);
    elements.push_back({{"x_nominal", std::vector<double>(e.x_nominal.data(),
                                                          e.x_nominal.data() + e.x_nominal.size())},
                        {"u_nominal", std::vector<double>(e.u_nominal.data(),
                                                          e.u_nominal.data() + e.u_nominal.size())},
                        {"rows", e.rows},
                        {"importance", e.importance},
                        {"created", e.created},
                        {"hits", e.hits}});
  }
  payload["elements"] = std::move(elements);
  table_file::Write(path, kTableFormat, std::move(payload));
}

template <DynamicsModel Model>
void Npe<Model>::LoadTable(const std::string& path) {
  using table_file::Json;
  const table_file::Reader file(path, kTableFormat);
  file.CheckHeader({Model::kName, Model::kStateSize, Model::kInputSize, problem_.horizon,
                    layout_.num_state_rows, layout_.num_variables, problem_.bounded_states});
  const double dt = file.Finite(file.payload(), "dt", "payload");
  if (std::abs(dt - problem_.dt) > 1e-12) {
    file.Refuse("step mismatch: expected dt = " + std::to_string(problem_.dt) +
                " s, file has dt = " + std::to_string(dt) + " s");
  }
  const Json& elements = file.Elements(table_.capacity(), "NpeSettings.table_capacity");
  std::vector<NpeElement> loaded;
  // (x*, u_NL, active set) -> index of its element: the same triple twice is a corrupt table.
  std::map<std::tuple<std::vector<double>, std::vector<double>, std::vector<int>>, std::size_t>
      first_of;
  for (std::size_t i = 0; i < elements.size(); ++i) {
    const Json& e = elements[i];
    const std::string field = "payload.elements[" + std::to_string(i) + "]";
    const std::vector<double> x = file.FiniteList(e, "x_nominal", field);
    const std::vector<double> u = file.FiniteList(e, "u_nominal", field);
    if (static_cast<int>(x.size()) != problem_.state_size) {
      file.Refuse(field + ".x_nominal: expected " + std::to_string(problem_.state_size) +
                  " numbers, got " + std::to_string(x.size()));
    }
    if (static_cast<int>(u.size()) != problem_.num_variables()) {
      file.Refuse(field + ".u_nominal: expected " + std::to_string(problem_.num_variables()) +
                  " numbers, got " + std::to_string(u.size()));
    }
    const std::vector<int> rows = file.IntegerList(e, "rows", field, 0, INT_MAX);
    const std::string why = layout_.Check(rows);
    if (!why.empty()) file.Refuse(field + ".rows: " + why);
    const double importance = file.Finite(e, "importance", field);
    const double created = file.Finite(e, "created", field);
    const long hits = static_cast<long>(file.Integer(e, "hits", field, 0, LONG_MAX));
    const auto [earlier, unique] = first_of.emplace(std::tuple(x, u, rows), i);
    if (!unique) {
      file.Refuse(field + " duplicates element " + std::to_string(earlier->second) +
                  " (the same x_nominal, u_nominal and active set)");
    }
    NpeElement el;
    if (!MakeElement(Eigen::Map<const Eigen::VectorXd>(x.data(), problem_.state_size),
                     Eigen::Map<const Eigen::VectorXd>(u.data(), problem_.num_variables()), rows,
                     &el)) {
      file.Refuse(field + ": its law cannot be rebuilt (dependent active constraints)");
    }
    el.importance = importance;
    el.created = created;
    el.hits = hits;
    loaded.push_back(std::move(el));
  }
  worker_.Wait();
  worker_.TryCollect(std::numeric_limits<double>::infinity());  // discard a job of the old table
  table_.Clear();
  // Insert least important first so that the file's order is restored.
  for (auto it = loaded.rbegin(); it != loaded.rend(); ++it) {
    const double importance = it->importance;
    it->id = next_id_++;
    table_.Insert(std::move(*it), importance);
  }
}

template class Npe<Quadrotor>;

}  // namespace epc
