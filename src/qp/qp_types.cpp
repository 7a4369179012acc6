#include "epc/qp/qp_types.hpp"

#include <cmath>

#include "epc/core/check.hpp"

namespace epc {

void QpSettings::Validate() const {
  EPC_CHECK(max_iterations >= 1, "QpSettings::max_iterations must be >= 1, got " << max_iterations);
  EPC_CHECK(std::isfinite(time_limit_s),
            "QpSettings::time_limit_s must be finite (<= 0 for none), got " << time_limit_s);
  EPC_CHECK(time_check_interval >= 1,
            "QpSettings::time_check_interval must be >= 1, got " << time_check_interval);
  EPC_CHECK(std::isfinite(primal_tolerance) && primal_tolerance > 0.0,
            "QpSettings::primal_tolerance must be finite and > 0, got " << primal_tolerance);
  EPC_CHECK(std::isfinite(dual_tolerance) && dual_tolerance >= 0.0,
            "QpSettings::dual_tolerance must be finite and >= 0, got " << dual_tolerance);
  EPC_CHECK(std::isfinite(dependency_tolerance) && dependency_tolerance > 0.0 &&
                dependency_tolerance < 1.0,
            "QpSettings::dependency_tolerance must be in (0, 1), got " << dependency_tolerance);
  EPC_CHECK(
      std::isfinite(stationarity_tolerance) && stationarity_tolerance > 0.0,
      "QpSettings::stationarity_tolerance must be finite and > 0, got " << stationarity_tolerance);
  EPC_CHECK(max_refactorizations >= 0,
            "QpSettings::max_refactorizations must be >= 0, got " << max_refactorizations);
  EPC_CHECK(std::isfinite(proximal_rho) && proximal_rho > 0.0,
            "QpSettings::proximal_rho must be finite and > 0, got " << proximal_rho);
}

const char* ToString(QpStatus status) {
  switch (status) {
    case QpStatus::kSolved:
      return "solved";
    case QpStatus::kInfeasible:
      return "infeasible";
    case QpStatus::kIterationLimit:
      return "iteration limit";
    case QpStatus::kTimeLimit:
      return "time limit";
    case QpStatus::kBadInput:
      return "bad input";
    case QpStatus::kInaccurate:
      return "inaccurate";
  }
  return "unknown";
}

}  // namespace epc
