#pragma once
/// @file
/// The backward Riccati recursion of the unconstrained problem (2.1) with weights Q, R on the
/// model (A, B): from the cost-to-go P_{k+1},
/// @f[ K_k = (R_k + B^T P_{k+1} B)^{-1} B^T P_{k+1} A, \qquad
///     P_k = Q_k + A^T P_{k+1} (A - B K_k) , @f]
/// so that u_k = -K_k x_k is the optimal feedback. One step is shared by the finite-horizon gains
/// (the first-step gain of the PD baseline, the ancillary gains (5.16) of Robust EPC) and the
/// infinite-horizon cost-to-go (`Qf: dare`). The workspace makes it allocation-free once sized.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <vector>

#include "epc/mpc/mpc_problem.hpp"

namespace epc {

/// Preallocated matrices of RiccatiStep (sized on first use).
struct RiccatiWorkspace {
  Eigen::MatrixXd BtP, G, AtP, Acl, next;
  Eigen::LLT<Eigen::MatrixXd> llt{Eigen::MatrixXd::Identity(1, 1)};
};

/// One step: writes K_k into `K` (m x n) and replaces `P` (n x n) by P_k, symmetrized.
/// @returns false (K and P unchanged) if R + B'PB is not positive definite.
bool RiccatiStep(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
                 const Eigen::MatrixXd& R, Eigen::MatrixXd* P, Eigen::MatrixXd* K,
                 RiccatiWorkspace* ws);

/// The gains K_0..K_{N-1} of the problem's horizon (P_N = Q_N, Q_k on x_k, R_k on u_k) into
/// `gains` (resized to N on first use; no allocation after).
/// @returns false if some R_k + B'P_{k+1}B is not positive definite.
bool FiniteHorizonLqrGains(const MpcProblem& problem, const Eigen::MatrixXd& A,
                           const Eigen::MatrixXd& B, std::vector<Eigen::MatrixXd>* gains,
                           Eigen::MatrixXd* P, RiccatiWorkspace* ws);

}  // namespace epc
