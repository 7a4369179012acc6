// The proximal-point mode of DenseQpSolver (see dense_qp_solver.hpp, "Semidefinite H"): the
// outer loop over strictly convex QPs with Hessian H + rho I, after DAQP's proximal-point
// method (Arnström, Bemporad, Axehill, IEEE TAC 67(8), 2022, Sect. VI).
#define EIGEN_RUNTIME_NO_MALLOC

#include <cmath>
#include <limits>

#include "epc/qp/dense_qp_solver.hpp"

namespace epc {

QpStatus DenseQpSolver::SolveProximal(const VectorRef& h,
                                      std::span<const ActiveConstraint> warm_start, DualStart how,
                                      double start) {
  // z_{k+1} = argmin 1/2 z'(H + rho I) z + (h - rho z_k)'z over the constraints: a fixed point is
  // a solution of the semidefinite QP, and the stationarity residual of the original problem at
  // z_{k+1} is rho (z_k - z_{k+1}), so the final check on the original is the stopping test.
  prox_center_.setZero();
  std::span<const ActiveConstraint> start_set = warm_start;
  for (;;) {
    h_prox_ = h;
    h_prox_.noalias() -= rho_ * prox_center_;
    QpStatus status = RunDualMethod(h_prox_, start_set, how, start);
    ++result_.proximal_iterations;
    while (status == QpStatus::kInaccurate && unproven_infeasibility_ &&
           result_.refactorizations < settings_.max_refactorizations) {
      RestartFresh(h_prox_, start, &status);
    }
    if (status == QpStatus::kInaccurate && unproven_infeasibility_) return GiveUpInaccurate(h);
    // The constraints are those of the original problem: infeasible is infeasible for it too.
    if (status != QpStatus::kSolved) return status;
    if (PassesFinalCheck(h)) return QpStatus::kSolved;
    // The outer loop improves stationarity only: with it met, a row outside the tolerance is the
    // factorisation's rounding, and so is a fixed point that fails the check.
    const double step = (z_ - prox_center_).cwiseAbs().maxCoeff();
    const double still = std::numeric_limits<double>::epsilon() * (1.0 + z_.cwiseAbs().maxCoeff());
    const bool stationary = result_.residuals.stationarity <= settings_.stationarity_tolerance;
    if (step <= still || stationary) {
      // A fixed point that fails the check: the factorisation, not the outer loop, is at fault.
      if (result_.refactorizations >= settings_.max_refactorizations) {
        return QpStatus::kInaccurate;
      }
      ++result_.refactorizations;
      how = DualStart::kFresh;
    } else {
      // Same H + rho I, same constraints: the next inner solve starts from this one's
      // factorisation, equalities included, and only h changes.
      how = DualStart::kEditKept;
    }
    if (result_.proximal_iterations >= settings_.max_iterations) return QpStatus::kIterationLimit;
    if (TimeUp(start)) return QpStatus::kTimeLimit;
    prox_center_ = z_;
    CopyActiveInequalities();
    start_set = refactor_start_;
  }
}

}  // namespace epc
