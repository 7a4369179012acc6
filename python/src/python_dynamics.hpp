#pragma once
// A nonlinear model written in Python, f(x, u) -> dx/dt, as a control loop's model: the loop's
// simulate (RK4) and successive linearization (the RK4 step's exact Jacobians from the user's
// jacobian(x, u) -> (A_c, B_c), or central finite differences of the step). Every call takes the
// GIL, so the loop may be simulated from the builder's threads (Alg. 6.1) while the caller has
// released it. Slow next to a C++ model struct (models/model_loop.hpp), but it works.
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <memory>
#include <string>

#include "epc/controllers/registry.hpp"

namespace py = pybind11;

namespace epc::python {

/// The user's callables and the model's sizes.
class PythonDynamics {
 public:
  /// @throws py::type_error / py::value_error naming `f` or `jacobian` when they are not
  ///   callable or return arrays of the wrong shape at (x*, u*).
  PythonDynamics(py::object f, py::object jacobian, int n, int m);
  ~PythonDynamics();

  /// dx/dt at (x, u). @throws std::runtime_error with the Python error's text.
  Eigen::VectorXd Derivative(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const;
  /// One RK4 step of length h, and its Jacobians (A = dF/dx, B = dF/du) when asked.
  Eigen::VectorXd Step(const Eigen::VectorXd& x, const Eigen::VectorXd& u, double h,
                       Eigen::MatrixXd* A = nullptr, Eigen::MatrixXd* B = nullptr) const;

 private:
  void Jacobians(const Eigen::VectorXd& x, const Eigen::VectorXd& u, Eigen::MatrixXd* Ac,
                 Eigen::MatrixXd* Bc) const;
  py::object f_, jacobian_;
  int n_, m_;
};

/// The loop of a Python model at prediction step dt about (x*, u*) with the actuator box:
/// model (the linearization about the nominal point), simulate, linearize (as ModelLoopSpec
/// does for a C++ model).
ControlLoopSpec PythonModelLoopSpec(std::shared_ptr<PythonDynamics> dynamics,
                                    const std::string& name, const Eigen::VectorXd& x_nominal,
                                    const Eigen::VectorXd& u_nominal, double dt,
                                    const Eigen::VectorXd& lower, const Eigen::VectorXd& upper);

}  // namespace epc::python
