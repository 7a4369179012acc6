#include "epc/mpc/riccati.hpp"

#include "epc/core/failsafe_eigen.hpp"

namespace epc {
namespace {

// Every matrix the step writes takes its size first, apart from its old storage (a workspace or
// gain of another size would otherwise be left at freed memory by a failed allocation,
// core/failsafe_eigen.hpp); once sized, nothing below allocates.
void SizeStep(Eigen::Index n, Eigen::Index m, Eigen::MatrixXd* K, RiccatiWorkspace* ws) {
  FailsafeResize(&ws->BtP, m, n);
  FailsafeResize(&ws->G, m, m);
  FailsafeResize(&ws->Acl, n, n);
  FailsafeResize(&ws->AtP, n, n);
  FailsafeResize(&ws->next, n, n);
  FailsafeResize(K, m, n);
  if (ws->llt.rows() != m) FailsafeCompute(&ws->llt, Eigen::MatrixXd::Identity(m, m));
}

}  // namespace

bool RiccatiStep(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
                 const Eigen::MatrixXd& R, Eigen::MatrixXd* P, Eigen::MatrixXd* K,
                 RiccatiWorkspace* ws) {
  SizeStep(A.rows(), B.cols(), K, ws);
  ws->BtP.noalias() = B.transpose() * *P;
  ws->G = R;
  ws->G.noalias() += ws->BtP * B;
  ws->llt.compute(ws->G);
  if (ws->llt.info() != Eigen::Success) return false;
  K->noalias() = ws->BtP * A;
  ws->llt.solveInPlace(*K);
  ws->Acl = A;
  ws->Acl.noalias() -= B * *K;
  ws->AtP.noalias() = A.transpose() * *P;
  ws->next = Q;
  ws->next.noalias() += ws->AtP * ws->Acl;
  const Eigen::Index n = P->rows();
  for (Eigen::Index r = 0; r < n; ++r) {
    (*P)(r, r) = ws->next(r, r);
    for (Eigen::Index c = r + 1; c < n; ++c) {
      (*P)(r, c) = (*P)(c, r) = 0.5 * (ws->next(r, c) + ws->next(c, r));
    }
  }
  return true;
}

bool FiniteHorizonLqrGains(const MpcProblem& problem, const Eigen::MatrixXd& A,
                           const Eigen::MatrixXd& B, std::vector<Eigen::MatrixXd>* gains,
                           Eigen::MatrixXd* P, RiccatiWorkspace* ws) {
  const int N = problem.horizon;
  gains->resize(static_cast<std::size_t>(N));
  FailsafeAssign(P, problem.Q[static_cast<std::size_t>(N - 1)]);
  for (int k = N - 1; k >= 0; --k) {
    // Step k's state weight is Q_k = Q[k-1]; P_0 is not needed, so step 0 reuses Q_1.
    const auto K = static_cast<std::size_t>(k);
    if (!RiccatiStep(A, B, problem.Q[K > 0 ? K - 1 : 0], problem.R[K], P, &(*gains)[K], ws)) {
      return false;
    }
  }
  return true;
}

}  // namespace epc
