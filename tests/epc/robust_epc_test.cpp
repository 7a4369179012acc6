// Robust EPC (Ch. 5): the tube (5.3), (5.7), (5.8), (5.16) against independent computations, the
// stored laws against the robust QP (5.11), mu_0 (5.18), and allocation-free hits.

#include "epc/controllers/epc/robust/robust_epc.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>
#include <cmath>
#include <random>
#include <sstream>

#include "epc/controllers/epc/robust/chance_constraint_tube.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/qp/dense_qp_solver.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

// A planar double integrator [px, vx, py, vy] at 0.1 s, force inputs (mass 1): the shape of the
// translational loop of Sect. 5.2.2, with velocity and input limits.
struct Plant {
  MpcProblem problem;
  AffineModel model;
};

Plant DoubleIntegrator(int horizon) {
  const double dt = 0.1;
  Plant p;
  p.model.A = Eigen::MatrixXd::Identity(4, 4);
  p.model.B = Eigen::MatrixXd::Zero(4, 2);
  for (int a = 0; a < 2; ++a) {
    p.model.A(2 * a, 2 * a + 1) = dt;
    p.model.B(2 * a, a) = 0.5 * dt * dt;
    p.model.B(2 * a + 1, a) = dt;
  }
  p.model.c = Eigen::VectorXd::Zero(4);
  const Eigen::Vector4d q(10.0, 1.0, 10.0, 1.0);
  p.problem =
      MpcProblem::Uniform(horizon, dt, q.asDiagonal().toDenseMatrix(),
                          0.1 * Eigen::MatrixXd::Identity(2, 2), q.asDiagonal().toDenseMatrix());
  p.problem.state_size = 4;
  p.problem.input_size = 2;
  p.problem.SetStateBounds({1, 3}, Eigen::Vector2d(-1.0, -1.0), Eigen::Vector2d(1.0, 1.0));
  p.problem.SetInputBounds(Eigen::Vector2d(-2.0, -2.0), Eigen::Vector2d(2.0, 2.0));
  return p;
}

Eigen::MatrixXd RandomCovariance(std::mt19937& rng, int n, double scale) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd L(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) L(i, j) = g(rng);
  }
  return scale * (L * L.transpose() / n + 0.1 * Eigen::MatrixXd::Identity(n, n));
}

// The survival function of chi-square with an even number of degrees of freedom d, in closed
// form: P(X > x) = exp(-x/2) sum_{i < d/2} (x/2)^i / i!, inverted by bisection (independent of
// Boost.Math).
double EvenChiSquareQuantile(int d, double alpha) {
  const auto survival = [d](double x) {
    double term = 1.0, sum = 0.0;
    for (int i = 0; i < d / 2; ++i) {
      sum += term;
      term *= 0.5 * x / (i + 1);
    }
    return std::exp(-0.5 * x) * sum;
  };
  double lo = 0.0, hi = 1000.0;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (survival(mid) > alpha ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

TEST(ChanceConstraintTube, TheChiSquareQuantileMatchesAnIndependentComputation) {
  const Plant p = DoubleIntegrator(5);
  for (int d : {2, 4, 6, 8}) {
    for (double alpha : {0.1, 0.01, 0.001}) {
      TubeSettings t;
      t.alpha = alpha;
      t.chi_square_dof = d;
      const ChanceConstraintTube tube(p.problem, t);
      EXPECT_NEAR(tube.chi_square(), EvenChiSquareQuantile(d, alpha), 1e-9)
          << "d = " << d << ", alpha = " << alpha;
    }
  }
  // The thesis's default: d = n.
  TubeSettings t;
  const ChanceConstraintTube tube(p.problem, t);
  EXPECT_NEAR(tube.chi_square(), EvenChiSquareQuantile(4, 0.001), 1e-9);
}

TEST(ChanceConstraintTube, TheAncillaryGainIsTheUnconstrainedMpcsFeedbackOnTheState) {
  // (5.16): the unconstrained optimum u = -H^-1 h is affine in x0; its first block's derivative
  // with respect to x0 is the gain S_0 of the Riccati recursion.
  const Plant p = DoubleIntegrator(8);
  ChanceConstraintTube tube(p.problem, {});
  tube.SetModel(p.model.A, p.model.B);
  CondensedQpBuilder builder(p.problem);
  MpcStepData d;
  d.model = &p.model;
  d.x_nominal = Eigen::VectorXd::Zero(4);
  d.u_nominal = Eigen::VectorXd::Zero(2);
  d.reference = Eigen::MatrixXd::Zero(4, 8);
  d.x0 = Eigen::VectorXd::Zero(4);
  CondensedQp qp;
  builder.Build(d, &qp);
  const Eigen::LLT<Eigen::MatrixXd> llt(qp.H);
  Eigen::MatrixXd gain(2, 4);
  for (int i = 0; i < 4; ++i) {
    d.x0 = Eigen::VectorXd::Unit(4, i);
    builder.UpdateOffsets(d, &qp);
    gain.col(i) = (-llt.solve(qp.h)).head(2);
  }
  EXPECT_LT((gain - tube.gains().front()).cwiseAbs().maxCoeff(), 1e-9) << "MPC gain\n"
                                                                       << gain << "\nS_0\n"
                                                                       << tube.gains().front();
}

TEST(ChanceConstraintTube, BeliefPropagationEqualsTheMonteCarloCovarianceUnderTheAncillaryLaw) {
  // Without measurements, (5.3) with the ancillary gain is exactly the covariance of x_k - mu_k
  // for x_0 ~ N(mu_0, Sigma_0), w_k ~ N(0, W) and u_k = u_k^nom + S_k (x_k - mu_k).
  const int N = 6;
  const Plant p = DoubleIntegrator(N);
  TubeSettings t;
  t.process_noise_std = Eigen::Vector4d(0.01, 0.05, 0.02, 0.03);
  ChanceConstraintTube tube(p.problem, t);
  tube.SetModel(p.model.A, p.model.B);
  std::mt19937 rng(7);
  const Eigen::MatrixXd Sigma0 = RandomCovariance(rng, 4, 0.01);
  tube.Update(Sigma0, Eigen::MatrixXd(0, 4), Eigen::MatrixXd(0, 0));

  const int rollouts = 1000;
  std::normal_distribution<double> g(0.0, 1.0);
  const Eigen::MatrixXd L0 = Sigma0.llt().matrixL();
  std::vector<Eigen::MatrixXd> second(N + 1, Eigen::MatrixXd::Zero(4, 4));
  for (int r = 0; r < rollouts; ++r) {
    Eigen::Vector4d z;
    for (int i = 0; i < 4; ++i) z(i) = g(rng);
    Eigen::VectorXd e = L0 * z;  // x_0 - mu_0
    second[0] += e * e.transpose();
    for (int k = 0; k < N; ++k) {
      Eigen::VectorXd w(4);
      for (int i = 0; i < 4; ++i) w(i) = t.process_noise_std(i) * g(rng);
      e = p.model.A * e + p.model.B * (tube.gains()[k] * e) + w;
      second[k + 1] += e * e.transpose();
    }
  }
  for (int k = 1; k <= N; ++k) {
    const Eigen::MatrixXd empirical = second[k] / rollouts;
    const Eigen::MatrixXd& predicted = tube.covariances()[k];
    // Sampling error of a variance estimate: about sqrt(2 / rollouts) of the variance; of a
    // covariance entry: sqrt((s_ii s_jj + s_ij^2) / rollouts). Allow 4.5 standard errors.
    for (int i = 0; i < 4; ++i) {
      for (int j = 0; j < 4; ++j) {
        const double se = std::sqrt(
            (predicted(i, i) * predicted(j, j) + predicted(i, j) * predicted(i, j)) / rollouts);
        EXPECT_NEAR(empirical(i, j), predicted(i, j), 4.5 * se)
            << "step " << k << ", entry (" << i << ", " << j << ")";
      }
    }
  }
}

TEST(ChanceConstraintTube, TheMeasurementUpdateIsTheInformationFormPosterior) {
  // With a sensor, Sigma_{k+1} = P - P C' (C P C' + V)^-1 C P, which must equal the independent
  // information form (P^-1 + C' V^-1 C)^-1 of the Gaussian posterior.
  const int N = 5;
  const Plant p = DoubleIntegrator(N);
  TubeSettings t;
  t.process_noise_std = Eigen::Vector4d::Constant(0.02);
  ChanceConstraintTube tube(p.problem, t);
  tube.SetModel(p.model.A, p.model.B);
  std::mt19937 rng(3);
  const Eigen::MatrixXd Sigma0 = RandomCovariance(rng, 4, 0.002);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);
  C(0, 0) = C(1, 2) = 1.0;  // positions observed
  const Eigen::MatrixXd V = Eigen::Vector2d(0.03 * 0.03, 0.01 * 0.01).asDiagonal();
  tube.Update(Sigma0, C, V);
  Eigen::MatrixXd Sigma = Sigma0;
  const Eigen::MatrixXd W = t.process_noise_std.array().square().matrix().asDiagonal();
  for (int k = 0; k < N; ++k) {
    const Eigen::MatrixXd Acl = p.model.A + p.model.B * tube.gains()[k];
    const Eigen::MatrixXd P = Acl * Sigma * Acl.transpose() + W;
    Sigma = (P.inverse() + C.transpose() * V.inverse() * C).inverse();
    EXPECT_LT((Sigma - tube.covariances()[k + 1]).cwiseAbs().maxCoeff(),
              1e-12 + 1e-9 * Sigma.norm())
        << "step " << k + 1;
    // (5.7): the deltas of the bounded velocities.
    EXPECT_NEAR(tube.state_delta()(0, k), std::sqrt(tube.chi_square() * Sigma(1, 1)), 1e-12);
    EXPECT_NEAR(tube.state_delta()(1, k), std::sqrt(tube.chi_square() * Sigma(3, 3)), 1e-12);
  }
  // (5.8) at k = 0.
  const Eigen::MatrixXd SS = tube.gains()[0] * Sigma0 * tube.gains()[0].transpose();
  EXPECT_NEAR(tube.input_delta()(0, 0), std::sqrt(tube.chi_square() * SS(0, 0)), 1e-12);
  EXPECT_NEAR(tube.input_delta()(1, 0), std::sqrt(tube.chi_square() * SS(1, 1)), 1e-12);
  EXPECT_EQ(tube.saturated_rows(), 0);
}

TEST(ChanceConstraintTube, AReusedTubeIsNeverNarrowerAndAtMostOnePlusTauWider) {
  // reuse_tolerance tau: a kept tube's deltas lie between the exact ones and (1 + tau) times
  // them, for beliefs and sensor noises that drift up and down and change shape.
  const int N = 8;
  const Plant p = DoubleIntegrator(N);
  TubeSettings exact_settings;
  exact_settings.process_noise_std = Eigen::Vector4d::Constant(0.02);
  TubeSettings reuse_settings = exact_settings;
  const double tau = 0.05;
  reuse_settings.reuse_tolerance = tau;
  ChanceConstraintTube exact(p.problem, exact_settings), reused(p.problem, reuse_settings);
  exact.SetModel(p.model.A, p.model.B);
  reused.SetModel(p.model.A, p.model.B);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);
  C(0, 0) = C(1, 2) = 1.0;
  std::mt19937 rng(11);
  const Eigen::MatrixXd base = RandomCovariance(rng, 4, 0.05);
  const Eigen::MatrixXd shape = RandomCovariance(rng, 4, 0.05);
  int kept = 0;
  for (int step = 0; step < 400; ++step) {
    const double phase = 0.01 * step;
    const Eigen::MatrixXd Sigma0 =
        (1.0 + 0.5 * std::sin(phase)) * base + 0.3 * (1.0 + std::cos(1.7 * phase)) * shape;
    const Eigen::MatrixXd V =
        Eigen::Vector2d(0.04 * (1.2 + std::sin(0.5 * phase)), 0.01).asDiagonal();
    exact.Update(Sigma0, C, V);
    reused.Update(Sigma0, C, V);
    kept += reused.last_update_reused() ? 1 : 0;
    for (const auto& [e, r] : {std::pair{&exact.state_delta(), &reused.state_delta()},
                               std::pair{&exact.input_delta(), &reused.input_delta()}}) {
      for (Eigen::Index i = 0; i < e->size(); ++i) {
        const double de = e->data()[i], dr = r->data()[i];
        EXPECT_GE(dr, de * (1.0 - 1e-9)) << "step " << step << " entry " << i;
        EXPECT_LE(dr, (1.0 + tau) * de * (1.0 + 1e-9) + 1e-15) << "step " << step;
      }
    }
    EXPECT_EQ(reused.initial_state_delta(), exact.initial_state_delta());  // always exact
  }
  EXPECT_EQ(kept, reused.reused_updates());
  EXPECT_GT(kept, 200);  // the slow drift keeps most tubes
  EXPECT_LT(kept, 400);  // and the larger changes recompute
}

TEST(ChanceConstraintTube, ATubeIsNotReusedAcrossAModelSensorOrNoiseChange) {
  const Plant p = DoubleIntegrator(6);
  TubeSettings t;
  t.process_noise_std = Eigen::Vector4d::Constant(0.02);
  t.reuse_tolerance = 0.1;
  ChanceConstraintTube tube(p.problem, t);
  tube.SetModel(p.model.A, p.model.B);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);
  C(0, 0) = C(1, 2) = 1.0;
  const Eigen::MatrixXd V = 1e-3 * Eigen::MatrixXd::Identity(2, 2);
  const Eigen::MatrixXd Sigma = 1e-2 * Eigen::MatrixXd::Identity(4, 4);
  tube.Update(Sigma, C, V);
  EXPECT_FALSE(tube.last_update_reused());
  tube.Update(Sigma, C, V);
  EXPECT_TRUE(tube.last_update_reused());
  tube.Update(1.5 * Sigma, C, V);  // beyond (1 + tau): recomputed
  EXPECT_FALSE(tube.last_update_reused());
  tube.Update(1.5 * Sigma, C.topRows(1), V.topLeftCorner(1, 1));  // another sensor
  EXPECT_FALSE(tube.last_update_reused());
  tube.Update(1.5 * Sigma, C.topRows(1), V.topLeftCorner(1, 1));
  EXPECT_TRUE(tube.last_update_reused());
  tube.SetLearnedProcessVariance(Eigen::Vector4d::Constant(1e-4));  // another W
  tube.Update(1.5 * Sigma, C.topRows(1), V.topLeftCorner(1, 1));
  EXPECT_FALSE(tube.last_update_reused());
  Eigen::MatrixXd A = p.model.A;
  A(0, 1) *= 1.01;
  tube.SetModel(A, p.model.B);  // another model
  tube.Update(1.5 * Sigma, C.topRows(1), V.topLeftCorner(1, 1));
  EXPECT_FALSE(tube.last_update_reused());
  // A belief that grows in one direction only is not dominated.
  Eigen::MatrixXd rotated = 1.5 * Sigma;
  rotated(0, 1) = rotated(1, 0) = 0.014;
  tube.Update(rotated, C.topRows(1), V.topLeftCorner(1, 1));
  EXPECT_FALSE(tube.last_update_reused());
  // The estimate margin always recomputes.
  TubeSettings e = t;
  e.input_margin = InputMargin::kEstimate;
  ChanceConstraintTube estimate(p.problem, e);
  estimate.SetModel(p.model.A, p.model.B);
  estimate.Update(Sigma, C, V);
  estimate.Update(Sigma, C, V);
  EXPECT_FALSE(estimate.last_update_reused());
  EXPECT_EQ(estimate.reused_updates(), 0);
}

TEST(ChanceConstraintTube, AReuseToleranceOutsideZeroToOneIsRefused) {
  const Plant p = DoubleIntegrator(4);
  for (double bad : {-0.1, 1.0, std::nan("")}) {
    TubeSettings t;
    t.reuse_tolerance = bad;
    EXPECT_THROW(ChanceConstraintTube(p.problem, t), std::invalid_argument) << bad;
  }
}

TEST(ChanceConstraintTube, SetPropagationGrowsUntilTheTightenedSetIsEmpty) {
  // Fig. 5.12: the recursive Pontryagin difference adds the propagated uncertainty box every
  // step, delta_k = sum_{j <= k} |Phi_j| delta_0, while the belief tube with a sensor stays
  // bounded.
  const int N = 25;
  const Plant p = DoubleIntegrator(N);
  TubeSettings t;
  t.type = TubeType::kSetPropagation;
  ChanceConstraintTube set(p.problem, t);
  set.SetModel(p.model.A, p.model.B);
  const Eigen::MatrixXd Sigma0 = Eigen::Vector4d(1e-4, 4e-3, 1e-4, 4e-3).asDiagonal();
  set.Update(Sigma0, Eigen::MatrixXd(0, 4), Eigen::MatrixXd(0, 0));
  // Independent recursion.
  const double chi2 = set.chi_square();
  const Eigen::Vector4d box = (chi2 * Sigma0.diagonal()).cwiseSqrt();
  Eigen::MatrixXd Phi = Eigen::MatrixXd::Identity(4, 4);
  Eigen::Vector4d sum = box;
  int first_empty = 0;
  for (int k = 0; k < N; ++k) {
    Phi = (p.model.A + p.model.B * set.gains()[k]) * Phi;
    sum += Phi.cwiseAbs() * box;
    if (first_empty == 0 && (sum(1) >= 1.0 || sum(3) >= 1.0)) first_empty = k + 1;
    if (first_empty == 0) {
      EXPECT_NEAR(set.state_delta()(0, k), sum(1), 1e-12) << "step " << k + 1;
    }
  }
  ASSERT_GT(first_empty, 0) << "the test needs a set-propagation tube that empties";
  EXPECT_EQ(set.first_empty_step(), first_empty);
  EXPECT_GT(set.saturated_rows(), 0);

  ChanceConstraintTube belief(p.problem, {});
  belief.SetModel(p.model.A, p.model.B);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);
  C(0, 0) = C(1, 2) = 1.0;
  belief.Update(Sigma0, C, 1e-4 * Eigen::MatrixXd::Identity(2, 2));
  EXPECT_EQ(belief.first_empty_step(), 0);
  EXPECT_LT(belief.state_delta().maxCoeff(), 1.0);
}

TEST(ChanceConstraintTube, ANonFiniteCovarianceGivesTheWidestTube) {
  const Plant p = DoubleIntegrator(4);
  ChanceConstraintTube tube(p.problem, {});
  tube.SetModel(p.model.A, p.model.B);
  Eigen::MatrixXd bad = Eigen::MatrixXd::Identity(4, 4);
  bad(1, 1) = std::nan("");
  tube.Update(bad, Eigen::MatrixXd(0, 4), Eigen::MatrixXd(0, 0));
  EXPECT_TRUE(tube.state_delta().allFinite());
  EXPECT_DOUBLE_EQ(tube.state_delta().maxCoeff(), 1.0);  // half of [-1, 1]: the midpoint
  EXPECT_DOUBLE_EQ(tube.input_delta().maxCoeff(), 2.0);
}

TEST(ChanceConstraintTube, TheEstimateMarginIsTheCovarianceTheInnovationsGiveTheEstimate) {
  // InputMargin::kEstimate: E_0 = Sigma_0 on the bounded states, E_{k+1} = Acl E_k Acl' + K L K'
  // with the Kalman gain K = P C' L^-1 (written here in the gain form, the implementation uses
  // P C' L^-1 C P), and delta_u_k = sqrt(chi^2 diag(S_k E_k S_k')). The state deltas are (5.7)'s.
  const int N = 6;
  const Plant p = DoubleIntegrator(N);
  TubeSettings t;
  t.process_noise_std = Eigen::Vector4d(0.01, 0.05, 0.02, 0.03);
  TubeSettings te = t;
  te.input_margin = InputMargin::kEstimate;
  ChanceConstraintTube belief(p.problem, t), estimate(p.problem, te);
  belief.SetModel(p.model.A, p.model.B);
  estimate.SetModel(p.model.A, p.model.B);
  std::mt19937 rng(11);
  const Eigen::MatrixXd Sigma0 = RandomCovariance(rng, 4, 0.004);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);
  C(0, 0) = C(1, 2) = 1.0;
  const Eigen::MatrixXd V = Eigen::Vector2d(0.02 * 0.02, 0.05 * 0.05).asDiagonal();
  belief.Update(Sigma0, C, V);
  estimate.Update(Sigma0, C, V);
  EXPECT_EQ((belief.state_delta() - estimate.state_delta()).cwiseAbs().maxCoeff(), 0.0);

  const Eigen::MatrixXd W = t.process_noise_std.array().square().matrix().asDiagonal();
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(4, 4);
  for (int a : {1, 3}) {
    for (int b : {1, 3}) E(a, b) = Sigma0(a, b);
  }
  Eigen::MatrixXd Sigma = Sigma0;
  for (int k = 0; k < N; ++k) {
    const Eigen::MatrixXd& S = estimate.gains()[k];
    const Eigen::MatrixXd SES = S * E * S.transpose();
    for (int j = 0; j < 2; ++j) {
      EXPECT_NEAR(estimate.input_delta()(j, k), std::sqrt(estimate.chi_square() * SES(j, j)), 1e-12)
          << "step " << k << ", input " << j;
    }
    const Eigen::MatrixXd Acl = p.model.A + p.model.B * S;
    const Eigen::MatrixXd P = Acl * Sigma * Acl.transpose() + W;
    const Eigen::MatrixXd L = C * P * C.transpose() + V;
    const Eigen::MatrixXd K = P * C.transpose() * L.inverse();
    Sigma = P - K * L * K.transpose();
    E = Acl * E * Acl.transpose() + K * L * K.transpose();
  }
  // The estimate's deviation never exceeds the belief's covariance here: a smaller margin.
  EXPECT_LE(estimate.input_delta().maxCoeff(), belief.input_delta().maxCoeff());
}

TEST(ChanceConstraintTube, AnUnobservedDirectionConsumesTheInputOnlyUnderTheBeliefMargin) {
  // The ground robot's corridor (Sect. 5.2.1) in small: the x position is unmeasured and very
  // uncertain. (5.8) spends the whole input interval on a feedback the estimate cannot produce
  // (and says so); the estimate margin spends only what the y measurements add.
  const int N = 8;
  const Plant p = DoubleIntegrator(N);
  TubeSettings t;
  t.process_noise_std = Eigen::Vector4d::Constant(1e-3);
  TubeSettings te = t;
  te.input_margin = InputMargin::kEstimate;
  ChanceConstraintTube belief(p.problem, t), estimate(p.problem, te);
  belief.SetModel(p.model.A, p.model.B);
  estimate.SetModel(p.model.A, p.model.B);
  Eigen::MatrixXd Sigma0 = Eigen::Vector4d(4.0, 1e-4, 1e-4, 1e-4).asDiagonal();
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(1, 4);
  C(0, 2) = 1.0;  // only y is measured
  const Eigen::MatrixXd V = Eigen::MatrixXd::Constant(1, 1, 1e-4);
  belief.Update(Sigma0, C, V);
  estimate.Update(Sigma0, C, V);
  EXPECT_DOUBLE_EQ(belief.input_delta()(0, 0), 2.0) << "half of [-2, 2]: the midpoint";
  EXPECT_EQ(belief.emptied_first_inputs(), 1);
  EXPECT_LT(estimate.input_delta().row(0).maxCoeff(), 0.2);
  EXPECT_EQ(estimate.emptied_first_inputs(), 0);
  // Growing the unobserved variance a thousandfold changes nothing in the estimate margin.
  const Eigen::MatrixXd before = estimate.input_delta();
  Sigma0(0, 0) *= 1000.0;
  estimate.Update(Sigma0, C, V);
  EXPECT_LT((estimate.input_delta() - before).cwiseAbs().maxCoeff(), 1e-12);
}

std::unique_ptr<RobustEpc> MakeRobust(const Plant& p, bool learn, double process_std = 1e-3) {
  EpcSetup setup;
  setup.model_name = "double_integrator";
  setup.problem = p.problem;
  setup.model = p.model;
  setup.x_nominal = Eigen::VectorXd::Zero(4);
  setup.u_nominal = Eigen::VectorXd::Zero(2);
  EpcSettings e;
  e.learn = learn;
  e.worker.mode = WorkerMode::kDeterministic;
  e.max_table_size = 400;
  e.intermediate_horizon = 3;
  RobustEpcSettings r;
  r.tube.process_noise_std = Eigen::Vector4d::Constant(process_std);
  return std::make_unique<RobustEpc>(std::make_unique<Epc>(setup, e), r);
}

TEST(RobustEpc, AStoredLawEqualsTheRobustQpsSolution) {
  // 10,000 random (x, r, c~, Sigma): the command sequence of the stored law that hits equals the
  // solution of the tightened QP (5.11) solved from scratch, to 1e-8.
  const int N = 8;
  const Plant p = DoubleIntegrator(N);
  auto robust = MakeRobust(p, false);
  Epc& epc = robust->epc();
  CondensedQpBuilder builder(p.problem);
  DenseQpSolver solver;
  solver.Setup(p.problem.num_variables(), p.problem.num_state_rows());
  const ConstraintLayout layout{p.problem.num_state_rows(), p.problem.num_variables()};
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  ControllerInput in;
  in.reference = Eigen::MatrixXd::Zero(4, N);
  in.measurement_matrix = Eigen::MatrixXd::Zero(2, 4);
  in.measurement_matrix(0, 0) = in.measurement_matrix(1, 2) = 1.0;
  in.measurement_covariance = 1e-4 * Eigen::MatrixXd::Identity(2, 2);
  AffineModel model = p.model;
  MpcStepData d;
  d.model = &model;
  d.x_nominal = Eigen::VectorXd::Zero(4);
  d.u_nominal = Eigen::VectorXd::Zero(2);
  CondensedQp qp;
  std::vector<int> rows;
  int compared = 0, inserted = 0, max_active = 0;
  double worst = 0.0;
  for (int draw = 0; draw < 10000; ++draw) {
    in.covariance = RandomCovariance(rng, 4, 1e-3 * (1.0 + 4.0 * (uni(rng) + 1.0)));
    in.x = Eigen::Vector4d(uni(rng), 0.5 * uni(rng), uni(rng), 0.5 * uni(rng));
    const Eigen::Vector4d target(2.0 * uni(rng), 0.0, 2.0 * uni(rng), 0.0);
    in.reference = target.replicate(1, N);
    model.c = 0.02 * Eigen::Vector4d(uni(rng), uni(rng), uni(rng), uni(rng));
    epc.SetOffset(model.c, Eigen::VectorXd());
    in.time = draw;
    robust->Compute(in);
    // The robust QP from scratch: the condensed QP about mu_0 with the tube's deltas.
    d.x0 = robust->initial_mean();
    d.reference = in.reference;
    builder.Build(d, &qp);
    const Eigen::MatrixXd& dx = robust->tube().state_delta();
    const Eigen::MatrixXd& du = robust->tube().input_delta();
    for (int k = 0; k < N; ++k) {
      for (int s = 0; s < 2; ++s) {
        qp.state_lower(k * 2 + s) += dx(s, k);
        qp.state_upper(k * 2 + s) -= dx(s, k);
      }
      qp.input_lower.segment(k * 2, 2) += du.col(k);
      qp.input_upper.segment(k * 2, 2) -= du.col(k);
    }
    ASSERT_TRUE(solver.SetHessian(qp.H));
    const QpResult& r =
        solver.Solve(qp.h, qp.SB, qp.state_lower, qp.state_upper, qp.input_lower, qp.input_upper);
    if (r.status != QpStatus::kSolved) continue;  // an infeasible draw has nothing to compare
    if (!epc.last_step().hit) {
      ToOneSidedRows(r.active_set, layout, &rows);
      epc.InsertActiveSet(rows, draw);
      ++inserted;
      robust->Compute(in);
      ASSERT_TRUE(epc.last_step().hit) << "draw " << draw << ": the inserted law must hit";
    }
    max_active = std::max(max_active, static_cast<int>(r.active_set.size()));
    const double err = (epc.last_solution() - r.z).cwiseAbs().maxCoeff();
    worst = std::max(worst, err);
    EXPECT_LT(err, 1e-8) << "draw " << draw;
    ++compared;
  }
  EXPECT_GT(compared, 9000);
  EXPECT_GT(inserted, 5) << "the draws must exercise several active sets";
  EXPECT_GE(max_active, 2);
  std::ostringstream summary;
  summary << compared << " compared, " << inserted << " laws inserted, worst " << worst;
  RecordProperty("summary", summary.str());
}

TEST(RobustEpc, TheInitialMeanIsTheProjectionOntoTheTightenedSet) {
  const Plant p = DoubleIntegrator(6);
  auto robust = MakeRobust(p, true);
  ControllerInput in;
  in.reference = Eigen::MatrixXd::Zero(4, 6);
  in.covariance = Eigen::Vector4d(1e-4, 0.01, 1e-4, 0.0025).asDiagonal();
  const double chi2 = robust->tube().chi_square();
  const double d1 = std::sqrt(chi2 * 0.01), d3 = std::sqrt(chi2 * 0.0025);
  ASSERT_LT(d1, 1.0);

  // Inside the tightened set: mu_0 = x_0, no ancillary term.
  in.x = Eigen::Vector4d(0.3, 0.0, -0.2, 0.1);
  robust->Compute(in);
  EXPECT_FALSE(robust->last_step().projected);
  EXPECT_EQ(robust->initial_mean(), in.x);

  // In X_0 but outside the tightened set: the bounded components are clamped (5.18).
  in.x = Eigen::Vector4d(0.3, 0.95, -0.2, -0.99);
  in.time = 1.0;
  const ControllerOutput& o = robust->Compute(in);
  EXPECT_TRUE(robust->last_step().projected);
  EXPECT_FALSE(robust->last_step().outside_nominal);
  const Eigen::Vector4d expected(0.3, 1.0 - d1, -0.2, -1.0 + d3);
  EXPECT_LT((robust->initial_mean() - expected).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_TRUE(o.u.allFinite());

  // Outside X_0: the intermediate controller recovers from the state itself.
  in.x = Eigen::Vector4d(0.3, 1.2, -0.2, 0.0);
  in.time = 2.0;
  const ControllerOutput& o2 = robust->Compute(in);
  EXPECT_TRUE(robust->last_step().outside_nominal);
  EXPECT_EQ(robust->initial_mean(), in.x);
  EXPECT_EQ(o2.status, ControllerStatus::kIntermediate);
  EXPECT_LE(o2.u.cwiseAbs().maxCoeff(), 2.0);
  EXPECT_EQ(robust->outside_nominal_steps(), 1);
}

TEST(RobustEpc, TheTubeTightensTheCommandsAwayFromTheLimits) {
  // The same state and reference: with a wide covariance the planned velocities stay further
  // from the limit than with a narrow one, and plain EPC (no covariance) plans on the limit.
  const int N = 8;
  const Plant p = DoubleIntegrator(N);
  ControllerInput in;
  in.x = Eigen::Vector4d(0.0, 0.0, 0.0, 0.0);
  in.reference = Eigen::Vector4d(5.0, 0.0, 0.0, 0.0).replicate(1, N);
  double peak[3];
  int i = 0;
  for (double variance : {0.0, 1e-3, 1e-2}) {
    auto robust = MakeRobust(p, true, 0.0);
    in.covariance = variance * Eigen::MatrixXd::Identity(4, 4);
    for (int k = 0; k < 3; ++k) {  // a miss, then the learned law
      in.time = k;
      robust->Compute(in);
      robust->epc().WaitForWorker();
    }
    ASSERT_TRUE(robust->epc().last_step().hit) << "variance " << variance;
    // Predicted vx over the horizon from the stored solution.
    Eigen::Vector4d x = in.x;
    double vmax = 0.0;
    const Eigen::VectorXd& u = robust->epc().last_solution();
    for (int k = 0; k < N; ++k) {
      x = p.model.A * x + p.model.B * u.segment(2 * k, 2);
      vmax = std::max(vmax, x(1));
    }
    peak[i++] = vmax;
  }
  EXPECT_NEAR(peak[0], 1.0, 1e-6) << "without uncertainty the limit binds";
  EXPECT_LT(peak[1], peak[0] - 1e-3);
  EXPECT_LT(peak[2], peak[1] - 1e-3);
}

TEST(RobustEpc, ATubeThatConsumesTheInputBoxSaysSo) {
  // A double integrator with |u| <= 1, |v| <= 1 and covariance 1e-3 I: (5.8) takes the whole
  // input interval and the command is the box's midpoint at every step. That is reported per
  // step and counted, not returned silently as an ordinary command.
  const int N = 8;
  Plant p = DoubleIntegrator(N);
  p.problem.SetInputBounds(Eigen::Vector2d(-1.0, -1.0), Eigen::Vector2d(1.0, 1.0));
  auto robust = MakeRobust(p, true);
  ControllerInput in;
  in.x = Eigen::Vector4d(0.0, 0.0, 0.0, 0.0);
  in.reference = Eigen::Vector4d(2.0, 0.0, 1.0, 0.0).replicate(1, N);
  in.covariance = 1e-3 * Eigen::MatrixXd::Identity(4, 4);
  for (int k = 0; k < 4; ++k) {
    in.time = k;
    const ControllerOutput& out = robust->Compute(in);
    robust->epc().WaitForWorker();
    EXPECT_LT(out.u.cwiseAbs().maxCoeff(), 1e-9) << "step " << k;
    EXPECT_EQ(robust->last_step().emptied_inputs, 2) << "step " << k;
  }
  EXPECT_EQ(robust->input_emptied_steps(), 4);
  // A narrow belief leaves the command its room and reports nothing.
  auto narrow = MakeRobust(p, true);
  in.covariance = 1e-7 * Eigen::MatrixXd::Identity(4, 4);
  const ControllerOutput& out = narrow->Compute(in);
  EXPECT_GT(out.u.cwiseAbs().maxCoeff(), 0.1);
  EXPECT_EQ(narrow->last_step().emptied_inputs, 0);
  EXPECT_EQ(narrow->input_emptied_steps(), 0);
}

TEST(RobustEpc, RobustMpcSolvesTheSoftQpEveryStep) {
  const Plant p = DoubleIntegrator(6);
  EpcSetup setup{"double_integrator", p.problem, p.model, Eigen::VectorXd::Zero(4),
                 Eigen::VectorXd::Zero(2)};
  EpcSettings e;
  e.learn = false;
  e.intermediate_horizon = 6;
  e.worker.mode = WorkerMode::kDeterministic;
  RobustEpcSettings r;
  r.online = true;
  RobustEpc mpc(std::make_unique<Epc>(setup, e), r);
  EXPECT_EQ(mpc.name(), "robust_mpc");
  ControllerInput in;
  in.x = Eigen::Vector4d(0.0, 0.0, 0.0, 0.0);
  in.reference = Eigen::Vector4d(1.0, 0.0, 0.0, 0.0).replicate(1, 6);
  in.covariance = 1e-3 * Eigen::MatrixXd::Identity(4, 4);
  for (int k = 0; k < 5; ++k) {
    in.time = k;
    const ControllerOutput& o = mpc.Compute(in);
    EXPECT_EQ(o.status, ControllerStatus::kOk);
    EXPECT_FALSE(mpc.epc().last_step().hit);
    EXPECT_EQ(mpc.epc().last_step().intermediate_status, QpStatus::kSolved);
    EXPECT_GT(o.u(0), 0.0);
  }
  EXPECT_EQ(mpc.epc().database().size(), 0);
}

TEST(RobustEpcNoMalloc, HitStepsDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  const int N = 10;
  const Plant p = DoubleIntegrator(N);
  auto robust = MakeRobust(p, true);
  ControllerInput in;
  in.x = Eigen::Vector4d::Zero();
  in.reference = Eigen::Vector4d(3.0, 0.0, 1.0, 0.0).replicate(1, N);
  in.covariance = 1e-3 * Eigen::MatrixXd::Identity(4, 4);
  in.measurement_matrix = Eigen::MatrixXd::Zero(2, 4);
  in.measurement_matrix(0, 0) = in.measurement_matrix(1, 2) = 1.0;
  in.measurement_covariance = 1e-4 * Eigen::MatrixXd::Identity(2, 2);
  const auto step = [&](const ControllerOutput& o) { in.x = p.model.A * in.x + p.model.B * o.u; };
  for (int pass = 0; pass < 3; ++pass) {  // learn the loop
    in.x.setZero();
    for (int k = 0; k < 150; ++k) {
      in.time = pass * 150 + k;
      in.covariance(1, 1) = 1e-3 * (1.0 + 0.5 * std::sin(0.1 * k));  // a changing tube
      step(robust->Compute(in));
      robust->epc().WaitForWorker();
    }
  }
  in.x.setZero();
  long hits = 0, allocating = 0;
  for (int k = 0; k < 150; ++k) {
    in.time = 450 + k;
    in.covariance(1, 1) = 1e-3 * (1.0 + 0.5 * std::sin(0.1 * k));
    long count = 0;
    bool hit = false;
    {
      testing::AllocationCounter counter;
      const ControllerOutput& o = robust->Compute(in);
      hit = robust->epc().last_step().hit;
      count = counter.Stop();
      step(o);
    }
    robust->epc().WaitForWorker();
    if (hit) {
      ++hits;
      if (count != 0) ++allocating;
    }
  }
  EXPECT_GT(hits, 100);
  EXPECT_EQ(allocating, 0) << "of " << hits << " hit steps";
}

}  // namespace
}  // namespace epc

namespace epc {
namespace {

TEST(RobustEpcNoMalloc, TheTubeIsRecomputedWithoutAllocation) {
  // A relinearized loop recomputes the gains (5.16) and the tube (5.3) every step.
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  const Plant p = DoubleIntegrator(10);
  for (InputMargin margin : {InputMargin::kBelief, InputMargin::kEstimate}) {
    TubeSettings t;
    t.process_noise_std = Eigen::Vector4d::Constant(1e-3);
    t.input_margin = margin;
    ChanceConstraintTube tube(p.problem, t);
    Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);
    C(0, 0) = C(1, 2) = 1.0;
    const Eigen::MatrixXd V = 1e-4 * Eigen::MatrixXd::Identity(2, 2);
    Eigen::MatrixXd Sigma = 1e-3 * Eigen::MatrixXd::Identity(4, 4);
    Eigen::MatrixXd A = p.model.A;
    tube.SetModel(A, p.model.B);
    tube.Update(Sigma, C, V);  // sizes the sensor's workspaces
    long count = 0;
    {
      testing::AllocationCounter counter;
      for (int k = 0; k < 20; ++k) {
        A(0, 1) = 0.1 + 1e-4 * k;
        Sigma(1, 1) = 1e-3 * (1.0 + 0.01 * k);
        tube.SetModel(A, p.model.B);
        tube.Update(Sigma, C, V);
      }
      count = counter.Stop();
    }
    EXPECT_EQ(count, 0) << ToString(margin);
    EXPECT_TRUE(tube.state_delta().allFinite());
    EXPECT_TRUE(tube.input_delta().allFinite());
  }
}

TEST(RobustEpcNoMalloc, TheReuseTestsDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  const Plant p = DoubleIntegrator(10);
  TubeSettings t;
  t.process_noise_std = Eigen::Vector4d::Constant(1e-3);
  t.reuse_tolerance = 0.02;
  ChanceConstraintTube tube(p.problem, t);
  tube.SetModel(p.model.A, p.model.B);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2, 4);
  C(0, 0) = C(1, 2) = 1.0;
  const Eigen::MatrixXd V = 1e-4 * Eigen::MatrixXd::Identity(2, 2);
  Eigen::MatrixXd Sigma = 1e-3 * Eigen::MatrixXd::Identity(4, 4);
  tube.Update(Sigma, C, V);  // sizes the workspaces
  tube.Update(Sigma, C, V);
  long count = 0;
  {
    testing::AllocationCounter counter;
    for (int k = 0; k < 40; ++k) {
      Sigma(1, 1) = 1e-3 * (1.0 + 0.005 * k);  // kept, then recomputed every few steps
      tube.Update(Sigma, C, V);
    }
    count = counter.Stop();
  }
  EXPECT_EQ(count, 0);
  EXPECT_GT(tube.reused_updates(), 10);
  EXPECT_LT(tube.reused_updates(), 41);
}

}  // namespace
}  // namespace epc
