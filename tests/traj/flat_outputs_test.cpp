// Flat-output maps: the reference inputs drive the models along the reference states.
#define EIGEN_RUNTIME_NO_MALLOC  // every file of this test binary defines it (one Eigen ODR)
#include "epc/traj/flat_outputs.hpp"

#include <gtest/gtest.h>

#include <numbers>

#include "epc/sim/cascade.hpp"
#include "epc/traj/shapes.hpp"
#include "testing/matchers.hpp"

namespace epc {
namespace {

// Classical RK4 of x' = f(x, t) (the input varies within the step) from t0 to t1.
template <class V, class F>
V Integrate(const F& f, V x, double t0, double t1, double h) {
  const int n = static_cast<int>(std::lround((t1 - t0) / h));
  h = (t1 - t0) / n;
  for (int i = 0; i < n; ++i) {
    const double t = t0 + i * h;
    const V k1 = f(x, t), k2 = f((x + 0.5 * h * k1).eval(), t + 0.5 * h);
    const V k3 = f((x + 0.5 * h * k2).eval(), t + 0.5 * h), k4 = f((x + h * k3).eval(), t + h);
    x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return x;
}

// A spline with turning yaw, so every term of the map is exercised.
MinimumSnapSpline TwistingTrajectory() {
  Eigen::Matrix3Xd W(3, 4);
  W << 0.0, 1.5, 0.5, -1.0,  //
      0.0, 0.5, 1.5, 0.0,    //
      1.0, 1.6, 1.0, 1.3;
  return MinimumSnapSpline(W, Eigen::Vector4d(0.0, 1.0, 2.5, 1.5), Eigen::Vector3d(1.2, 1.0, 1.4));
}

TEST(FlatToQuadrotor, HoverAtRest) {
  const QuadrotorParameters p;
  FlatState flat;
  flat.position = Eigen::Vector3d(1, 2, 3);
  flat.yaw = 0.4;
  const QuadrotorReference ref = FlatToQuadrotor(flat, p);
  EXPECT_NEAR(ref.input(0), p.HoverThrust(), 1e-12);
  EXPECT_LE(ref.input.tail<3>().norm(), 1e-15);
  EXPECT_NEAR(ref.state(8), 0.4, 1e-15);
  EXPECT_LE(ref.state.segment<2>(6).norm(), 1e-15);
  flat.acceleration = Eigen::Vector3d(0, 0, -p.gravity);
  EXPECT_THROW(FlatToQuadrotor(flat, p), std::invalid_argument);
}

TEST(FlatToQuadrotor, ReferenceStateSatisfiesTheModelWithTheReferenceInput) {
  const QuadrotorParameters p;
  const Quadrotor model(p);
  const MinimumSnapSpline traj = TwistingTrajectory();
  const double h = 1e-5;
  for (int k = 1; k < 100; ++k) {
    const double t = traj.duration() * k / 100;
    const QuadrotorReference r = FlatToQuadrotor(traj.Evaluate(t), p);
    const Quadrotor::State fd = (FlatToQuadrotor(traj.Evaluate(t + h), p).state -
                                 FlatToQuadrotor(traj.Evaluate(t - h), p).state) /
                                (2 * h);
    const Quadrotor::State f = model.Derivative<double>(r.state, r.input);
    EXPECT_TRUE(testing::MatrixNear(f, fd, 1e-5, 1e-5)) << "t = " << t;
    // The cascade's force-to-attitude map agrees with the flatness map.
    const AttitudeSetpoint sp = ForceToAttitude(r.force_world, r.state(8), p, 1.5);
    EXPECT_TRUE(testing::MatrixNear(sp.attitude, r.state.segment<3>(6), 1e-12));
    EXPECT_NEAR(sp.thrust, r.input(0), 1e-12);
  }
}

TEST(FlatToQuadrotor, RoundTripFeedingTheReferenceInputsReproducesTheReference) {
  const QuadrotorParameters p = QuadrotorParameters::Crazyflie();
  const Quadrotor model(p);
  const MinimumSnapSpline traj = TwistingTrajectory();
  const auto rhs = [&](const Quadrotor::State& x, double t) -> Quadrotor::State {
    return model.Derivative<double>(x, FlatToQuadrotor(traj.Evaluate(t), p).input);
  };
  const Quadrotor::State end = Integrate<Quadrotor::State>(
      rhs, FlatToQuadrotor(traj.Evaluate(0.0), p).state, 0.0, traj.duration(), 1e-3);
  EXPECT_TRUE(
      testing::MatrixNear(end, FlatToQuadrotor(traj.Evaluate(traj.duration()), p).state, 1e-7));
}

TEST(FlatToAttitude, ReferenceStateSatisfiesTheAttitudeModelWithTheReferenceTorque) {
  // Roll, pitch and yaw of a twisting spline (scaled to attitude-sized angles) as flat outputs.
  const QuadrotorParameters p;
  const QuadrotorAttitude model(p);
  const MinimumSnapSpline traj = TwistingTrajectory();
  const auto angles = [&](double t) {
    FlatState f = traj.Evaluate(t);
    f.position *= 0.3;
    f.velocity *= 0.3;
    f.acceleration *= 0.3;
    return f;
  };
  const double h = 1e-5;
  for (int k = 1; k < 100; ++k) {
    const double t = traj.duration() * k / 100;
    const AttitudeReference r = FlatToAttitude(angles(t), p);
    EXPECT_TRUE(testing::MatrixNear(r.state.head<3>(), angles(t).position, 0.0));
    const QuadrotorAttitude::State fd =
        (FlatToAttitude(angles(t + h), p).state - FlatToAttitude(angles(t - h), p).state) / (2 * h);
    EXPECT_TRUE(testing::MatrixNear(model.Derivative<double>(r.state, r.input), fd, 1e-5, 1e-5))
        << "t = " << t;
  }
}

TEST(FlatToSkidSteer, RoundTripOnAHorizontalCircle) {
  const SkidSteerParameters p;
  const SkidSteer model(p);
  const EllipticalTrajectory circle(EllipticalTrajectory::HorizontalCircle(2.0, 0.8, 1.0, 0.0));
  const double t0 = 0.5, t1 = circle.duration() - 0.5;
  const auto rhs = [&](const SkidSteer::State& x, double t) -> SkidSteer::State {
    return model.Derivative<double>(x, FlatToSkidSteer(circle.Evaluate(t), p).input);
  };
  SkidSteer::State got =
      Integrate<SkidSteer::State>(rhs, FlatToSkidSteer(circle.Evaluate(t0), p).state, t0, t1, 1e-3);
  SkidSteer::State expected = FlatToSkidSteer(circle.Evaluate(t1), p).state;
  got(4) = std::remainder(got(4) - expected(4), 2 * std::numbers::pi);
  expected(4) = 0.0;
  EXPECT_TRUE(testing::MatrixNear(got, expected, 1e-6));
}

TEST(FlatToQuadrotor, DoesNotAllocate) {
  const MinimumSnapSpline traj = TwistingTrajectory();
  const QuadrotorParameters p;
  Eigen::internal::set_is_malloc_allowed(false);
  const QuadrotorReference r = FlatToQuadrotor(traj.Evaluate(1.0), p);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_TRUE(r.state.allFinite());
}

}  // namespace
}  // namespace epc
