#include "python_dynamics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "convert.hpp"

namespace epc::python {
namespace {

Eigen::MatrixXd AsMatrix(const py::handle& obj, const char* what, long rows, long cols) {
  return MatrixArg(obj, what, rows, cols).map();
}

}  // namespace

PythonDynamics::PythonDynamics(py::object f, py::object jacobian, int n, int m)
    : f_(std::move(f)), jacobian_(std::move(jacobian)), n_(n), m_(m) {
  if (!PyCallable_Check(f_.ptr())) throw py::type_error("f: expected a callable f(x, u) -> dx/dt");
  if (!jacobian_.is_none() && !PyCallable_Check(jacobian_.ptr())) {
    throw py::type_error("jacobian: expected a callable jacobian(x, u) -> (A_c, B_c) or None");
  }
}

PythonDynamics::~PythonDynamics() {
  py::gil_scoped_acquire gil;  // the callables are released under the GIL
  f_ = py::object();
  jacobian_ = py::object();
}

Eigen::VectorXd PythonDynamics::Derivative(const Eigen::VectorXd& x,
                                           const Eigen::VectorXd& u) const {
  py::gil_scoped_acquire gil;
  try {
    const py::object r = f_(ToNumpy(x), ToNumpy(u));
    Eigen::VectorXd dx = VectorArg(r, "f(x, u)", n_).map();
    if (!dx.allFinite()) throw py::value_error("f(x, u): returned a non-finite derivative");
    return dx;
  } catch (py::error_already_set& e) {
    // Ctrl-C on the thread running the model stays a KeyboardInterrupt (a stopped build).
    if (e.matches(PyExc_KeyboardInterrupt)) throw;
    throw std::runtime_error(std::string("f(x, u) raised: ") + e.what());
  }
}

void PythonDynamics::Jacobians(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                               Eigen::MatrixXd* Ac, Eigen::MatrixXd* Bc) const {
  if (!jacobian_.is_none()) {
    py::gil_scoped_acquire gil;
    try {
      const py::tuple t = py::tuple(jacobian_(ToNumpy(x), ToNumpy(u)));
      if (t.size() != 2) throw py::value_error("jacobian(x, u): expected a pair (A_c, B_c)");
      *Ac = AsMatrix(t[0], "jacobian(x, u)[0]", n_, n_);
      *Bc = AsMatrix(t[1], "jacobian(x, u)[1]", n_, m_);
    } catch (py::error_already_set& e) {
      if (e.matches(PyExc_KeyboardInterrupt)) throw;  // Ctrl-C stays KeyboardInterrupt
      throw std::runtime_error(std::string("jacobian(x, u) raised: ") + e.what());
    }
    return;
  }
  // Central differences, steps scaled by each entry's size.
  Ac->resize(n_, n_);
  Bc->resize(n_, m_);
  for (int j = 0; j < n_ + m_; ++j) {
    Eigen::VectorXd xp = x, xm = x, up = u, um = u;
    double& vp = j < n_ ? xp(j) : up(j - n_);
    double& vm = j < n_ ? xm(j) : um(j - n_);
    const double h = 1e-6 * std::max(1.0, std::abs(vp));
    vp += h;
    vm -= h;
    const Eigen::VectorXd d = (Derivative(xp, up) - Derivative(xm, um)) / (2.0 * h);
    if (j < n_) {
      Ac->col(j) = d;
    } else {
      Bc->col(j - n_) = d;
    }
  }
}

Eigen::VectorXd PythonDynamics::Step(const Eigen::VectorXd& x, const Eigen::VectorXd& u, double h,
                                     Eigen::MatrixXd* A, Eigen::MatrixXd* B) const {
  const Eigen::VectorXd k1 = Derivative(x, u);
  const Eigen::VectorXd x2 = x + 0.5 * h * k1;
  const Eigen::VectorXd k2 = Derivative(x2, u);
  const Eigen::VectorXd x3 = x + 0.5 * h * k2;
  const Eigen::VectorXd k3 = Derivative(x3, u);
  const Eigen::VectorXd x4 = x + h * k3;
  const Eigen::VectorXd k4 = Derivative(x4, u);
  if (A != nullptr && B != nullptr) {
    // The chain rule through the four stages: dk_i = Ac(x_i) dx_i + Bc(x_i) du.
    Eigen::MatrixXd Ac, Bc;
    const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n_, n_);
    Jacobians(x, u, &Ac, &Bc);
    const Eigen::MatrixXd k1x = Ac, k1u = Bc;
    Jacobians(x2, u, &Ac, &Bc);
    const Eigen::MatrixXd k2x = Ac * (I + 0.5 * h * k1x), k2u = Ac * (0.5 * h * k1u) + Bc;
    Jacobians(x3, u, &Ac, &Bc);
    const Eigen::MatrixXd k3x = Ac * (I + 0.5 * h * k2x), k3u = Ac * (0.5 * h * k2u) + Bc;
    Jacobians(x4, u, &Ac, &Bc);
    const Eigen::MatrixXd k4x = Ac * (I + h * k3x), k4u = Ac * (h * k3u) + Bc;
    *A = I + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    *B = h / 6.0 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u);
  }
  return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

ControlLoopSpec PythonModelLoopSpec(std::shared_ptr<PythonDynamics> dynamics,
                                    const std::string& name, const Eigen::VectorXd& x_nominal,
                                    const Eigen::VectorXd& u_nominal, double dt,
                                    const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  ControlLoopSpec spec;
  spec.model_name = name;
  spec.dt = spec.period = dt;
  spec.x_nominal = x_nominal;
  spec.u_nominal = u_nominal;
  spec.input_lower = lower;
  spec.input_upper = upper;
  // x' - x* = A (x - x*) + B (u - u*) + c~ with c~ = F(x, u) - x* - A (x - x*) - B (u - u*).
  spec.linearize = [dynamics, x_nominal, u_nominal](const Eigen::VectorXd& x,
                                                    const Eigen::VectorXd& u, double h,
                                                    AffineModel* out) {
    const Eigen::VectorXd next = dynamics->Step(x, u, h, &out->A, &out->B);
    out->c = next - x_nominal - out->A * (x - x_nominal) - out->B * (u - u_nominal);
  };
  spec.linearize(x_nominal, u_nominal, dt, &spec.model);
  // RK4 substeps of at most a quarter of the model's step.
  spec.simulate = [dynamics, dt](const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                 double duration, Eigen::VectorXd* next) {
    const int substeps = std::max(1, static_cast<int>(std::ceil(duration / (0.25 * dt) - 1e-9)));
    const double h = duration / substeps;
    Eigen::VectorXd s = x;
    for (int k = 0; k < substeps; ++k) s = dynamics->Step(s, u, h);
    *next = s;
  };
  return spec;
}

}  // namespace epc::python
