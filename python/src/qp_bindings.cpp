// epc.DenseQpSolver, epc.QpSettings, epc.QpStatus, epc.QpResult, epc.ActiveConstraint and
// epc.standard_problem: the dense QP solver of qp/ (App. A.1) on numpy arrays.
#include <pybind11/stl.h>

#include <limits>
#include <vector>

#include "convert.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/qp/dense_qp_solver.hpp"

namespace epc::python {
namespace {

/// A QpResult copied out of the solver (whose own result is overwritten by the next solve).
struct PyQpResult {
  QpStatus status = QpStatus::kBadInput;
  py::array_t<double> z, lam, mu;
  std::vector<ActiveConstraint> active_set;
  int iterations = 0;
  double objective = 0.0;
  int proximal_iterations = 0;
  int refactorizations = 0;
  int refinements = 0;
  bool range_space = false;
  bool eliminated_bounds = false;
  double primal_residual = 0.0;
  double stationarity_residual = 0.0;
  double complementarity_residual = 0.0;
  py::object ray_lam = py::none(), ray_mu = py::none();  // kInfeasible with a certificate
  int infeasible_constraint = -1;
};

PyQpResult Copy(const QpResult& r) {
  PyQpResult out;
  out.status = r.status;
  out.z = ToNumpy(r.z);
  out.lam = ToNumpy(r.lambda);
  out.mu = ToNumpy(r.mu);
  out.active_set = r.active_set;
  out.iterations = r.iterations;
  out.objective = r.objective;
  out.proximal_iterations = r.proximal_iterations;
  out.refactorizations = r.refactorizations;
  out.refinements = r.refinements;
  out.range_space = r.range_space;
  out.eliminated_bounds = r.eliminated_bounds;
  out.primal_residual = r.residuals.primal;
  out.stationarity_residual = r.residuals.stationarity;
  out.complementarity_residual = r.residuals.complementarity;
  if (r.status == QpStatus::kInfeasible && r.has_certificate) {
    out.ray_lam = ToNumpy(r.ray_lambda);
    out.ray_mu = ToNumpy(r.ray_mu);
  }
  out.infeasible_constraint = r.infeasible_constraint;
  return out;
}

// `rows`: the constraint rows of the call (the rows of A, then the simple bounds when given);
// an entry outside them or given twice would be dropped by the solver without a word.
std::vector<ActiveConstraint> WarmStart(const py::handle& w, int rows) {
  std::vector<ActiveConstraint> out;
  if (w.is_none()) return out;
  if (py::isinstance<PyQpResult>(w)) return w.cast<const PyQpResult&>().active_set;
  if (!(py::isinstance<py::list>(w) || py::isinstance<py::tuple>(w))) {
    throw py::type_error(
        "warm_start: expected a QpResult, a list of ActiveConstraint or of (index, upper) "
        "pairs, or None");
  }
  for (const auto& e : w) {
    if (py::isinstance<ActiveConstraint>(e)) {
      out.push_back(e.cast<ActiveConstraint>());
    } else {
      try {
        const auto p = e.cast<std::pair<int, bool>>();
        out.push_back(ActiveConstraint{p.first, p.second});
      } catch (const py::cast_error&) {
        throw py::type_error(
            "warm_start: expected ActiveConstraint or (index, upper) entries, got " +
            py::repr(e).cast<std::string>());
      }
    }
    const ActiveConstraint& c = out.back();
    if (c.index < 0 || c.index >= rows) {
      throw py::value_error("warm_start[" + std::to_string(out.size() - 1) + "]: index " +
                            std::to_string(c.index) + " is outside the " + std::to_string(rows) +
                            " constraint rows of this problem (rows of A, then the bounds)");
    }
    for (std::size_t i = 0; i + 1 < out.size(); ++i) {
      if (out[i].index == c.index) {
        throw py::value_error("warm_start[" + std::to_string(out.size() - 1) + "]: row " +
                              std::to_string(c.index) + " is already warm_start[" +
                              std::to_string(i) + "]");
      }
    }
  }
  return out;
}

QpSettings SettingsFrom(const py::handle& settings, const py::kwargs& kwargs) {
  QpSettings s = settings.is_none() ? QpSettings{} : settings.cast<QpSettings>();
  py::object obj = py::cast(s);
  for (const auto& [key, value] : kwargs) {
    const std::string k = key.cast<std::string>();
    if (k.empty() || k[0] == '_' || !py::hasattr(obj, k.c_str()) || k == "validate") {
      throw py::value_error("QpSettings: unknown setting '" + k +
                            "' (known: max_iterations, time_limit_s, time_check_interval, "
                            "primal_tolerance, dual_tolerance, dependency_tolerance, "
                            "stationarity_tolerance, max_refactorizations, proximal, "
                            "proximal_rho, equilibrate, range_space, eliminate_bounds)");
    }
    obj.attr(k.c_str()) = value;
  }
  s = obj.cast<QpSettings>();
  s.Validate();
  return s;
}

class PySolver {
 public:
  PySolver(int n, int m, const QpSettings& settings) { solver_.Setup(n, m, settings); }

  void Setup(int n, int m, const QpSettings& settings) { solver_.Setup(n, m, settings); }

  bool SetHessian(const py::handle& H) {
    const long n = solver_.num_variables();
    const MatrixArg h(H, "H", n, n);
    py::gil_scoped_release release;
    return solver_.SetHessian(h.map());
  }

  PyQpResult Solve(const py::handle& h_obj, const py::handle& A_obj, const py::handle& l_obj,
                   const py::handle& u_obj, const py::handle& lb_obj, const py::handle& ub_obj,
                   const py::handle& warm_obj, const py::handle& H_obj) {
    const long n = solver_.num_variables(), m = solver_.num_rows();
    const VectorArg h(h_obj, "h", n);
    const Eigen::MatrixXd no_rows(0, n);
    const Eigen::VectorXd empty(0);
    std::optional<MatrixArg> A;
    std::optional<VectorArg> l, u, lb, ub;
    if (!A_obj.is_none()) A.emplace(A_obj, "A", m, n);
    if (A_obj.is_none() && m > 0) {
      throw py::value_error("A: the solver was set up for " + std::to_string(m) +
                            " rows; pass A of shape (" + std::to_string(m) + ", " +
                            std::to_string(n) + ")");
    }
    const Eigen::VectorXd inf_rows =
        Eigen::VectorXd::Constant(m, std::numeric_limits<double>::infinity());
    const Eigen::VectorXd ninf_rows = -inf_rows;
    if (!l_obj.is_none()) l.emplace(l_obj, "l", m);
    if (!u_obj.is_none()) u.emplace(u_obj, "u", m);
    if (!lb_obj.is_none()) lb.emplace(lb_obj, "lb", n);
    if (!ub_obj.is_none()) ub.emplace(ub_obj, "ub", n);
    if (lb.has_value() != ub.has_value()) {
      throw py::value_error(std::string(lb ? "ub" : "lb") +
                            ": give both simple bounds lb and ub, or neither (use +-inf for "
                            "one side)");
    }
    const std::vector<ActiveConstraint> warm = WarmStart(warm_obj, m + (lb ? n : 0));
    std::optional<MatrixArg> H;
    if (!H_obj.is_none()) H.emplace(H_obj, "H", n, n);
    const Eigen::Map<const Eigen::VectorXd> empty_map(empty.data(), 0);
    py::gil_scoped_release release;
    const Eigen::Ref<const Eigen::MatrixXd> Aref = A ? Eigen::Ref<const Eigen::MatrixXd>(A->map())
                                                     : Eigen::Ref<const Eigen::MatrixXd>(no_rows);
    const Eigen::Ref<const Eigen::VectorXd> lref = l ? Eigen::Ref<const Eigen::VectorXd>(l->map())
                                                     : Eigen::Ref<const Eigen::VectorXd>(ninf_rows);
    const Eigen::Ref<const Eigen::VectorXd> uref = u ? Eigen::Ref<const Eigen::VectorXd>(u->map())
                                                     : Eigen::Ref<const Eigen::VectorXd>(inf_rows);
    const Eigen::Ref<const Eigen::VectorXd> lbref =
        lb ? Eigen::Ref<const Eigen::VectorXd>(lb->map())
           : Eigen::Ref<const Eigen::VectorXd>(empty);
    const Eigen::Ref<const Eigen::VectorXd> ubref =
        ub ? Eigen::Ref<const Eigen::VectorXd>(ub->map())
           : Eigen::Ref<const Eigen::VectorXd>(empty);
    const QpResult& r = H ? solver_.Solve(H->map(), h.map(), Aref, lref, uref, lbref, ubref, warm)
                          : solver_.Solve(h.map(), Aref, lref, uref, lbref, ubref, warm);
    py::gil_scoped_acquire acquire;
    return Copy(r);
  }

  const DenseQpSolver& solver() const { return solver_; }
  DenseQpSolver& solver() { return solver_; }

 private:
  DenseQpSolver solver_;
};

py::dict StandardProblem(const std::string& name, int horizon, bool with_state_bounds) {
  const StandardMpc s = MakeStandardMpc(name, horizon, with_state_bounds);
  const MpcProblem& p = s.problem;
  py::dict d;
  d["name"] = s.name;
  d["A"] = ToNumpy(s.model.A);
  d["B"] = ToNumpy(s.model.B);
  d["c"] = ToNumpy(s.model.c);
  d["Q"] = ToNumpy(p.Q.front());
  d["Qf"] = ToNumpy(p.Q.back());
  d["R"] = ToNumpy(p.R.front());
  d["N"] = p.horizon;
  d["dt"] = p.dt;
  d["x_nominal"] = ToNumpy(s.x_nominal);
  d["u_nominal"] = ToNumpy(s.u_nominal);
  d["u_lower"] = ToNumpy(Eigen::VectorXd(p.input_lower.col(0)));
  d["u_upper"] = ToNumpy(Eigen::VectorXd(p.input_upper.col(0)));
  py::list bounds;
  for (int i = 0; i < p.num_bounded_states(); ++i) {
    bounds.append(py::make_tuple(p.bounded_states[static_cast<std::size_t>(i)], p.state_lower(i, 0),
                                 p.state_upper(i, 0)));
  }
  d["state_bounds"] = bounds;
  d["initial_state"] = ToNumpy(s.initial_state);
  d["target_state"] = ToNumpy(s.target_state);
  return d;
}

}  // namespace

void BindQp(py::module_& m) {
  py::enum_<QpStatus>(m, "QpStatus", "Outcome of a QP solve (qp/qp_types.hpp).")
      .value("solved", QpStatus::kSolved, "z is optimal within the tolerances")
      .value("infeasible", QpStatus::kInfeasible, "the constraints admit no point")
      .value("iteration_limit", QpStatus::kIterationLimit, "stopped after max_iterations")
      .value("time_limit", QpStatus::kTimeLimit, "stopped after time_limit_s")
      .value("bad_input", QpStatus::kBadInput, "NaN/Inf in the data or H not positive definite")
      .value("inaccurate", QpStatus::kInaccurate,
             "stopped at a point that fails the final check (see the residuals); not a solution")
      .def(
          "__str__", [](QpStatus s) { return std::string(ToString(s)); }, py::prepend());

  py::enum_<QpProximal>(m, "QpProximal", "When the QP solver uses its proximal-point mode.")
      .value("off", QpProximal::kOff, "never: a singular H is bad input")
      .value("auto", QpProximal::kAuto, "when H is found singular")
      .value("on", QpProximal::kOn, "always");

  py::class_<QpSettings>(m, "QpSettings",
                         "Tunables of the dense QP solver; defaults suit O(1)-scaled MPC data.")
      .def(py::init([](const py::kwargs& kw) { return SettingsFrom(py::none(), kw); }),
           "QpSettings(**fields): the defaults with the given fields replaced (validated).")
      .def_readwrite("max_iterations", &QpSettings::max_iterations,
                     "largest number of active-set changes in one solve")
      .def_readwrite("time_limit_s", &QpSettings::time_limit_s,
                     "wall-clock budget of one solve in seconds (<= 0: none)")
      .def_readwrite("time_check_interval", &QpSettings::time_check_interval,
                     "iterations between clock reads")
      .def_readwrite("primal_tolerance", &QpSettings::primal_tolerance,
                     "row-norm-scaled violation above which a constraint is violated")
      .def_readwrite("dual_tolerance", &QpSettings::dual_tolerance,
                     "warm-start constraints with a multiplier below -dual_tolerance are dropped")
      .def_readwrite("dependency_tolerance", &QpSettings::dependency_tolerance,
                     "sine below which a constraint counts as dependent on the active ones")
      .def_readwrite("stationarity_tolerance", &QpSettings::stationarity_tolerance,
                     "relative stationarity residual the final check accepts")
      .def_readwrite("max_refactorizations", &QpSettings::max_refactorizations,
                     "fresh factorisations after a failed final check before 'inaccurate'")
      .def_readwrite("proximal", &QpSettings::proximal,
                     "QpProximal: when H is regularised (proximal-point mode)")
      .def_readwrite("proximal_rho", &QpSettings::proximal_rho,
                     "rho of the proximal-point mode, relative to max H_ii")
      .def_readwrite("equilibrate", &QpSettings::equilibrate,
                     "factorise D H D (d_j = 1/sqrt(H_jj) as a power of two); from the next H")
      .def_readwrite("range_space", &QpSettings::range_space,
                     "iterate on the Gram matrix of the active normals in the metric of H^-1 "
                     "(O(q^2) per active-set change) once H and A are fixed; the factorisation "
                     "takes over on a dependent constraint or a failed check")
      .def_readwrite("eliminate_bounds", &QpSettings::eliminate_bounds,
                     "iterate on the free variables (O(f^2) per active-set change) when the "
                     "warm start holds only simple bounds and the range space does not answer; "
                     "the factorisation takes over when a row of A joins")
      .def("validate", &QpSettings::Validate, "Raises ValueError naming the first invalid field.")
      .def("__repr__", [](const QpSettings& s) {
        return "QpSettings(max_iterations=" + std::to_string(s.max_iterations) +
               ", time_limit_s=" + std::to_string(s.time_limit_s) + ")";
      });

  py::class_<ActiveConstraint>(
      m, "ActiveConstraint",
      "One constraint of an active set: index < m is row `index` of A, index >= m the bound on "
      "z[index - m]; `upper` is the active side.")
      .def(py::init([](int index, bool upper) {
             return ActiveConstraint{index, upper};
           }),
           py::arg("index"), py::arg("upper"), "ActiveConstraint(index, upper)")
      .def_readwrite("index", &ActiveConstraint::index, "row of A (< m) or m + variable")
      .def_readwrite("upper", &ActiveConstraint::upper, "True when the upper side is active")
      .def("__eq__", [](const ActiveConstraint& a, const ActiveConstraint& b) { return a == b; })
      .def("__iter__",
           [](const ActiveConstraint& a) { return py::iter(py::make_tuple(a.index, a.upper)); })
      .def("__repr__", [](const ActiveConstraint& a) {
        return "ActiveConstraint(" + std::to_string(a.index) + ", " + (a.upper ? "True" : "False") +
               ")";
      });

  py::class_<PyQpResult>(m, "QpResult",
                         "Solution of one QP (a copy: later solves do not change it).")
      .def_readonly("status", &PyQpResult::status, "a QpStatus; only solved carries an optimum")
      .def_readonly("z", &PyQpResult::z, "primal solution (n,)")
      .def_readonly("lam", &PyQpResult::lam,
                    "signed multipliers of the rows of A (m,): > 0 upper side active, < 0 lower, "
                    "so that H z + h + A' lam + mu = 0")
      .def_readonly("mu", &PyQpResult::mu, "signed multipliers of the simple bounds (n,)")
      .def_readonly("active_set", &PyQpResult::active_set,
                    "active constraints at exit; pass the result (or this list) as warm_start")
      .def_readonly("iterations", &PyQpResult::iterations, "active-set changes performed")
      .def_readonly("objective", &PyQpResult::objective, "1/2 z'Hz + h'z at z")
      .def_readonly("proximal_iterations", &PyQpResult::proximal_iterations,
                    "outer iterations of the proximal-point mode (0 if unused)")
      .def_readonly("refactorizations", &PyQpResult::refactorizations,
                    "fresh factorisations after a failed final check or an unproven certificate")
      .def_readonly("refinements", &PyQpResult::refinements,
                    "iterative-refinement steps on the active set (0 if none were needed)")
      .def_readonly("range_space", &PyQpResult::range_space,
                    "True when the range-space iterations found the answer")
      .def_readonly("eliminated_bounds", &PyQpResult::eliminated_bounds,
                    "True when the bound elimination found the answer")
      .def_readonly("primal_residual", &PyQpResult::primal_residual,
                    "final check: worst row-norm-scaled violation (solved and inaccurate)")
      .def_readonly("stationarity_residual", &PyQpResult::stationarity_residual,
                    "final check: relative |Hz + h + A' lam + mu| (solved and inaccurate)")
      .def_readonly("complementarity_residual", &PyQpResult::complementarity_residual,
                    "final check: worst distance of an active constraint from its bound")
      .def_readonly("ray_lam", &PyQpResult::ray_lam,
                    "infeasible: dual ray on the rows (A' ray_lam + ray_mu = 0, support < 0), "
                    "or None")
      .def_readonly("ray_mu", &PyQpResult::ray_mu, "infeasible: dual ray on the bounds, or None")
      .def_readonly("infeasible_constraint", &PyQpResult::infeasible_constraint,
                    "infeasible: the constraint that proved it (rows, then bounds), or -1")
      .def_property_readonly(
          "solved", [](const PyQpResult& r) { return r.status == QpStatus::kSolved; },
          "status == QpStatus.solved")
      .def("__repr__", [](const PyQpResult& r) {
        return std::string("QpResult(status=") + ToString(r.status) +
               ", iterations=" + std::to_string(r.iterations) +
               ", objective=" + std::to_string(r.objective) + ")";
      });

  py::class_<PySolver>(m, "DenseQpSolver", R"doc(
Dense dual active-set QP solver (Goldfarb-Idnani), the solver behind every controller of epc:

    minimize 1/2 z'Hz + h'z   subject to   l <= A z <= u,   lb <= z <= ub

with H positive definite; bounds may be +-inf, l == u makes a row an equality. This is the
condensed MPC QP (4.3) of the thesis (App. A.1 solved it with qpOASES).

Arrays are float64; Fortran-ordered (column-major) matrices and contiguous vectors are read in
place, other layouts are copied. The GIL is released while the solver runs.
)doc")
      .def(py::init([](int n, int m, const py::object& settings, const py::kwargs& kw) {
             return PySolver(n, m, SettingsFrom(settings, kw));
           }),
           py::arg("n"), py::arg("m") = 0, py::arg("settings") = py::none(),
           "DenseQpSolver(n, m=0, settings=None, **fields): workspace for n variables and m rows "
           "of A; `fields` override QpSettings (e.g. max_iterations=50). Raises ValueError for "
           "n < 1, m < 0 or invalid settings.")
      .def(
          "setup",
          [](PySolver& s, int n, int m, const py::object& settings, const py::kwargs& kw) {
            s.Setup(n, m, SettingsFrom(settings, kw));
          },
          py::arg("n"), py::arg("m") = 0, py::arg("settings") = py::none(),
          "setup(n, m=0, settings=None, **fields): reallocates for n variables and m rows.")
      .def("set_hessian", &PySolver::SetHessian, py::arg("H"),
           "set_hessian(H) -> bool: factorizes H (n x n) once for the following solves. False "
           "(and later solves report bad_input) if H is not finite, symmetric and positive "
           "definite. Raises ValueError for a wrong shape.")
      .def(
          "solve", &PySolver::Solve, py::arg("h"), py::arg("A") = py::none(),
          py::arg("l") = py::none(), py::arg("u") = py::none(), py::arg("lb") = py::none(),
          py::arg("ub") = py::none(), py::arg("warm_start") = py::none(), py::arg("H") = py::none(),
          R"doc(solve(h, A=None, l=None, u=None, lb=None, ub=None, warm_start=None, H=None) -> QpResult

h: (n,) linear term. A: (m, n) rows (required when m > 0). l, u: (m,) row bounds (default -inf,
+inf). lb, ub: (n,) simple bounds, both or neither. warm_start: a previous QpResult or its
active_set; the answer equals a cold start's, only the work changes. H: if given, set_hessian(H)
first. Solver outcomes (infeasible, iteration limit) are the result's status, never exceptions;
wrong shapes or dtypes raise ValueError / TypeError naming the argument.)doc")
      .def_property_readonly(
          "num_variables", [](const PySolver& s) { return s.solver().num_variables(); }, "n")
      .def_property_readonly(
          "num_rows", [](const PySolver& s) { return s.solver().num_rows(); }, "m")
      .def_property(
          "settings", [](const PySolver& s) { return s.solver().settings(); },
          [](PySolver& s, const QpSettings& q) { s.solver().set_settings(q); },
          "the QpSettings (assign a new one to change them; validated)");

  m.def("standard_problem", &StandardProblem, py::arg("name") = "pendulum", py::arg("N") = 15,
        py::arg("with_state_bounds") = true,
        R"doc(standard_problem(name="pendulum", N=15, with_state_bounds=True) -> dict

One of the reference MPC problems of the tests, benchmarks and `epc qp-export` ("pendulum",
"attitude", "crazyflie-hover"), linearized once about its equilibrium: A, B, c, Q, Qf, R, N, dt,
x_nominal, u_nominal, u_lower, u_upper, state_bounds [(index, lower, upper)], initial_state,
target_state. Its keys are the arguments of epc.LinearMpc / epc.Epc.)doc");
}

}  // namespace epc::python
