#include "epc/runner/loop_structure.hpp"

#include <algorithm>
#include <cstdint>
#include <sstream>

#include "epc/controllers/epc/adaptive_epc.hpp"
#include "structures/structures.hpp"

namespace epc {

void SetLoopBelief(const BeliefView& belief, int first, int size, ControllerInput* in) {
  if (belief.covariance == nullptr) {
    in->covariance.resize(0, 0);
    in->measurement_matrix.resize(0, 0);
    in->measurement_covariance.resize(0, 0);
    return;
  }
  in->covariance = belief.covariance->block(first, first, size, size);
  if (belief.measurement_matrix == nullptr || belief.measurement_covariance == nullptr) {
    in->measurement_matrix.resize(0, size);
    in->measurement_covariance.resize(0, 0);
    return;
  }
  const Eigen::MatrixXd& C = *belief.measurement_matrix;
  const Eigen::MatrixXd& V = *belief.measurement_covariance;
  // A channel belongs to the loop when it observes the loop's block and nothing outside it;
  // decided once per channel (sensors here have at most 12; the first 64 are considered).
  std::uint64_t ours = 0;
  int channels = 0;
  const Eigen::Index rows = std::min<Eigen::Index>(C.rows(), 64);
  for (Eigen::Index i = 0; i < rows; ++i) {
    const double inside = C.row(i).segment(first, size).cwiseAbs().sum();
    if (inside > 0.0 && C.row(i).cwiseAbs().sum() == inside) {
      ours |= std::uint64_t{1} << i;
      ++channels;
    }
  }
  const auto mine = [ours](Eigen::Index i) { return (ours >> i & 1U) != 0; };
  in->measurement_matrix.resize(channels, size);
  in->measurement_covariance.resize(channels, channels);
  for (Eigen::Index i = 0, a = 0; i < rows; ++i) {
    if (!mine(i)) continue;
    in->measurement_matrix.row(a) = C.row(i).segment(first, size);
    for (Eigen::Index j = 0, b = 0; j < rows; ++j) {
      if (mine(j)) in->measurement_covariance(a, b++) = V(i, j);
    }
    ++a;
  }
}

ControlLoop::ControlLoop(std::string name, const ConfigNode& block,
                         const std::function<ControlLoopSpec(double dt)>& spec_for,
                         std::vector<std::string> input_names)
    : name_(std::move(name)), input_names_(std::move(input_names)) {
  type_ = block.Get<std::string>("controller");
  rate_hz_ = block.Get<double>("rate_hz");
  if (!(rate_hz_ > 0.0) || !std::isfinite(rate_hz_)) {
    block.Child("rate_hz").Fail("expected a positive rate");
  }
  relinearize_ = block.Get<bool>("relinearize", false);
  if (block.Has("compute_delay")) {
    delay_settings_ =
        std::make_unique<ComputeDelaySettings>(ParseComputeDelay(block.Child("compute_delay")));
  }
  const ConfigNode settings =
      block.Has("settings") ? block.Child("settings") : ConfigNode::LoadString("{}", block.Where());
  const double step = settings.Get<double>("step_s", period());
  if (!(step > 0.0) || !std::isfinite(step)) {
    settings.Child("step_s").Fail("expected a positive prediction step");
  }
  spec_ = spec_for(step);
  spec_.period = period();
  spec_.relinearize = relinearize_;
  controller_ = ControllerRegistry::Instance().Create(type_, spec_, settings);
  const int n = static_cast<int>(spec_.x_nominal.size()),
            m = static_cast<int>(spec_.u_nominal.size());
  if (controller_->state_size() != n || controller_->input_size() != m) {
    std::ostringstream msg;
    msg << "controller '" << type_ << "' has " << controller_->state_size() << " states and "
        << controller_->input_size() << " inputs, but the " << name_ << " loop's model '"
        << spec_.model_name << "' has " << n << " states and " << m << " inputs";
    block.Child("controller").Fail(msg.str());
  }
  if (static_cast<int>(input_names_.size()) != m) {
    throw std::logic_error("ControlLoop " + name_ + ": input names do not match the model");
  }
  input_.x = spec_.x_nominal;
  input_.reference = spec_.x_nominal.replicate(1, controller_->horizon());
  input_.reference_input = spec_.u_nominal.replicate(1, controller_->horizon());
  command_ = controller_->safe_command();
  raw_command_ = command_;
  estimate_ = Eigen::VectorXd::Zero(m);
  robust_ = FindRobustEpc(*controller_);
  held_ = command_;
}

void ControlLoop::PrepareOutput(double step_s, const Eigen::VectorXd& initial) {
  held_ = initial;
  if (delay_settings_ == nullptr) return;
  delay_ = std::make_unique<ComputeDelay>(*delay_settings_, step_s, period());
  delay_->Reset(initial);
}

bool ControlLoop::StartStep(long k, bool due) {
  if (delay_ == nullptr) return due;
  return delay_->Advance(k, due) && due;
}

void ControlLoop::Send(long k, const Eigen::VectorXd& payload) {
  if (delay_ == nullptr || last_output_ == nullptr) {
    held_ = payload;
    return;
  }
  delay_->Submit(k, *last_output_, payload);
}

bool ControlLoop::ArrivesWithin(long k, double* after_s, const Eigen::VectorXd** payload) const {
  if (delay_ == nullptr || !delay_->ArrivesWithin(k, after_s)) return false;
  *payload = &delay_->pending();
  return true;
}

const ControllerOutput& ControlLoop::Compute() {
  const ControllerOutput& o = controller_->Compute(input_);
  last_output_ = &o;
  command_ = o.u;
  if (o.u_unclamped.size() == raw_command_.size()) raw_command_ = o.u_unclamped;
  status_ = static_cast<int>(o.status);
  index_ = o.controller_index;
  time_us_ = o.compute_time_us;
  if (o.disturbance_estimate.size() == estimate_.size()) estimate_ = o.disturbance_estimate;
  if (robust_ != nullptr) tight_ = static_cast<double>(robust_->last_step().active_first_step);
  return o;
}

void ControlLoop::AddColumns(RunLog* log) {
  first_column_ = log->AddColumns({"status", "index", "us"}, name_ + "_");
  log->AddColumns(input_names_, name_ + "_est_");
  raw_column_ = log->AddColumns(input_names_, name_ + "_raw_");
  if (robust_ != nullptr) tight_column_ = log->AddColumns({name_ + "_tight"});
  if (delay_settings_ != nullptr) delay_column_ = log->AddColumns({name_ + "_delay_ms"});
}

void ControlLoop::Log(double* row, bool ran) const {
  double* c = row + first_column_;
  c[0] = static_cast<double>(status_);
  c[1] = static_cast<double>(index_);
  c[2] = ran ? time_us_ : 0.0;
  for (Eigen::Index i = 0; i < estimate_.size(); ++i) c[3 + i] = estimate_(i);
  for (Eigen::Index i = 0; i < raw_command_.size(); ++i) row[raw_column_ + i] = raw_command_(i);
  if (tight_column_ >= 0) row[tight_column_] = ran ? tight_ : 0.0;
  if (delay_column_ >= 0 && delay_) row[delay_column_] = ran ? 1e3 * delay_->last_delay_s() : 0.0;
}

StructureRegistry& StructureRegistry::Instance() {
  static StructureRegistry registry;
  return registry;
}

StructureRegistry::StructureRegistry() {
  structures::RegisterSingle(*this);
  structures::RegisterCascade(*this);
}

void StructureRegistry::Register(const std::string& name, const std::string& description,
                                 StructureFactory factory) {
  const auto it = std::find_if(entries_.begin(), entries_.end(),
                               [&](const auto& e) { return e.first == name; });
  if (it != entries_.end()) {
    it->second = Entry{description, std::move(factory)};
  } else {
    entries_.emplace_back(name, Entry{description, std::move(factory)});
  }
}

std::unique_ptr<LoopStructure> StructureRegistry::Create(const std::string& name,
                                                         const StructureContext& context) const {
  const auto it = std::find_if(entries_.begin(), entries_.end(),
                               [&](const auto& e) { return e.first == name; });
  if (it == entries_.end()) {
    std::string known;
    for (const auto& [n, e] : List()) known += (known.empty() ? "" : ", ") + n;
    const std::string msg = "unknown structure '" + name + "' (known: " + known + ")";
    if (context.control.Has("structure")) context.control.Child("structure").Fail(msg);
    context.control.Fail(msg);
  }
  return it->second.factory(context);
}

std::vector<std::pair<std::string, std::string>> StructureRegistry::List() const {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [name, e] : entries_) out.emplace_back(name, e.description);
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace epc
