#include "epc/learning/learner_config.hpp"

#include <stdexcept>

#include "epc/learning/learner_factory.hpp"

namespace epc {
namespace {

void ParseLwpr(const ConfigNode& n, int num_inputs, int num_outputs, LwprSettings* s) {
  s->init_D = n.Get<double>("init_D", s->init_D);
  s->init_alpha = n.Get<double>("init_alpha", s->init_alpha);
  s->w_gen = n.Get<double>("w_gen", s->w_gen);
  s->w_prune = n.Get<double>("w_prune", s->w_prune);
  s->penalty = n.Get<double>("penalty", s->penalty);
  s->init_lambda = n.Get<double>("init_lambda", s->init_lambda);
  s->final_lambda = n.Get<double>("final_lambda", s->final_lambda);
  s->tau_lambda = n.Get<double>("tau_lambda", s->tau_lambda);
  s->diag_only = n.Get<bool>("diag_only", s->diag_only);
  s->update_D = n.Get<bool>("update_D", s->update_D);
  s->meta = n.Get<bool>("meta", s->meta);
  s->meta_rate = n.Get<double>("meta_rate", s->meta_rate);
  s->require_noise_estimate = n.Get<bool>("require_noise_estimate", s->require_noise_estimate);
  s->max_receptive_fields = n.Get<int>("max_receptive_fields", s->max_receptive_fields);
  if (n.Has("norm_in")) s->norm_in = n.GetVector("norm_in", num_inputs);
  if (n.Has("norm_out")) s->norm_out = n.GetVector("norm_out", num_outputs);
}

void ParseIssgpr(const ConfigNode& n, int num_inputs, int num_outputs, IssgprSettings* s) {
  s->num_frequencies = n.Get<int>("num_frequencies", s->num_frequencies);
  if (n.Has("length_scales")) s->length_scales = n.GetVector("length_scales", num_inputs);
  s->signal_std = n.Get<double>("signal_std", s->signal_std);
  s->noise_std = n.Get<double>("noise_std", s->noise_std);
  if (n.Has("norm_out")) s->norm_out = n.GetVector("norm_out", num_outputs);
  s->seed = static_cast<std::uint64_t>(n.Get<long>("seed", static_cast<long>(s->seed)));
}

// The error dynamics I - L of a scalar or diagonal gain L are Schur stable, as
// LuenbergerSettings::Validate requires, iff every gain is in (0, 2): checked at the key.
const NumberRange kObserverGain{0.0, 2.0, false, false, ""};

void ParseLuenberger(const ConfigNode& n, int num_outputs, LuenbergerSettings* s) {
  s->gain = n.GetNumberIn("gain", s->gain, kObserverGain);
  if (n.Has("gain_diagonal")) {
    s->gain_diagonal = n.GetVector("gain_diagonal", num_outputs);
    n.GetVectorIn("gain_diagonal", kObserverGain);
  }
}

}  // namespace

LearnerQuery ParseLearnerQuery(const ConfigNode& node) {
  const std::string q = node.As<std::string>();
  if (q == "state") return LearnerQuery::kState;
  if (q == "reference") return LearnerQuery::kReference;
  node.Fail("expected 'state' or 'reference', got '" + q + "'");
}

LearnerConfig ParseLearnerConfig(const ConfigNode& node, int state_size, int input_size, double dt,
                                 int context_size) {
  LearnerConfig c;
  const int num_inputs = state_size + input_size + context_size;
  c.learner.type = node.Get<std::string>("type");
  c.learner.num_inputs = num_inputs;
  c.learner.num_outputs = state_size;
  if (node.Has("lwpr")) ParseLwpr(node.Child("lwpr"), num_inputs, state_size, &c.learner.lwpr);
  if (node.Has("issgpr")) {
    ParseIssgpr(node.Child("issgpr"), num_inputs, state_size, &c.learner.issgpr);
  }
  if (node.Has("luenberger")) {
    ParseLuenberger(node.Child("luenberger"), state_size, &c.learner.luenberger);
  }
  c.estimator.gate_threshold = node.Get<double>("gate_threshold", c.estimator.gate_threshold);
  if (node.Has("gate_thresholds")) {
    c.estimator.gate_thresholds = node.GetVector("gate_thresholds", state_size);
  }
  c.estimator.filter.dt = dt;
  if (node.Has("filter")) {
    const ConfigNode f = node.Child("filter");
    c.estimator.filter.cutoff_hz = f.Get<double>("cutoff_hz", 0.0);
    c.estimator.filter.time_constant = f.Get<double>("time_constant", 0.0);
  }
  c.estimator.learn = node.Get<bool>("learn", c.estimator.learn);
  c.compensate = node.Get<bool>("compensate", c.compensate);
  if (node.Has("query")) c.query = ParseLearnerQuery(node.Child("query"));
  c.along_horizon = node.Get<bool>("along_horizon", c.along_horizon);
  if (c.along_horizon && context_size > 0) {
    node.Child("along_horizon")
        .Fail(
            "needs a learner without `context`: the loop gives the context of the current step "
            "only, not along its window");
  }
  try {
    c.learner.Validate();
    c.estimator.Validate(state_size);
  } catch (const std::invalid_argument& e) {
    node.Fail(e.what());
  }
  return c;
}

std::unique_ptr<PerturbationEstimator> MakePerturbationEstimator(const LearnerConfig& config) {
  return std::make_unique<PerturbationEstimator>(MakePerturbationLearner(config.learner),
                                                 config.estimator);
}

}  // namespace epc
