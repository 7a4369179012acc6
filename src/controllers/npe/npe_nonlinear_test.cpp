// The test (3.11) by one recorded simulation and one reverse sweep (npe_nonlinear_test.hpp). The
// residuals are accumulated with the same comparisons, in the same order within a step, as
// SqpSolver::KktAt, so that NaN and infinity are treated alike and only rounding differs.
#include "epc/controllers/npe/npe_nonlinear_test.hpp"

#include <algorithm>
#include <limits>
#include <utility>

#include "epc/core/check.hpp"
#include "epc/core/integrators.hpp"

namespace epc {
namespace {

// One bound pair of SqpSolver::KktAt: the multiplier's sign names its active side.
inline void Bound(double value, double lo, double hi, double multiplier, double* primal,
                  double* complementarity) {
  *primal = std::max({*primal, value - hi, lo - value});
  if (multiplier > 0.0) {
    *complementarity = std::max(*complementarity, multiplier * std::abs(hi - value));
  } else if (multiplier < 0.0) {
    *complementarity = std::max(*complementarity, -multiplier * std::abs(value - lo));
  }
}

}  // namespace

template <DynamicsModel Model>
NpeNonlinearTest<Model>::NpeNonlinearTest(Model model, MpcProblem problem, int substeps,
                                          const Eigen::VectorXd& x_probe,
                                          const Eigen::VectorXd& u_probe)
    : model_(std::move(model)), problem_(std::move(problem)), substeps_(substeps) {
  constexpr int n = Model::kStateSize, m = Model::kInputSize;
  EPC_CHECK(problem_.state_size == n && problem_.input_size == m,
            "NpeNonlinearTest: problem sizes ("
                << problem_.state_size << ", " << problem_.input_size
                << ") differ from the model's (" << n << ", " << m << ")");
  CheckSize(x_probe, n, 1, "NpeNonlinearTest x_probe");
  CheckSize(u_probe, m, 1, "NpeNonlinearTest u_probe");
  const int N = problem_.horizon;
  // One step at the probe on a generous tape gives the nodes per step.
  tape_.nodes.resize(1 << 16);
  StateOf<Model, npe_internal::Var> x;
  InputOf<Model, npe_internal::Var> u;
  for (int c = 0; c < n; ++c) x(c) = npe_internal::Var(x_probe(c));
  for (int c = 0; c < m; ++c) {
    u(c) = npe_internal::Var(u_probe(c), tape_.Push(-1, 0.0, -1, 0.0), &tape_);
  }
  x = DiscreteStep<Model, npe_internal::Var>(model_, x, u, problem_.dt, substeps_);
  // The first step starts from constants; later steps from recorded states: allow twice as many.
  const int per_step = std::max(tape_.size, 1);
  tape_.nodes.assign(static_cast<std::size_t>(2 * per_step * N + 1024), {});
  tape_.size = 0;
  tape_.full = false;
  adjoint_.assign(tape_.nodes.size(), 0.0);
  x_.resize(n, N + 1);
  x_node_.resize(n, N + 1);
  u_node_.resize(m, N);
  step_start_.resize(N);
}

template <DynamicsModel Model>
bool NpeNonlinearTest<Model>::Record(const Eigen::VectorXd& x0, const Eigen::VectorXd& u,
                                     const Eigen::VectorXd& state_multipliers, double delta,
                                     double* complementarity, double* primal, bool* finite) {
  using npe_internal::Var;
  constexpr int n = Model::kStateSize, m = Model::kInputSize;
  const int N = problem_.horizon;
  const int nb = problem_.num_bounded_states();
  tape_.size = 0;
  tape_.full = false;
  *finite = true;
  x_.col(0) = x0;
  x_node_.col(0).setConstant(-1);
  if (!x0.allFinite()) {
    *finite = false;
    return false;
  }
  StateOf<Model, Var> xk;
  InputOf<Model, Var> uk;
  for (int c = 0; c < n; ++c) xk(c) = Var(x0(c));
  for (int k = 0; k < N; ++k) {
    step_start_(k) = tape_.size;
    for (int c = 0; c < m; ++c) {
      uk(c) = Var(u(k * m + c), tape_.Push(-1, 0.0, -1, 0.0), &tape_);
      u_node_(c, k) = uk(c).i;
    }
    xk = DiscreteStep<Model, Var>(model_, xk, uk, problem_.dt, substeps_);
    if (tape_.full) return false;
    for (int c = 0; c < n; ++c) {
      x_(c, k + 1) = xk(c).v;
      x_node_(c, k + 1) = xk(c).i;
    }
    if (!x_.col(k + 1).allFinite()) {
      *finite = false;
      return false;
    }
    for (int s = 0; s < nb; ++s) {
      Bound(x_(problem_.bounded_states[s], k + 1), problem_.state_lower(s, k),
            problem_.state_upper(s, k), state_multipliers(k * nb + s), primal, complementarity);
    }
    if (*complementarity > delta) return false;
  }
  return true;
}

template <DynamicsModel Model>
double NpeNonlinearTest<Model>::Sweep(const Eigen::MatrixXd& reference,
                                      const Eigen::MatrixXd& input_reference,
                                      const Eigen::VectorXd& u,
                                      const Eigen::VectorXd& state_multipliers,
                                      const Eigen::VectorXd& input_multipliers, double epsilon) {
  constexpr int n = Model::kStateSize, m = Model::kInputSize;
  const int N = problem_.horizon;
  const int nb = problem_.num_bounded_states();
  double* adj = adjoint_.data();
  std::fill(adj, adj + tape_.size, 0.0);
  // Seeds: d L / d x_k = Q_k e_k + S' lambda_k.
  for (int k = 1; k <= N; ++k) {
    const Eigen::MatrixXd& Q = problem_.Q[static_cast<std::size_t>(k - 1)];
    for (int c = 0; c < n; ++c) {
      const double e = x_(c, k) - reference(c, k - 1);
      if (e == 0.0) continue;
      for (int r = 0; r < n; ++r) {
        const int node = x_node_(r, k);
        if (node >= 0) adj[node] += Q(r, c) * e;
      }
    }
    for (int s = 0; s < nb; ++s) {
      const int node = x_node_(problem_.bounded_states[s], k);
      if (node >= 0) adj[node] += state_multipliers((k - 1) * nb + s);
    }
  }
  const npe_internal::Tape::Node* nodes = tape_.nodes.data();
  double stationarity = 0.0;
  int i = tape_.size - 1;
  for (int k = N - 1; k >= 0; --k) {
    for (; i >= step_start_(k); --i) {
      const double a = adj[i];
      if (a == 0.0) continue;
      const npe_internal::Tape::Node& node = nodes[i];
      if (node.a >= 0) adj[node.a] += node.da * a;
      if (node.b >= 0) adj[node.b] += node.db * a;
    }
    // grad_{u_k} L = B_k' p_{k+1} + R_k (u_k - uref_k) + mu_k.
    const Eigen::MatrixXd& R = problem_.R[static_cast<std::size_t>(k)];
    Eigen::Matrix<double, m, 1> g;
    for (int c = 0; c < m; ++c) g(c) = adj[u_node_(c, k)];
    for (int c = 0; c < m; ++c) {
      const double du = u(k * m + c) - input_reference(c, k);
      if (du != 0.0) g += R.col(c) * du;
    }
    g += input_multipliers.template segment<m>(k * m);
    stationarity = std::max(stationarity, g.cwiseAbs().maxCoeff());
    if (stationarity > epsilon) return stationarity;
  }
  return stationarity;
}

template <DynamicsModel Model>
typename NpeNonlinearTest<Model>::Outcome NpeNonlinearTest<Model>::Accepts(
    const Eigen::VectorXd& x0, const Eigen::MatrixXd& reference,
    const Eigen::MatrixXd& input_reference, const Eigen::VectorXd& u,
    const Eigen::VectorXd& state_multipliers, const Eigen::VectorXd& input_multipliers,
    double epsilon, double delta) {
  constexpr int m = Model::kInputSize;
  const int N = problem_.horizon;
  EPC_ASSERT(u.size() == m * N && input_multipliers.size() == m * N);
  EPC_ASSERT(state_multipliers.size() == problem_.num_bounded_states() * N);
  double complementarity = 0.0, primal = 0.0;
  for (int j = 0; j < N; ++j) {
    for (int c = 0; c < m; ++c) {
      Bound(u(j * m + c), problem_.input_lower(c, j), problem_.input_upper(c, j),
            input_multipliers(j * m + c), &primal, &complementarity);
    }
  }
  if (complementarity > delta) return Outcome::kRejected;
  bool finite = true;
  if (!Record(x0, u, state_multipliers, delta, &complementarity, &primal, &finite)) {
    return tape_.full ? Outcome::kTapeFull : Outcome::kRejected;
  }
  const double stationarity =
      Sweep(reference, input_reference, u, state_multipliers, input_multipliers, epsilon);
  return stationarity <= epsilon && complementarity <= delta ? Outcome::kAccepted
                                                             : Outcome::kRejected;
}

template <DynamicsModel Model>
bool NpeNonlinearTest<Model>::Residuals(const Eigen::VectorXd& x0, const Eigen::MatrixXd& reference,
                                        const Eigen::MatrixXd& input_reference,
                                        const Eigen::VectorXd& u,
                                        const Eigen::VectorXd& state_multipliers,
                                        const Eigen::VectorXd& input_multipliers,
                                        NlpKktResiduals* out) {
  constexpr int m = Model::kInputSize;
  const int N = problem_.horizon;
  CheckSize(x0, Model::kStateSize, 1, "NpeNonlinearTest::Residuals x0");
  CheckSize(reference, Model::kStateSize, N, "NpeNonlinearTest::Residuals reference");
  CheckSize(input_reference, m, N, "NpeNonlinearTest::Residuals input_reference");
  CheckSize(u, m * N, 1, "NpeNonlinearTest::Residuals u");
  CheckSize(state_multipliers, problem_.num_bounded_states() * N, 1,
            "NpeNonlinearTest::Residuals state_multipliers");
  CheckSize(input_multipliers, m * N, 1, "NpeNonlinearTest::Residuals input_multipliers");
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double complementarity = 0.0, primal = 0.0;
  for (int j = 0; j < N; ++j) {
    for (int c = 0; c < m; ++c) {
      Bound(u(j * m + c), problem_.input_lower(c, j), problem_.input_upper(c, j),
            input_multipliers(j * m + c), &primal, &complementarity);
    }
  }
  bool finite = true;
  if (!Record(x0, u, state_multipliers, kInf, &complementarity, &primal, &finite)) {
    if (tape_.full) return false;
    *out = {kInf, kInf, kInf};
    return true;
  }
  out->stationarity =
      Sweep(reference, input_reference, u, state_multipliers, input_multipliers, kInf);
  out->primal = std::max(primal, 0.0);
  out->complementarity = complementarity;
  return true;
}

template class NpeNonlinearTest<Quadrotor>;

}  // namespace epc
