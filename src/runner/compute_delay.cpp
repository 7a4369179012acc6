#include "epc/runner/compute_delay.hpp"

#include <cmath>
#include <stdexcept>

namespace epc {
namespace {

// Arrivals within this many steps of a whole step land on it: a delay given as a whole number
// of steps (e.g. 10 ms at 200 Hz) must not drift into the next step by rounding.
constexpr double kStepSlack = 1e-9;

double SnapToStep(double steps) {
  const double whole = std::round(steps);
  return std::abs(steps - whole) < kStepSlack ? whole : steps;
}

double ReadTime(const ConfigNode& times, const std::string& key, double fallback) {
  const double v = times.Get<double>(key, fallback);
  if (!(v >= 0.0) || !std::isfinite(v)) {
    times.Child(key).Fail("expected a finite time >= 0 ms, got " + std::to_string(v));
  }
  return v;
}

}  // namespace

const char* ToString(ComputeDelayModel model) {
  switch (model) {
    case ComputeDelayModel::kThesisTables:
      return "thesis_tables";
    case ComputeDelayModel::kHostScaled:
      return "host_scaled";
  }
  return "?";
}

void ComputeDelaySettings::Validate() const {
  for (double v : {ok_ms, intermediate_ms, fallback_ms, per_candidate_ms}) {
    if (!(v >= 0.0) || !std::isfinite(v)) {
      throw std::invalid_argument("ComputeDelaySettings: times must be finite and >= 0 ms");
    }
  }
  if (!(factor > 0.0) || !std::isfinite(factor)) {
    throw std::invalid_argument("ComputeDelaySettings: factor must be finite and > 0");
  }
}

const std::vector<PlatformFactorEntry>& PlatformFactors() {
  // The factor is a ratio of times for the same work: the thesis's reported time on the
  // platform over our implementation's time on the reference host (the machine this project's
  // REPORT.md is produced on). It folds the implementations' difference in with the hardware's,
  // which is what a delay model needs; on another host it is only indicative.
  static const std::vector<PlatformFactorEntry> kFactors = {
      {"odroid_xu4", 118.0,
       "Table 5.1: Robust EPC's intermediate controller (an N = 10 soft QP, the work R-MPC does "
       "each step) takes 1.303 ms on average on the ODROID-XU4; ours takes 11.0 us (median over "
       "the 153 intermediate steps of ch5_back_and_forth_noise, robust_epc, seed 1, in REPORT.md "
       "at commit 914b575). A median, because on a shared host the mean is dominated by "
       "preemption (400-600 us measured under load). The query is not the same work in both "
       "implementations (1.089 ms vs 2.6 us, a ratio of 420), so the factor holds for QP solves"},
  };
  return kFactors;
}

ComputeDelaySettings ParseComputeDelay(const ConfigNode& block) {
  if (!block.IsMap()) block.Fail("expected a mapping {model: thesis_tables | host_scaled, ...}");
  ComputeDelaySettings s;
  const std::string model = block.Get<std::string>("model");
  if (model == "thesis_tables") {
    s.model = ComputeDelayModel::kThesisTables;
    for (const char* key : {"platform", "factor"}) {
      if (block.Has(key)) {
        block.Child(key).Fail("model thesis_tables takes times_ms, not " + std::string(key));
      }
    }
    if (!block.Has("times_ms")) block.Fail("model thesis_tables needs times_ms: {ok: MS, ...}");
    const ConfigNode times = block.Child("times_ms");
    if (!times.IsMap()) {
      times.Fail("expected a mapping {ok, intermediate, fallback, per_candidate} of ms");
    }
    s.ok_ms = ReadTime(times, "ok", 0.0);
    s.intermediate_ms = ReadTime(times, "intermediate", 0.0);
    s.fallback_ms = ReadTime(times, "fallback", s.ok_ms);
    s.per_candidate_ms = ReadTime(times, "per_candidate", 0.0);
  } else if (model == "host_scaled") {
    s.model = ComputeDelayModel::kHostScaled;
    if (block.Has("times_ms")) block.Child("times_ms").Fail("model host_scaled takes no times_ms");
    if (block.Has("platform") == block.Has("factor")) {
      block.Fail("model host_scaled needs exactly one of platform (a name) or factor (a ratio)");
    }
    if (block.Has("factor")) {
      s.factor = block.Get<double>("factor");
      if (!(s.factor > 0.0) || !std::isfinite(s.factor)) {
        block.Child("factor").Fail("expected a positive, finite ratio of platform to host time");
      }
    } else {
      s.platform = block.Get<std::string>("platform");
      std::string known;
      bool found = false;
      for (const PlatformFactorEntry& p : PlatformFactors()) {
        known += (known.empty() ? "" : ", ") + p.name;
        if (p.name == s.platform) {
          s.factor = p.factor;
          found = true;
        }
      }
      if (!found) {
        block.Child("platform")
            .Fail("unknown platform '" + s.platform + "' (known: " + known + ")");
      }
    }
  } else {
    block.Child("model").Fail("expected 'thesis_tables' or 'host_scaled', got '" + model + "'");
  }
  s.Validate();
  return s;
}

double ModelledComputeTime(const ComputeDelaySettings& s, const ControllerOutput& out) {
  double ms = 0.0;
  if (s.model == ComputeDelayModel::kHostScaled) {
    ms = 1e-3 * out.compute_time_us * s.factor;
  } else {
    switch (out.status) {
      case ControllerStatus::kOk:
        ms = s.ok_ms;
        break;
      case ControllerStatus::kIntermediate:
        ms = s.intermediate_ms;
        break;
      case ControllerStatus::kFallback:
      case ControllerStatus::kBadEstimate:
        ms = s.fallback_ms;
        break;
    }
    ms += s.per_candidate_ms * static_cast<double>(std::max(0, out.candidates));
  }
  // A non-finite wall time must not stall the loop forever: count it as no delay.
  return std::isfinite(ms) && ms > 0.0 ? 1e-3 * ms : 0.0;
}

ComputeDelay::ComputeDelay(ComputeDelaySettings settings, double step_s, double loop_period_s)
    : settings_(std::move(settings)), step_s_(step_s), loop_period_s_(loop_period_s) {
  settings_.Validate();
  if (!(step_s_ > 0.0) || !std::isfinite(step_s_)) {
    throw std::invalid_argument("ComputeDelay: the step must be positive");
  }
}

void ComputeDelay::Reset(const Eigen::VectorXd& initial) {
  held_ = initial;
  pending_ = initial;
  has_pending_ = false;
  stats_ = ComputeDelayStats{};
  last_delay_s_ = 0.0;
}

bool ComputeDelay::Advance(long k, bool due) {
  if (has_pending_ && arrival_steps_ <= static_cast<double>(k)) {
    held_ = pending_;
    has_pending_ = false;
  }
  if (has_pending_ && due) ++stats_.skipped_ticks;
  return !has_pending_;
}

void ComputeDelay::Submit(long k, const ControllerOutput& out, const Eigen::VectorXd& payload) {
  const double d = ModelledComputeTime(settings_, out);
  last_delay_s_ = d;
  ++stats_.computed;
  stats_.sum_s += d;
  stats_.max_s = std::max(stats_.max_s, d);
  if (d > loop_period_s_) ++stats_.late;
  const double arrival = SnapToStep(static_cast<double>(k) + d / step_s_);
  if (arrival <= static_cast<double>(k)) {
    held_ = payload;
    return;
  }
  pending_ = payload;
  has_pending_ = true;
  arrival_steps_ = arrival;
}

bool ComputeDelay::ArrivesWithin(long k, double* after_s) const {
  const double kd = static_cast<double>(k);
  if (!has_pending_ || !(arrival_steps_ > kd && arrival_steps_ < kd + 1.0)) return false;
  *after_s = (arrival_steps_ - kd) * step_s_;
  return true;
}

}  // namespace epc
