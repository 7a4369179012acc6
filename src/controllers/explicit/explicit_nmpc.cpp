#include "epc/controllers/explicit/explicit_nmpc.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "epc/core/check.hpp"
#include "epc/mpc/step_offsets.hpp"

namespace epc {
namespace {

double NowUs() {
  return std::chrono::duration<double, std::micro>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

Eigen::VectorXd ClampedNominal(const EpcSetup& s) {
  s.problem.Validate();
  CheckSize(s.u_nominal, s.problem.input_size, 1, "EpcSetup.u_nominal");
  return s.u_nominal.cwiseMax(s.problem.input_lower.col(0)).cwiseMin(s.problem.input_upper.col(0));
}

}  // namespace

const char* ToString(ExplicitOrdering o) {
  switch (o) {
    case ExplicitOrdering::kSimple:
      return "simple";
    case ExplicitOrdering::kMarkov:
      return "markov";
    case ExplicitOrdering::kMarkovSimplified:
      return "markov_simplified";
    case ExplicitOrdering::kUsage:
      return "usage";
  }
  return "?";
}

ExplicitOrdering ParseExplicitOrdering(const std::string& name) {
  for (ExplicitOrdering o : {ExplicitOrdering::kSimple, ExplicitOrdering::kMarkov,
                             ExplicitOrdering::kMarkovSimplified, ExplicitOrdering::kUsage}) {
    if (name == ToString(o)) return o;
  }
  EPC_CHECK(false, "unknown ordering '"
                       << name << "' (expected simple, markov, markov_simplified or usage)");
  return ExplicitOrdering::kMarkovSimplified;
}

void ExplicitNmpcSettings::Validate() const {
  EPC_CHECK(rho > 0.0 && rho <= 1.0, "ExplicitNmpcSettings.rho must be in (0, 1], got " << rho);
  EPC_CHECK(max_candidates >= 0,
            "ExplicitNmpcSettings.max_candidates must be >= 0, got " << max_candidates);
  EPC_CHECK(std::isfinite(max_query_us) && max_query_us >= 0.0,
            "ExplicitNmpcSettings.max_query_us must be finite and >= 0, got " << max_query_us);
  kkt.Validate();
}

ExplicitNmpc::ExplicitNmpc(EpcSetup setup, ExplicitDatabase database,
                           std::unique_ptr<Controller> safety, ExplicitNmpcSettings settings)
    : Controller("explicit_nmpc", setup.problem.state_size, setup.problem.input_size,
                 setup.problem.horizon, ClampedNominal(setup)),
      setup_(std::move(setup)),
      database_(std::move(database)),
      safety_(std::move(safety)),
      settings_((settings.Validate(), settings)),
      model_(setup_.model),
      builder_(setup_.problem),
      query_(ConstraintLayout{setup_.problem.num_state_rows(), setup_.problem.num_variables()},
             settings_.kkt) {
  const int n = state_size(), m = input_size(), N = horizon();
  EPC_CHECK(safety_ != nullptr, "ExplicitNmpc: the safety controller must be given");
  EPC_CHECK(safety_->state_size() == n && safety_->input_size() == m && safety_->horizon() <= N,
            "ExplicitNmpc: the safety controller '"
                << safety_->name() << "' has sizes " << safety_->state_size() << "x"
                << safety_->input_size() << " and horizon " << safety_->horizon() << ", expected "
                << n << "x" << m << " and at most " << N);
  CheckSize(setup_.model.A, n, n, "EpcSetup.model.A");
  CheckSize(setup_.model.B, n, m, "EpcSetup.model.B");
  CheckSize(setup_.model.c, n, 1, "EpcSetup.model.c");
  CheckSize(setup_.x_nominal, n, 1, "EpcSetup.x_nominal");
  const ExplicitProblemSignature mine = ExplicitProblemSignature::Of(
      setup_.model_name, setup_.problem, setup_.model, setup_.problem.dt);
  const std::string diff = mine.Difference(database_.signature());
  EPC_CHECK(diff.empty(),
            "ExplicitNmpc: the database was built for another problem: it has " << diff);

  data_.model = &model_;
  data_.x0 = setup_.x_nominal;
  data_.x_nominal = setup_.x_nominal;
  data_.u_nominal = setup_.u_nominal;
  data_.reference = setup_.x_nominal.replicate(1, N);
  data_.u_compensation = Eigen::VectorXd::Zero(m);
  // Held in per-step form (sized once): SetOffset fills every column, SetStepOffsets each.
  data_.step_offsets = model_.c.replicate(1, N);
  data_.step_compensation = Eigen::MatrixXd::Zero(m, N);
  builder_.Build(data_, &qp_);
  EPC_CHECK(query_.SetStructure(qp_),
            "ExplicitNmpc: the condensed Hessian is not positive definite");
  query_.SetOffsets(qp_);

  const int K = database_.size();
  const ConstraintLayout& layout = query_.layout();
  elements_.resize(static_cast<std::size_t>(K));
  for (int i = 0; i < K; ++i) {
    ExperienceElement& e = elements_[i];
    e.SetRows(database_.active_set(i), layout);
    query_.ComputeLaw(&e);
  }
  laws_version_ = query_.model_version();

  usage_order_ = database_.usage_order();
  recent_ = usage_order_;
  omega_.resize(static_cast<std::size_t>(K));
  for (int j = 0; j < K; ++j) {
    omega_[j] = settings_.ordering == ExplicitOrdering::kMarkovSimplified
                    ? database_.SuccessorsCovering(j, settings_.rho)
                    : database_.Successors(j);
  }
  seen_.assign(static_cast<std::size_t>(K), 0);
  safety_input_.x = Eigen::VectorXd::Zero(n);
  safety_input_.reference = Eigen::MatrixXd::Zero(n, safety_->horizon());
}

void ExplicitNmpc::SetModel(const AffineModel& model) {
  const int n = state_size(), m = input_size();
  CheckSize(model.A, n, n, "ExplicitNmpc::SetModel: model.A");
  CheckSize(model.B, n, m, "ExplicitNmpc::SetModel: model.B");
  CheckSize(model.c, n, 1, "ExplicitNmpc::SetModel: model.c");
  EPC_CHECK(model.A.allFinite() && model.B.allFinite() && model.c.allFinite(),
            "ExplicitNmpc::SetModel: model must be finite");
  if (model.A != model_.A || model.B != model_.B) {
    model_.A = model.A;
    model_.B = model.B;
    structure_dirty_ = true;
  }
  model_.c = model.c;
  for (int k = 0; k < horizon(); ++k) data_.step_offsets.col(k) = model_.c;
  safety_->SetAffineModel(model_);
}

void ExplicitNmpc::SetOffset(const Eigen::VectorXd& c_tilde, const Eigen::VectorXd& u_p) {
  const int m = input_size();
  CheckSize(c_tilde, state_size(), 1, "ExplicitNmpc::SetOffset: c_tilde");
  EPC_CHECK(
      u_p.size() == 0 || u_p.size() == m,
      "ExplicitNmpc::SetOffset: u_p must be empty or have " << m << " entries, got " << u_p.size());
  EPC_CHECK(c_tilde.allFinite() && u_p.allFinite(),
            "ExplicitNmpc::SetOffset: offsets must be finite");
  model_.c = c_tilde;
  if (u_p.size() == m) {
    data_.u_compensation = u_p;
  } else {
    data_.u_compensation.setZero();
  }
  for (int k = 0; k < horizon(); ++k) {
    data_.step_offsets.col(k) = model_.c;
    data_.step_compensation.col(k) = data_.u_compensation;
  }
  safety_->SetAffineModel(model_);
  safety_->SetInputCompensation(data_.u_compensation);
}

void ExplicitNmpc::SetStepOffsets(const Eigen::MatrixXd& c_tilde, const Eigen::MatrixXd& u_p) {
  AssignStepOffsets("ExplicitNmpc::SetStepOffsets", c_tilde, u_p, state_size(), input_size(),
                    horizon(), &data_, &model_.c);
  safety_->SetAffineModel(model_);
  safety_->SetInputCompensation(data_.u_compensation);
}

ExplicitFootprint ExplicitNmpc::Footprint() const {
  ExplicitFootprint f;
  f.entries = database_.size();
  const int row_bytes = query_.layout().num_rows() <= 256 ? 1 : 2;
  const int index_bytes = f.entries <= 256 ? 1 : 2;
  long successors = 0;
  for (int i = 0; i < f.entries; ++i) {
    const ExperienceElement& e = elements_[i];
    f.active_set_bytes += 1 + row_bytes * static_cast<long>(e.rows.size());
    // The simple and usage orders keep no successor lists.
    const bool chain = settings_.ordering == ExplicitOrdering::kMarkov ||
                       settings_.ordering == ExplicitOrdering::kMarkovSimplified;
    const long k = chain ? static_cast<long>(omega_[i].size()) : 0;
    successors += k;
    f.successor_bytes += chain ? 1 + index_bytes * k : 0;
    f.law_cache_bytes += static_cast<long>(sizeof(float)) * (e.Minv.size() + e.R.size());
  }
  f.successors_mean = f.entries > 0 ? static_cast<double>(successors) / f.entries : 0.0;
  return f;
}

bool ExplicitNmpc::BudgetLeft(double start_us) const {
  if (settings_.max_candidates > 0 && info_.candidates >= settings_.max_candidates) return false;
  if (settings_.max_query_us > 0.0 && NowUs() - start_us >= settings_.max_query_us) return false;
  return true;
}

bool ExplicitNmpc::Try(int entry) {
  seen_[entry] = stamp_;
  ++info_.candidates;
  ExperienceElement& e = elements_[entry];
  const bool laws = !structure_dirty_ && laws_version_ == query_.model_version();
  return query_.Evaluate(&e, laws);
}

void ExplicitNmpc::DoCompute(const ControllerInput& input, ControllerOutput* out) {
  info_ = ExplicitStepInfo{};
  info_.previous = previous_;
  const double start = NowUs();
  data_.x0 = input.x;
  data_.reference = input.reference;
  SetInputReference(setup_.problem, input.reference_input, &data_);
  if (structure_dirty_) {
    builder_.Build(data_, &qp_);
    query_.SetStructure(qp_);
    structure_dirty_ = false;
  } else {
    builder_.UpdateOffsets(data_, &qp_);
  }
  query_.SetOffsets(qp_);

  ++stamp_;
  int found = -1;
  const ExplicitOrdering o = settings_.ordering;
  bool exhausted = true;  // the order ran out (as opposed to the budget)
  const auto walk = [&](const std::vector<int>& order) {
    for (int i : order) {
      if (seen_[i] == stamp_) continue;
      if (!BudgetLeft(start)) {
        exhausted = false;
        return;
      }
      if (Try(i)) {
        found = i;
        return;
      }
    }
  };
  if (o == ExplicitOrdering::kSimple) {
    walk(recent_);
  } else if (o == ExplicitOrdering::kUsage) {
    walk(usage_order_);
  } else {
    const bool has_successors = previous_ >= 0 && !omega_[previous_].empty();
    if (has_successors) walk(omega_[previous_]);
    // The rest of the database: always for `markov`; for `markov_simplified` only as far as a
    // budget allows (without one its query ends with the simplified successors).
    const bool budgeted = settings_.max_candidates > 0 || settings_.max_query_us > 0.0;
    if (found < 0 && exhausted && (o == ExplicitOrdering::kMarkov || !has_successors || budgeted)) {
      walk(usage_order_);
    }
  }
  info_.query_us = NowUs() - start;
  info_.budget_ended = found < 0 && !exhausted;
  ++totals_.queries;
  totals_.candidates += info_.candidates;
  totals_.query_us += info_.query_us;
  if (info_.budget_ended) ++totals_.budget_ended;

  const int m = input_size();
  const auto lo = setup_.problem.input_lower.col(0);
  const auto hi = setup_.problem.input_upper.col(0);
  if (found >= 0) {
    info_.hit = found;
    ++totals_.hits;
    previous_ = found;
    if (o == ExplicitOrdering::kSimple) {
      // Move to the front (allocation-free rotate).
      auto it = std::find(recent_.begin(), recent_.end(), found);
      std::rotate(recent_.begin(), it, it + 1);
    }
    out->u_unclamped = setup_.u_nominal + query_.solution().head(m);
    out->u = out->u_unclamped.cwiseMax(lo).cwiseMin(hi);
    out->status = ControllerStatus::kOk;
    out->controller_index = found;
    out->candidates = info_.candidates;
    return;
  }
  ++totals_.safety_calls;
  safety_input_.x = input.x;
  safety_input_.covariance = input.covariance;
  safety_input_.time = input.time;
  safety_input_.context = input.context;
  safety_input_.reference = input.reference.leftCols(safety_->horizon());
  if (input.reference_input.cols() >= safety_->horizon()) {
    safety_input_.reference_input = input.reference_input.leftCols(safety_->horizon());
  } else {
    safety_input_.reference_input.resize(0, 0);
  }
  const ControllerOutput& s = safety_->Compute(safety_input_);
  out->u_unclamped = s.u_unclamped;  // the safety controller's command before its saturation
  out->u = s.u.cwiseMax(lo).cwiseMin(hi);
  out->status = s.status == ControllerStatus::kOk ? ControllerStatus::kIntermediate : s.status;
  out->controller_index = -1;
  out->qp_iterations = s.qp_iterations;
  out->candidates = info_.candidates;
}

}  // namespace epc
