#pragma once
/// @file
/// The plant seam (App. A.1, Ch. 3-6 experiments): the simulated *true* system a controller is run
/// against. A plant integrates its continuous dynamics @f$ \dot x = f_{true}(x, u, t) @f$ with
/// Boost.Odeint on a fine step (default fixed RK4 at 1 kHz, or adaptive Dormand-Prince) that is
/// independent of the control rate; the controller's command is held (zero-order hold) over each
/// `Step(command, dt)`. The true dynamics may contain effects the controllers do not model
/// (actuator lag, drag, delay, disturbances, parameter changes).
///
/// Drake-style seam (STYLE.md rule 3): the public non-virtual `Step` checks its arguments, the
/// private virtual `DoStep` advances the state and the private virtual `DoCheckState` classifies
/// the state reached (e.g. a quadrotor below the ground has crashed).

#include <Eigen/Core>
#include <array>
#include <boost/numeric/odeint.hpp>
#include <cmath>
#include <string>

#include "epc/core/check.hpp"

namespace epc {

/// Outcome of a plant step.
enum class PlantStatus {
  kOk,              ///< state advanced and finite
  kNonFiniteState,  ///< the true state left the finite numbers; the plant is stuck
  kCrashed          ///< the true state reached a physically terminal region (e.g. below the
                    ///< ground); the plant is stuck
};

/// Human-readable name of a PlantStatus.
const char* ToString(PlantStatus status);

/// Which Odeint stepper a plant uses over each fine step.
enum class PlantIntegrator {
  kRk4,           ///< classical RK4 with step `max_step` (deterministic cost; the default)
  kDormandPrince  ///< adaptive Dormand-Prince 5(4) within each fine step, at `abs_tol`/`rel_tol`
};

/// Integration settings shared by every plant.
struct PlantIntegratorSettings {
  PlantIntegrator method = PlantIntegrator::kRk4;
  double max_step = 1e-3;  ///< s; each Step(dt) is split into ceil(dt / max_step) equal fine steps
  double abs_tol = 1e-10;  ///< kDormandPrince only
  double rel_tol = 1e-10;  ///< kDormandPrince only

  void Validate() const;
};

/// A simulated plant with state size n and input size m.
class Plant {
 public:
  virtual ~Plant() = default;
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;

  /// Advances the true state by `dt` seconds holding `command` (size m) constant.
  /// @throws std::invalid_argument if `command` has the wrong size or is not finite, or if dt is
  ///   not positive and finite.
  /// @returns kNonFiniteState if the integration diverged; the state then stays at its last finite
  ///   value and every further Step returns kNonFiniteState until Reset.
  ///   Otherwise the state and time advance and the status is the derived plant's DoCheckState of
  ///   the new state (kOk for plants without terminal regions); any status but kOk is final:
  ///   the state stays where that step left it and every further Step returns the same status
  ///   until Reset.
  PlantStatus Step(const Eigen::Ref<const Eigen::VectorXd>& command, double dt);

  /// Sets the true state (size n) and time; resets internal states (actuators, delay lines,
  /// stochastic processes, seeded again from the plant's seed).
  void Reset(const Eigen::Ref<const Eigen::VectorXd>& x0, double t0 = 0.0);

  const Eigen::VectorXd& state() const { return state_; }
  double time() const { return time_; }
  int state_size() const { return static_cast<int>(state_.size()); }
  int input_size() const { return input_size_; }
  const std::string& name() const { return name_; }
  /// kOk, or the final status the plant is stuck in (see Step) until the next Reset.
  PlantStatus status() const { return status_; }

 protected:
  Plant(std::string name, int state_size, int input_size);

 private:
  /// Advances `*x` (size n, time `t`) by `dt` under `command`; returns false if it diverged.
  virtual bool DoStep(const Eigen::Ref<const Eigen::VectorXd>& command, double t, double dt,
                      Eigen::VectorXd* x) = 0;
  virtual void DoReset(const Eigen::VectorXd& x0, double t0) = 0;
  /// Classifies the finite state `x` at time `t` a step has just reached: kOk to go on, or a final
  /// status (kCrashed). The default accepts every finite state.
  virtual PlantStatus DoCheckState(const Eigen::VectorXd& x, double t) const {
    (void)x;
    (void)t;
    return PlantStatus::kOk;
  }

  std::string name_;
  int input_size_;
  Eigen::VectorXd state_;
  Eigen::VectorXd scratch_;
  double time_ = 0.0;
  PlantStatus status_ = PlantStatus::kOk;
};

namespace internal {

/// Number of equal fine steps that split `dt` so none exceeds `max_step` (tolerant to rounding:
/// 0.005 / 0.001 gives 5).
inline int FineStepCount(double dt, double max_step) {
  return std::max(1, static_cast<int>(std::ceil(dt / max_step - 1e-9)));
}

/// Integrates `y` over [t, t + h] with the chosen stepper. `Rhs` is
/// `void(const std::array<double, N>&, std::array<double, N>&, double)`.
template <std::size_t N, class Rhs>
void IntegrateFineStep(const PlantIntegratorSettings& settings, Rhs&& rhs, std::array<double, N>* y,
                       double t, double h) {
  namespace odeint = boost::numeric::odeint;
  using Y = std::array<double, N>;
  if (settings.method == PlantIntegrator::kRk4) {
    odeint::runge_kutta4<Y> stepper;
    stepper.do_step(rhs, *y, t, h);
  } else {
    auto stepper =
        odeint::make_controlled<odeint::runge_kutta_dopri5<Y>>(settings.abs_tol, settings.rel_tol);
    odeint::integrate_adaptive(stepper, rhs, *y, t, t + h, h);
  }
}

}  // namespace internal
}  // namespace epc
