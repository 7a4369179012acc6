#include "epc/runner/run_metrics.hpp"

#include <algorithm>
#include <cmath>

#include "epc/controllers/controller.hpp"
#include "epc/runner/metrics.hpp"

namespace epc {

RunMetricsSpec ParseRunMetricsSpec(const ConfigNode& m, const PlantSetup& plant,
                                   const RunLog& log) {
  RunMetricsSpec s;
  for (int i : plant.tracked) {
    s.tracked.push_back(plant.state_names[static_cast<std::size_t>(i)]);
    s.references.push_back("ref_" + s.tracked.back());
  }
  for (int i : plant.tracked_rates) {
    s.rates.push_back(plant.state_names[static_cast<std::size_t>(i)]);
    s.rate_references.push_back("ref_" + s.rates.back());
  }
  s.quantity = plant.tracked_quantity;
  s.unit = plant.tracked_unit;
  s.velocity_limit = m.Get<double>("velocity_limit_mps", -1.0);
  if (m.Has("velocity_limit_mps")) {
    if (!(s.velocity_limit > 0.0) || !std::isfinite(s.velocity_limit)) {
      m.Child("velocity_limit_mps").Fail("expected a positive finite speed");
    }
    if (s.unit != "m" || s.rates.empty()) {
      m.Child("velocity_limit_mps")
          .Fail("the " + plant.type + " plant tracks no position; bound its rates with limits:");
    }
  }
  for (std::size_t a = 0; a < s.rates.size(); ++a) s.velocity_axes.push_back(static_cast<int>(a));
  if (m.Has("velocity_axes")) {
    const ConfigNode axes = m.Child("velocity_axes");
    const Eigen::VectorXd a = axes.AsVector();
    s.velocity_axes.clear();
    for (Eigen::Index i = 0; i < a.size(); ++i) {
      const double v = a(i);
      if (v != std::floor(v) || v < 0 || v >= static_cast<double>(s.rates.size())) {
        axes.Fail("expected axis indices in 0.." + std::to_string(s.rates.size() - 1) +
                  " (the tracked rates), got " + std::to_string(v));
      }
      s.velocity_axes.push_back(static_cast<int>(v));
    }
  }
  s.signed_cross_track = m.Has("cross_track_axis");
  if (s.signed_cross_track) {
    s.cross_track_axis = m.GetVector("cross_track_axis", 3);
    if (!(s.cross_track_axis.norm() > 0.0))
      m.Child("cross_track_axis").Fail("expected a nonzero axis");
  }
  if (m.Has("region")) {
    const ConfigNode region = m.Child("region");
    if (s.unit != "m" || s.tracked.size() < 2) {
      region.Fail("the " + plant.type + " plant tracks no position to place in a region");
    }
    const int d = static_cast<int>(s.tracked.size());
    s.region_min = region.GetVector("min", d);
    s.region_max = region.GetVector("max", d);
    if (!(s.region_min.array() < s.region_max.array()).all()) {
      region.Fail("expected min < max on every axis");
    }
  }
  if (m.Has("limits")) {
    const ConfigNode limits = m.Child("limits");
    if (!limits.IsSequence()) limits.Fail("expected a list of {column, lower, upper}");
    for (std::size_t i = 0; i < limits.size(); ++i) {
      const ConfigNode l = limits.Element(i);
      ColumnLimit c;
      c.column = l.Get<std::string>("column");
      if (!log.Has(c.column)) {
        std::string known;
        for (const std::string& n : plant.state_names) known += " " + n;
        for (const std::string& n : plant.input_names) known += " " + n;
        l.Child("column").Fail("no log column '" + c.column + "' (states and inputs:" + known +
                               ")");
      }
      c.lower = l.Get<double>("lower", c.lower);
      c.upper = l.Get<double>("upper", c.upper);
      if (!(c.lower < c.upper)) l.Fail("expected lower < upper");
      s.limits.push_back(c);
    }
  }
  return s;
}

namespace {

double Fraction(const std::vector<double>& status, ControllerStatus which, bool at_least) {
  long count = 0;
  for (double s : status) {
    count += at_least ? static_cast<int>(s) >= static_cast<int>(which)
                      : static_cast<int>(s) == static_cast<int>(which);
  }
  return status.empty() ? 0.0 : static_cast<double>(count) / static_cast<double>(status.size());
}

// Per-lap peak error inside and outside the metrics region (Fig. 4.5 and 4.7 measure the effect
// of a disturbance confined to it), and their means over all laps and the second half.
void AddRegionPeaks(const RunLog& log, const RunMetricsSpec& s, const std::vector<double>& norms,
                    const std::vector<int>& lap, int num_laps, std::map<std::string, double>* out) {
  const std::string q = s.quantity, u = s.unit;
  std::vector<std::vector<double>> pos;
  for (const std::string& c : s.tracked) pos.push_back(log.Column(c));
  std::map<int, double> in_peak, out_peak;
  for (std::size_t i = 0; i < norms.size(); ++i) {
    if (lap[i] < 0) continue;
    bool inside = true;
    for (std::size_t a = 0; a < pos.size(); ++a) {
      const double v = pos[a][i];
      const auto ai = static_cast<Eigen::Index>(a);
      inside = inside && v >= s.region_min(ai) && v <= s.region_max(ai);
    }
    double& p = (inside ? in_peak : out_peak)[lap[i]];
    p = std::max(p, norms[i]);
  }
  auto summarize = [&](const std::map<int, double>& peaks, const std::string& prefix) {
    double sum = 0.0, late = 0.0;
    int late_count = 0;
    for (const auto& [l, p] : peaks) {
      (*out)[prefix + q + "_error_peak_" + u + "_lap" + std::to_string(l + 1)] = p;
      sum += p;
      if (2 * l >= num_laps) {
        late += p;
        ++late_count;
      }
    }
    if (!peaks.empty()) {
      (*out)[prefix + q + "_error_peak_mean_" + u] = sum / static_cast<double>(peaks.size());
    }
    if (late_count > 0)
      (*out)[prefix + q + "_error_peak_mean_second_half_" + u] = late / late_count;
  };
  summarize(in_peak, "region_");
  summarize(out_peak, "outside_region_");
}

}  // namespace

std::string RawCommandColumn(const RunLog& log, const RunMetricsSpec& s, const std::string& input) {
  if (log.Has(s.primary_loop + "_raw_" + input)) return s.primary_loop + "_raw_" + input;
  for (const std::string& loop : s.other_loops) {
    if (log.Has(loop + "_raw_" + input)) return loop + "_raw_" + input;
  }
  return "";
}

void ComputeRunMetrics(const RunLog& log, const RunMetricsSpec& s,
                       std::map<std::string, double>* out) {
  auto& r = *out;
  const auto T = static_cast<Eigen::Index>(log.rows());
  const std::string q = s.quantity, u = s.unit;
  // Tracking errors, padded to three rows (the metric functions take 3-D errors).
  Eigen::MatrixXd e = Eigen::MatrixXd::Zero(3, T), rv = Eigen::MatrixXd::Zero(3, T);
  for (std::size_t a = 0; a < s.tracked.size(); ++a) {
    const auto x = log.Column(s.tracked[a]), ref = log.Column(s.references[a]);
    for (Eigen::Index i = 0; i < T; ++i) e(static_cast<Eigen::Index>(a), i) = x[i] - ref[i];
  }
  for (std::size_t a = 0; a < s.rate_references.size(); ++a) {
    const auto v = log.Column(s.rate_references[a]);
    for (Eigen::Index i = 0; i < T; ++i) rv(static_cast<Eigen::Index>(a), i) = v[i];
  }
  const ErrorStats es = TrackingError(e);
  r[q + "_rmse_" + u] = es.rmse;
  r[q + "_max_error_" + u] = es.max;
  // At the last step: a controller that stalls behind the reference ends far from the path's
  // end even when its limits hold (the ground robot's corridor, Sect. 5.2.1).
  if (T > 0) r[q + "_final_error_" + u] = e.col(T - 1).norm();
  // Per tracked axis (Fig. 5.11 reports the y error's mean and max).
  for (std::size_t a = 0; a < s.tracked.size(); ++a) {
    const auto row = e.row(static_cast<Eigen::Index>(a)).cwiseAbs();
    if (T == 0) continue;
    r[s.tracked[a] + "_error_abs_mean_" + u] = row.mean();
    r[s.tracked[a] + "_error_abs_max_" + u] = row.maxCoeff();
  }

  const auto lap_d = log.Column("lap");
  const std::vector<int> lap(lap_d.begin(), lap_d.end());
  if (s.tracked.size() >= 2 && u == "m") {
    const std::vector<double> ct = s.signed_cross_track ? CrossTrackAlong(e, s.cross_track_axis)
                                                        : CrossTrackPerpendicular(e, rv);
    const MeanStd all = ComputeMeanStd(ct);
    r["cross_track_mean_m"] = all.mean;
    r["cross_track_std_m"] = all.std;
    const MeanStd late = ComputeMeanStd(
        std::vector<double>(ct.begin() + static_cast<long>(ct.size() / 2), ct.end()));
    r["cross_track_abs_mean_m"] = std::abs(all.mean);
    r["cross_track_mean_second_half_m"] = late.mean;
    r["cross_track_abs_mean_second_half_m"] = std::abs(late.mean);
    r["cross_track_std_second_half_m"] = late.std;
    for (const auto& [l, st] : PerLap(ct, lap)) {
      r["cross_track_mean_m_lap" + std::to_string(l + 1)] = st.mean;
      r["cross_track_std_m_lap" + std::to_string(l + 1)] = st.std;
    }
  }
  // Components of the cross-track vector (the error perpendicular to the reference velocity) per
  // lap (Table 5.2 reports its x, y and z statistics per lap).
  if (s.tracked.size() == 3 && s.rate_references.size() == 3 && u == "m") {
    const char* axes[3] = {"x", "y", "z"};
    std::vector<double> comp[3];
    for (auto& c : comp) c.resize(static_cast<std::size_t>(T));
    for (Eigen::Index i = 0; i < T; ++i) {
      const Eigen::Vector3d ei = e.col(i), v = rv.col(i);
      const double speed2 = v.squaredNorm();
      const Eigen::Vector3d perp =
          speed2 > 1e-12 ? Eigen::Vector3d(ei - v.dot(ei) / speed2 * v) : ei;
      for (int a = 0; a < 3; ++a) comp[a][static_cast<std::size_t>(i)] = perp(a);
    }
    for (int a = 0; a < 3; ++a) {
      for (const auto& [l, st] : PerLap(comp[a], lap)) {
        const std::string lap_name = "_m_lap" + std::to_string(l + 1);
        r[std::string("cross_track_") + axes[a] + "_mean" + lap_name] = st.mean;
        r[std::string("cross_track_") + axes[a] + "_std" + lap_name] = st.std;
      }
    }
  }
  std::vector<double> norms(static_cast<std::size_t>(T));
  for (Eigen::Index i = 0; i < T; ++i) norms[static_cast<std::size_t>(i)] = e.col(i).norm();
  for (const auto& [l, st] : PerLap(norms, lap)) {
    r[q + "_error_mean_" + u + "_lap" + std::to_string(l + 1)] = st.mean;
  }
  // Peak error per lap, and its mean over the second half of the laps (Fig. 4.7).
  std::map<int, double> peak;
  for (std::size_t i = 0; i < norms.size(); ++i) {
    if (lap[i] < 0) continue;
    double& p = peak[lap[i]];
    p = std::max(p, norms[i]);
  }
  double late_sum = 0.0;
  int late_count = 0;
  const int num_laps = peak.empty() ? 0 : peak.rbegin()->first + 1;
  for (const auto& [l, p] : peak) {
    r[q + "_error_peak_" + u + "_lap" + std::to_string(l + 1)] = p;
    if (2 * l >= num_laps) {
      late_sum += p;
      ++late_count;
    }
  }
  if (late_count > 0) r[q + "_error_peak_mean_second_half_" + u] = late_sum / late_count;
  if (s.region_min.size() != 0) AddRegionPeaks(log, s, norms, lap, num_laps, out);
  r["laps"] = lap.empty() ? 0.0 : static_cast<double>(lap.back() + 1);

  if (s.velocity_limit > 0) {
    ViolationStats total;
    for (int a : s.velocity_axes) {
      const ViolationStats v = Violations(log.Column(s.rates[static_cast<std::size_t>(a)]),
                                          -s.velocity_limit, s.velocity_limit, 1e-6);
      total.count += v.count;
      total.max = std::max(total.max, v.max);
    }
    r["velocity_limit_mps"] = s.velocity_limit;
    r["velocity_violation_count"] = static_cast<double>(total.count);
    r["max_violation_velocity_mps"] = total.max;
    r["velocity_violation_fraction"] =
        T ? static_cast<double>(total.count) / static_cast<double>(T) : 0.0;
  }
  for (const ColumnLimit& l : s.limits) {
    const std::vector<double> applied = log.Column(l.column);
    const ViolationStats v = Violations(applied, l.lower, l.upper, 1e-6);
    r["violation_count_" + l.column] = static_cast<double>(v.count);
    r["max_violation_" + l.column] = v.max;
    r["violation_fraction_" + l.column] = v.fraction;
    // An input a loop commands: the same bound on its command before the controller's clamp
    // (which the applied command cannot leave when the box is the controller's own), and how
    // often the clamp changed the command.
    const std::string raw_column = RawCommandColumn(log, s, l.column);
    if (raw_column.empty()) continue;
    const std::vector<double> raw = log.Column(raw_column);
    const ViolationStats p = Violations(raw, l.lower, l.upper, 1e-6);
    r["preclamp_violation_count_" + l.column] = static_cast<double>(p.count);
    r["preclamp_max_violation_" + l.column] = p.max;
    r["preclamp_violation_fraction_" + l.column] = p.fraction;
    r["clamp_fraction_" + l.column] = ClampFraction(ClampedSteps(raw, applied));
  }
  // Status fractions per loop; a slower loop's columns repeat between its updates.
  const auto primary = log.Column(s.primary_loop + "_status");
  r["intermediate_fraction"] = Fraction(primary, ControllerStatus::kIntermediate, false);
  r["fallback_fraction"] = Fraction(primary, ControllerStatus::kFallback, true);
  for (const std::string& loop : s.other_loops) {
    const auto st = log.Column(loop + "_status");
    r[loop + "_intermediate_fraction"] = Fraction(st, ControllerStatus::kIntermediate, false);
    r[loop + "_fallback_fraction"] = Fraction(st, ControllerStatus::kFallback, true);
  }
}

}  // namespace epc
