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
                                          const Eigen::VectorXd& u_probe,
                                          NpeDifferentiation differentiation)
    : model_(std::move(model)),
      problem_(std::move(problem)),
      substeps_(substeps),
      use_adjoint_(kHasAdjoint && differentiation == NpeDifferentiation::kModelAdjoint),
      adjoint_(model_) {
  using npe_internal::Var;
  constexpr int n = Model::kStateSize, m = Model::kInputSize;
  EPC_CHECK(problem_.state_size == n && problem_.input_size == m,
            "NpeNonlinearTest: problem sizes ("
                << problem_.state_size << ", " << problem_.input_size
                << ") differ from the model's (" << n << ", " << m << ")");
  EPC_CHECK(substeps_ >= 1, "NpeNonlinearTest: substeps must be >= 1, got " << substeps_);
  CheckSize(x_probe, n, 1, "NpeNonlinearTest x_probe");
  CheckSize(u_probe, m, 1, "NpeNonlinearTest u_probe");
  const int N = problem_.horizon;
  const int segments = 4 * N * substeps_;
  x_.resize(n, N + 1);
  if (use_adjoint_) {
    points_.resize(static_cast<std::size_t>(segments));
    return;
  }
  // One evaluation of f at the probe on a generous tape gives the nodes per evaluation.
  tape_.Reset(1 << 16);
  StateOf<Model, Var> z;
  InputOf<Model, Var> uv;
  for (int c = 0; c < m; ++c) uv(c) = Var(u_probe(c), tape_.Leaf(), &tape_);
  for (int c = 0; c < n; ++c) z(c) = Var(x_probe(c), tape_.Leaf(), &tape_);
  const StateOf<Model, Var> k = model_.template Derivative<Var>(z, uv);
  (void)k;
  // Twice the probe's count per evaluation, for models whose operation count depends on the data.
  tape_.Reset(2 * tape_.size * segments + m * N + 1024);
  adjoint_bar_.assign(tape_.nodes.size() + npe_internal::Tape::kSinks, 0.0);  // + the sinks
  out_node_.resize(n, segments);
  out_scale_.resize(n, segments);
  segment_start_.resize(segments);
  segment_end_.resize(segments);
  step_start_.resize(N);
}

template <DynamicsModel Model>
StateOf<Model> NpeNonlinearTest<Model>::EvaluateStage(int segment, const StateOf<Model>& z,
                                                      const Eigen::VectorXd& u, int k,
                                                      InputOf<Model, npe_internal::Var>* u_var) {
  using npe_internal::Var;
  constexpr int n = Model::kStateSize, m = Model::kInputSize;
  if constexpr (kHasAdjoint) {
    if (use_adjoint_) {
      return adjoint_.Evaluate(z, u.template segment<m>(k * m),
                               &points_[static_cast<std::size_t>(segment)]);
    }
  }
  // The evaluation of f recorded from fresh leaves z.
  StateOf<Model, Var> zv;
  segment_start_(segment) = tape_.size;
  for (int c = 0; c < n; ++c) zv(c) = Var(z(c), tape_.Leaf(), &tape_);
  const StateOf<Model, Var> f = model_.template Derivative<Var>(zv, *u_var);
  segment_end_(segment) = tape_.size;
  StateOf<Model> value;
  for (int c = 0; c < n; ++c) {
    value(c) = f(c).v;
    out_node_(c, segment) = f(c).t != nullptr ? f(c).i : -1;
    out_scale_(c, segment) = f(c).s;
  }
  return value;
}

template <DynamicsModel Model>
bool NpeNonlinearTest<Model>::Record(const Eigen::VectorXd& x0, const Eigen::VectorXd& u,
                                     const Eigen::VectorXd& state_multipliers, double delta,
                                     double* complementarity, double* primal, bool* finite) {
  using npe_internal::Var;
  using State = StateOf<Model>;
  constexpr int m = Model::kInputSize;
  const int N = problem_.horizon;
  const int nb = problem_.num_bounded_states();
  const double h = problem_.dt / substeps_;
  tape_.Clear();
  *finite = true;
  x_.col(0) = x0;
  if (!x0.allFinite()) {
    *finite = false;
    return false;
  }
  State x = x0;
  State kv[4];
  InputOf<Model, Var> uv;
  int segment = 0;
  for (int k = 0; k < N; ++k) {
    if (!use_adjoint_) {
      step_start_(k) = tape_.size;
      for (int c = 0; c < m; ++c) uv(c) = Var(u(k * m + c), tape_.Leaf(), &tape_);
    }
    for (int sub = 0; sub < substeps_; ++sub) {
      // Rk4Step's stages.
      for (int stage = 0; stage < 4; ++stage, ++segment) {
        State zv;
        if (stage == 0) {
          zv = x;
        } else if (stage < 3) {
          zv = x + (0.5 * h) * kv[stage - 1];
        } else {
          zv = x + h * kv[2];
        }
        kv[stage] = EvaluateStage(segment, zv, u, k, &uv);
      }
      if (tape_.full) return false;
      x = x + (h / 6.0) * (kv[0] + 2.0 * kv[1] + 2.0 * kv[2] + kv[3]);
    }
    x_.col(k + 1) = x;
    if (!x.allFinite()) {
      *finite = false;
      return false;
    }
    for (int s = 0; s < nb; ++s) {
      Bound(x(problem_.bounded_states[s]), problem_.state_lower(s, k), problem_.state_upper(s, k),
            state_multipliers(k * nb + s), primal, complementarity);
    }
    if (*complementarity > delta) return false;
  }
  return true;
}

template <DynamicsModel Model>
void NpeNonlinearTest<Model>::SweepStage(int segment, const StateOf<Model>& out_bar,
                                         StateOf<Model>* z_bar, InputOf<Model>* u_bar) {
  constexpr int n = Model::kStateSize;
  if constexpr (kHasAdjoint) {
    if (use_adjoint_) {
      InputOf<Model> stage_u_bar;
      adjoint_.Apply(points_[static_cast<std::size_t>(segment)], out_bar, z_bar, &stage_u_bar);
      *u_bar += stage_u_bar;
      return;
    }
  }
  double* adj = adjoint_bar_.data();
  const npe_internal::Tape::Node* nodes = tape_.nodes.data();
  const int begin = segment_start_(segment), end = segment_end_(segment);
  std::fill(adj + begin, adj + end, 0.0);
  for (int c = 0; c < n; ++c) {
    const int node = out_node_(c, segment);
    if (node >= 0) adj[node] += out_scale_(c, segment) * out_bar(c);
  }
  for (int i = end - 1; i >= begin + n; --i) {  // the n leaves z have no parents
    const double a = adj[i];
    const npe_internal::Tape::Node& nd = nodes[i];
    adj[nd.a] += nd.da * a;
    adj[nd.b] += nd.db * a;
  }
  for (int c = 0; c < n; ++c) (*z_bar)(c) = adj[begin + c];
}

template <DynamicsModel Model>
double NpeNonlinearTest<Model>::Sweep(const Eigen::MatrixXd& reference,
                                      const Eigen::MatrixXd& input_reference,
                                      const Eigen::VectorXd& u,
                                      const Eigen::VectorXd& state_multipliers,
                                      const Eigen::VectorXd& input_multipliers, double epsilon) {
  using State = StateOf<Model>;
  constexpr int n = Model::kStateSize, m = Model::kInputSize;
  const int N = problem_.horizon;
  const int nb = problem_.num_bounded_states();
  const double h = problem_.dt / substeps_;
  // p_k = Q_k e_k + S' lambda_k (+ A_k' p_{k+1} from the sweep).
  State p = State::Zero();
  auto add_seeds = [&](int k) {
    const State e = x_.col(k) - reference.col(k - 1);
    p.noalias() += Eigen::Map<const Eigen::Matrix<double, n, n>>(
                       problem_.Q[static_cast<std::size_t>(k - 1)].data()) *
                   e;
    for (int s = 0; s < nb; ++s)
      p(problem_.bounded_states[s]) += state_multipliers((k - 1) * nb + s);
  };
  add_seeds(N);
  double stationarity = 0.0;
  for (int k = N - 1; k >= 0; --k) {
    // The adjoint of u_k: summed in u_bar (model adjoint) or on its tape leaves.
    Eigen::Matrix<double, m, 1> u_bar = Eigen::Matrix<double, m, 1>::Zero();
    if (!use_adjoint_) {
      std::fill(adjoint_bar_.begin() + step_start_(k), adjoint_bar_.begin() + step_start_(k) + m,
                0.0);
    }
    for (int sub = substeps_ - 1; sub >= 0; --sub) {
      const int s0 = (k * substeps_ + sub) * 4;
      State k_bar[4];
      k_bar[0] = (h / 6.0) * p;
      k_bar[1] = (h / 3.0) * p;
      k_bar[2] = k_bar[1];
      k_bar[3] = k_bar[0];
      State z_bar;
      SweepStage(s0 + 3, k_bar[3], &z_bar, &u_bar);
      p += z_bar;
      k_bar[2] += h * z_bar;
      SweepStage(s0 + 2, k_bar[2], &z_bar, &u_bar);
      p += z_bar;
      k_bar[1] += (0.5 * h) * z_bar;
      SweepStage(s0 + 1, k_bar[1], &z_bar, &u_bar);
      p += z_bar;
      k_bar[0] += (0.5 * h) * z_bar;
      SweepStage(s0, k_bar[0], &z_bar, &u_bar);
      p += z_bar;
    }
    // grad_{u_k} L = B_k' p_{k+1} + R_k (u_k - uref_k) + mu_k.
    Eigen::Matrix<double, m, 1> g = u_bar;
    if (!use_adjoint_) {
      for (int c = 0; c < m; ++c) g(c) = adjoint_bar_[static_cast<std::size_t>(step_start_(k) + c)];
    }
    const Eigen::Matrix<double, m, 1> du = u.template segment<m>(k * m) - input_reference.col(k);
    g.noalias() += Eigen::Map<const Eigen::Matrix<double, m, m>>(
                       problem_.R[static_cast<std::size_t>(k)].data()) *
                   du;
    g += input_multipliers.template segment<m>(k * m);
    stationarity = std::max(stationarity, g.cwiseAbs().maxCoeff());
    if (stationarity > epsilon) return stationarity;
    if (k >= 1) add_seeds(k);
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
