#include "epc/runner/metrics.hpp"

#include <cmath>

#include "epc/core/check.hpp"

namespace epc {

ErrorStats TrackingError(const Eigen::MatrixXd& errors) {
  ErrorStats s;
  if (errors.cols() == 0) return s;
  const Eigen::VectorXd norms = errors.colwise().norm().transpose();
  s.rmse = std::sqrt(norms.squaredNorm() / static_cast<double>(norms.size()));
  s.max = norms.maxCoeff();
  return s;
}

MeanStd ComputeMeanStd(const std::vector<double>& values) {
  MeanStd s;
  s.count = static_cast<long>(values.size());
  if (values.empty()) return s;
  double sum = 0.0;
  for (double v : values) sum += v;
  s.mean = sum / static_cast<double>(s.count);
  double sq = 0.0;
  for (double v : values) sq += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(sq / static_cast<double>(s.count));
  return s;
}

std::vector<double> CrossTrackAlong(const Eigen::MatrixXd& position_errors,
                                    const Eigen::Vector3d& axis) {
  EPC_CHECK(position_errors.rows() == 3, "CrossTrackAlong: position errors must be 3 x T");
  EPC_CHECK(axis.norm() > 0.0, "CrossTrackAlong: axis must be non-zero");
  const Eigen::Vector3d a = axis.normalized();
  std::vector<double> out(static_cast<std::size_t>(position_errors.cols()));
  for (Eigen::Index k = 0; k < position_errors.cols(); ++k) {
    out[static_cast<std::size_t>(k)] = a.dot(position_errors.col(k));
  }
  return out;
}

std::vector<double> CrossTrackPerpendicular(const Eigen::MatrixXd& position_errors,
                                            const Eigen::MatrixXd& reference_velocities) {
  EPC_CHECK(position_errors.rows() == 3 && reference_velocities.rows() == 3 &&
                position_errors.cols() == reference_velocities.cols(),
            "CrossTrackPerpendicular: errors and velocities must both be 3 x T");
  std::vector<double> out(static_cast<std::size_t>(position_errors.cols()));
  for (Eigen::Index k = 0; k < position_errors.cols(); ++k) {
    const Eigen::Vector3d e = position_errors.col(k);
    const Eigen::Vector3d v = reference_velocities.col(k);
    const double speed = v.norm();
    const Eigen::Vector3d perp =
        speed > 1e-6 ? Eigen::Vector3d(e - v.dot(e) / (speed * speed) * v) : e;
    out[static_cast<std::size_t>(k)] = perp.norm();
  }
  return out;
}

std::map<int, MeanStd> PerLap(const std::vector<double>& values, const std::vector<int>& lap) {
  EPC_CHECK(values.size() == lap.size(), "PerLap: values and laps differ in length");
  std::map<int, std::vector<double>> groups;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (lap[i] >= 0) groups[lap[i]].push_back(values[i]);
  }
  std::map<int, MeanStd> out;
  for (const auto& [l, v] : groups) out[l] = ComputeMeanStd(v);
  return out;
}

ViolationStats Violations(const std::vector<double>& values, double lower, double upper,
                          double tolerance) {
  ViolationStats s;
  for (double v : values) {
    const double excess = std::max(v - upper, lower - v);
    if (excess > tolerance) {
      ++s.count;
      s.max = std::max(s.max, excess);
    }
  }
  s.fraction =
      values.empty() ? 0.0 : static_cast<double>(s.count) / static_cast<double>(values.size());
  return s;
}

std::vector<char> ClampedSteps(const std::vector<double>& raw, const std::vector<double>& applied,
                               double tolerance) {
  EPC_CHECK(raw.size() == applied.size(),
            "ClampedSteps: raw and applied commands differ in length");
  std::vector<char> out(raw.size(), 0);
  for (std::size_t i = 0; i < raw.size(); ++i) {
    out[i] = std::abs(raw[i] - applied[i]) > tolerance ? 1 : 0;
  }
  return out;
}

double ClampFraction(const std::vector<char>& clamped) {
  long count = 0;
  for (char c : clamped) count += c != 0;
  return clamped.empty() ? 0.0 : static_cast<double>(count) / static_cast<double>(clamped.size());
}

std::vector<double> RiseTimes(const std::vector<double>& t, const std::vector<double>& truth,
                              const std::vector<double>& estimate, double level) {
  EPC_CHECK(t.size() == truth.size() && t.size() == estimate.size(),
            "RiseTimes: time, truth and estimate differ in length");
  EPC_CHECK(std::abs(level) > 0.0, "RiseTimes: level must be non-zero");
  const double lo = 0.1 * std::abs(level), hi = 0.9 * std::abs(level);
  std::vector<double> out;
  for (std::size_t k = 1; k < t.size(); ++k) {
    if (!(std::abs(truth[k - 1]) < lo && std::abs(truth[k]) > hi)) continue;
    for (std::size_t j = k; j < t.size(); ++j) {
      if (std::abs(truth[j]) < hi) break;  // the disturbance ended before the estimate rose
      const double target = 0.9 * truth[j];
      if ((target > 0 && estimate[j] >= target) || (target < 0 && estimate[j] <= target)) {
        out.push_back(t[j] - t[k]);
        break;
      }
    }
  }
  return out;
}

std::map<int, std::map<int, double>> ControllerUsage(const std::vector<int>& controller_index,
                                                     const std::vector<int>& lap, double dt) {
  EPC_CHECK(controller_index.size() == lap.size(), "ControllerUsage: inputs differ in length");
  std::map<int, std::map<int, double>> usage;
  for (std::size_t i = 0; i < lap.size(); ++i) {
    if (lap[i] < 0) continue;
    usage[lap[i]][std::max(0, controller_index[i])] += dt;
  }
  return usage;
}

}  // namespace epc
