// epc.Controller and its kinds epc.LinearMpc, epc.Epc (Alg. 4.1) and epc.ExplicitNmpc
// (Alg. 6.2). Every controller is built by the library's registry (controllers/registry.hpp), from
// numpy arrays turned into the settings a scenario would give, or from a scenario's loop exactly
// as `epc run` builds it; nothing of the controllers' parsing is repeated here.
#include <pybind11/stl.h>

#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "convert.hpp"
#include "epc/codegen/explicit_c_export.hpp"
#include "epc/controllers/controller.hpp"
#include "epc/controllers/epc/adaptive_epc.hpp"
#include "epc/controllers/epc/epc.hpp"
#include "epc/controllers/explicit/explicit_nmpc.hpp"
#include "epc/controllers/registry.hpp"
#include "epc/runner/loop_structure.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "epc/runner/scenario_trajectory.hpp"
#include "explicit_build_interrupt.hpp"
#include "python_dynamics.hpp"

namespace epc::python {
namespace {

/// Everything a scenario's controller depends on, kept alive as long as the controller.
struct ScenarioParts {
  ConfigNode root = ConfigNode::LoadString("{}", "scenario");
  ConfigNode control = ConfigNode::LoadString("{}", "control");
  ConfigNode metrics = ConfigNode::LoadString("{}", "metrics");
  std::unique_ptr<ConfigNode> disturbances;
  PlantSetup plant;
  ScenarioTrajectory trajectory;
  std::unique_ptr<LoopStructure> structure;
};

/// A controller with the loop it was built for. Calls are serialized (the GIL is released while a
/// controller computes, and a controller must not run on two threads at once).
class PyController {
 public:
  /// With `relinearize`, compute() first linearizes the loop's model about (x, the last
  /// command) and hands it to the controller (successive linearization, Sect. 2.3).
  PyController(std::shared_ptr<void> owner, Controller* controller, ControlLoopSpec spec,
               std::string type, bool relinearize = false)
      : owner_(std::move(owner)),
        controller_(controller),
        spec_(std::move(spec)),
        type_(std::move(type)),
        robust_(FindRobustEpc(*controller)),
        relinearize_(relinearize && static_cast<bool>(spec_.linearize)),
        last_u_(spec_.u_nominal) {}

  py::tuple Compute(const py::handle& x, const py::handle& reference, const py::handle& covariance,
                    const py::handle& reference_input, const py::handle& context, double time,
                    const py::handle& measurement_matrix,
                    const py::handle& measurement_covariance) {
    const long n = controller_->state_size(), m = controller_->input_size();
    const long N = controller_->horizon();
    const VectorArg xv(x, "x", n);
    const py::array ra = AsFloatArray(reference, "reference");
    std::optional<VectorArg> r_held;
    std::optional<MatrixArg> r_window, P, ur;
    std::optional<VectorArg> ctx;
    if (ra.ndim() == 1) {
      r_held.emplace(reference, "reference", n);
    } else {
      r_window.emplace(reference, "reference", n, N);
    }
    if (!covariance.is_none()) P.emplace(covariance, "covariance", n, n);
    if (!reference_input.is_none()) ur.emplace(reference_input, "reference_input", m, N);
    if (!context.is_none()) ctx.emplace(context, "context");
    std::optional<MatrixArg> Cm, Vm;
    if (measurement_matrix.is_none() != measurement_covariance.is_none()) {
      throw py::value_error("measurement_matrix and measurement_covariance: give both or neither");
    }
    if (!measurement_matrix.is_none()) {
      const py::array c = AsFloatArray(measurement_matrix, "measurement_matrix");
      const long channels = c.ndim() == 2 ? static_cast<long>(c.shape(0)) : -1;
      if (channels < 1) {
        throw py::value_error("measurement_matrix: expected a (channels, " + std::to_string(n) +
                              ") array");
      }
      Cm.emplace(measurement_matrix, "measurement_matrix", channels, n);
      Vm.emplace(measurement_covariance, "measurement_covariance", channels, channels);
    }
    ControllerOutput out;
    const RobustEpc* robust = robust_;
    int emptied = 0;
    Eigen::VectorXd input_delta;
    AffineModel relinearized;
    if (relinearize_) {  // with the GIL: the model may be a Python callable
      std::lock_guard<std::mutex> lock(mutex_);
      spec_.linearize(xv.map(), last_u_, spec_.dt, &relinearized);
    }
    {
      // The GIL first, then the controller's lock: a thread waiting for the lock never holds
      // the GIL that the thread inside needs to return.
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(mutex_);
      input_.x = xv.map();
      if (r_held) {
        input_.reference = r_held->map().replicate(1, N);
      } else {
        input_.reference = r_window->map();
      }
      if (P) {
        input_.covariance = P->map();
      } else {
        input_.covariance.resize(0, 0);
      }
      if (ur) {
        input_.reference_input = ur->map();
      } else {
        input_.reference_input.resize(0, 0);
      }
      if (ctx) {
        input_.context = ctx->map();
      } else {
        input_.context.resize(0);
      }
      if (Cm) {
        input_.measurement_matrix = Cm->map();
        input_.measurement_covariance = Vm->map();
      } else {
        input_.measurement_matrix.resize(0, 0);
        input_.measurement_covariance.resize(0, 0);
      }
      input_.time = time;
      if (relinearize_) controller_->SetAffineModel(relinearized);
      out = controller_->Compute(input_);
      last_u_ = out.u;
      if (robust != nullptr) {  // read under the lock: another thread may compute next
        emptied = robust->last_step().emptied_inputs;
        input_delta = robust->tube().input_delta().col(0);
      }
    }
    py::dict info;
    info["status"] = std::string(ToString(out.status));
    info["controller_index"] = out.controller_index;
    info["time_us"] = out.compute_time_us;
    info["qp_iterations"] = out.qp_iterations;
    info["candidates"] = out.candidates;
    if (out.disturbance_estimate.size() > 0) {
      info["disturbance_estimate"] = ToNumpy(out.disturbance_estimate);
    }
    if (robust != nullptr) {
      info["tube_input_delta"] = ToNumpy(input_delta);
      info["tube_emptied_inputs"] = emptied;
      if (emptied > 0 && !warned_emptied_) {  // once per controller: a robust law doing nothing
        warned_emptied_ = true;
        if (PyErr_WarnEx(PyExc_RuntimeWarning,
                         "the robust tube consumed a whole input interval (info "
                         "\"tube_emptied_inputs\"): the command is pinned to the box's "
                         "midpoint; the covariance is too large for the input box",
                         1) != 0) {
          throw py::error_already_set();
        }
      }
    }
    return py::make_tuple(ToNumpy(out.u), info);
  }

  bool SetModel(const py::handle& A, const py::handle& B, const py::handle& c) {
    const long n = controller_->state_size(), m = controller_->input_size();
    AffineModel model;
    model.A = MatrixArg(A, "A", n, n).map();
    model.B = MatrixArg(B, "B", n, m).map();
    model.c = c.is_none() ? Eigen::VectorXd::Zero(n) : Eigen::VectorXd(VectorArg(c, "c", n).map());
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(mutex_);
    return controller_->SetAffineModel(model);
  }

  py::tuple Linearize(const py::handle& x, const py::handle& u, double dt) const {
    if (!spec_.linearize) {
      throw py::value_error(
          "linearize: this controller's loop has no nonlinear model (build it "
          "with from_scenario)");
    }
    const VectorArg xv(x, "x", controller_->state_size());
    const VectorArg uv(u, "u", controller_->input_size());
    AffineModel out;
    spec_.linearize(xv.map(), uv.map(), dt > 0.0 ? dt : spec_.dt, &out);
    return py::make_tuple(ToNumpy(out.A), ToNumpy(out.B), ToNumpy(out.c));
  }

  py::array_t<double> Simulate(const py::handle& x, const py::handle& u, double duration) const {
    if (!spec_.simulate) {
      throw py::value_error(
          "simulate: this controller's loop has no nonlinear model (build it "
          "with from_scenario)");
    }
    if (!(duration > 0.0)) throw py::value_error("duration: expected a positive time in s");
    const VectorArg xv(x, "x", controller_->state_size());
    const VectorArg uv(u, "u", controller_->input_size());
    Eigen::VectorXd next;
    spec_.simulate(xv.map(), uv.map(), duration, &next);
    return ToNumpy(next);
  }

  Controller& controller() const { return *controller_; }
  const ControlLoopSpec& spec() const { return spec_; }
  const std::string& type() const { return type_; }
  std::mutex& mutex() { return mutex_; }

  /// Where the controller came from, for __repr__ (the settings given, or the scenario's loop).
  void set_origin(std::string origin) { origin_ = std::move(origin); }
  std::string Repr(const std::string& kind) const {
    return "epc." + kind + "(type='" + type_ + "', model='" + spec_.model_name +
           "', n=" + std::to_string(controller_->state_size()) +
           ", m=" + std::to_string(controller_->input_size()) +
           ", N=" + std::to_string(controller_->horizon()) +
           ", dt=" + py::repr(py::float_(spec_.dt)).cast<std::string>() +
           (relinearize_ ? ", relinearize=True" : "") + (origin_.empty() ? "" : ", " + origin_) +
           ")";
  }

  /// The EPC inside (plain or adaptive), or null.
  Epc* FindEpc() const {
    if (auto* e = dynamic_cast<Epc*>(controller_)) return e;
    if (auto* r = dynamic_cast<RobustEpc*>(controller_)) return &r->epc();
    if (auto* a = dynamic_cast<AdaptiveEpc*>(controller_)) {
      return a->explicit_nmpc() == nullptr ? &a->epc() : nullptr;
    }
    return nullptr;
  }
  const ExplicitNmpc* FindExplicit() const {
    if (const auto* a = dynamic_cast<const AdaptiveEpc*>(controller_)) return a->explicit_nmpc();
    return dynamic_cast<const ExplicitNmpc*>(controller_);
  }

 private:
  std::shared_ptr<void> owner_;
  Controller* controller_;
  ControlLoopSpec spec_;
  std::string type_;
  ControllerInput input_;
  std::mutex mutex_;
  const RobustEpc* robust_;      // the Robust EPC inside controller_, or null
  bool warned_emptied_ = false;  // the robust tube's RuntimeWarning is given once
  bool relinearize_;             // successive linearization before each compute
  std::string origin_;           // "settings={...}" or "scenario=..., loop=..." for __repr__
  Eigen::VectorXd last_u_;       // the last command (the linearization point's input)
};

struct PyLinearMpc : PyController {
  using PyController::PyController;
};
struct PyEpc : PyController {
  using PyController::PyController;
  Epc& epc() const {
    Epc* e = FindEpc();
    if (e == nullptr) throw std::logic_error("not an EPC controller");
    return *e;
  }
};
struct PyRobustEpc : PyEpc {
  using PyEpc::PyEpc;
  const RobustEpc& robust() const {
    const RobustEpc* r = FindRobustEpc(controller());
    if (r == nullptr) throw std::logic_error("not a Robust EPC controller");
    return *r;
  }
};
struct PyExplicitNmpc : PyController {
  using PyController::PyController;
  const ExplicitNmpc& nmpc() const {
    const ExplicitNmpc* e = FindExplicit();
    if (e == nullptr) throw std::logic_error("not an explicit NMPC controller");
    return *e;
  }
};

/// Q, R or Qf as the settings list: a square matrix (rows) or a diagonal (vector).
py::object Weight(const py::handle& w, const char* name, long size) {
  const py::array a = AsFloatArray(w, name);
  if (a.ndim() == 1) {
    VectorArg check(w, name, size);
    return a;
  }
  if (a.ndim() != 2) {
    throw py::value_error(std::string(name) + ": expected shape (" + std::to_string(size) + ", " +
                          std::to_string(size) + ") or a diagonal (" + std::to_string(size) + ",)");
  }
  MatrixArg check(w, name, size, size);
  return a;
}

/// Builds controller `type` of the registry on the affine model (A, B, c) about (x*, u*).
template <class T>
T* FromSpec(const std::string& type, const ControlLoopSpec& spec, const py::handle& Q,
            const py::handle& R, int N, const py::handle& state_bounds, const py::handle& Qf,
            const py::handle& settings_obj, const py::handle& database, bool relinearize);

/// The actuator box from u_lower, u_upper (default unbounded).
void SetInputBox(const py::handle& u_lower, const py::handle& u_upper, long m,
                 ControlLoopSpec* spec) {
  const double inf = std::numeric_limits<double>::infinity();
  spec->input_lower = u_lower.is_none() ? Eigen::VectorXd::Constant(m, -inf)
                                        : Eigen::VectorXd(VectorArg(u_lower, "u_lower", m).map());
  spec->input_upper = u_upper.is_none() ? Eigen::VectorXd::Constant(m, inf)
                                        : Eigen::VectorXd(VectorArg(u_upper, "u_upper", m).map());
}

template <class T>
T* FromArrays(const std::string& type, const py::handle& A_obj, const py::handle& B_obj,
              const py::handle& c_obj, const py::handle& Q, const py::handle& R, int N, double dt,
              const py::handle& u_lower, const py::handle& u_upper, const py::handle& state_bounds,
              const py::handle& Qf, const py::handle& x_nominal, const py::handle& u_nominal,
              const std::string& model_name, const py::handle& settings_obj,
              const py::handle& database) {
  const MatrixArg A(A_obj, "A");
  if (A.rows() != A.cols() || A.rows() < 1) {
    throw py::value_error("A: expected a square (n, n) matrix, got (" + std::to_string(A.rows()) +
                          ", " + std::to_string(A.cols()) + ")");
  }
  const long n = A.rows();
  const MatrixArg B(B_obj, "B", n, -1);
  const long m = B.cols();
  if (!(dt > 0.0)) throw py::value_error("dt: expected the model's step in s (> 0)");
  ControlLoopSpec spec;
  spec.model_name = model_name;
  spec.dt = dt;
  spec.period = dt;
  spec.model.A = A.map();
  spec.model.B = B.map();
  spec.model.c =
      c_obj.is_none() ? Eigen::VectorXd::Zero(n) : Eigen::VectorXd(VectorArg(c_obj, "c", n).map());
  spec.x_nominal = x_nominal.is_none()
                       ? Eigen::VectorXd::Zero(n)
                       : Eigen::VectorXd(VectorArg(x_nominal, "x_nominal", n).map());
  spec.u_nominal = u_nominal.is_none()
                       ? Eigen::VectorXd::Zero(m)
                       : Eigen::VectorXd(VectorArg(u_nominal, "u_nominal", m).map());
  SetInputBox(u_lower, u_upper, m, &spec);
  return FromSpec<T>(type, spec, Q, R, N, state_bounds, Qf, settings_obj, database, false);
}

/// A model written in Python, f(x, u) -> dx/dt, linearized about (x*, u*) at dt.
template <class T>
T* FromDynamics(const std::string& type, const py::object& f, const py::handle& x_nominal,
                const py::handle& u_nominal, const py::handle& Q, const py::handle& R, int N,
                double dt, const py::object& jacobian, const py::handle& u_lower,
                const py::handle& u_upper, const py::handle& state_bounds, const py::handle& Qf,
                const std::string& model_name, const py::handle& settings_obj,
                const py::handle& database, bool relinearize) {
  const py::array xa = AsFloatArray(x_nominal, "x_nominal");
  const py::array ua = AsFloatArray(u_nominal, "u_nominal");
  if (xa.ndim() != 1 || xa.shape(0) < 1 || ua.ndim() != 1 || ua.shape(0) < 1) {
    throw py::value_error("x_nominal, u_nominal: expected 1-d arrays (n,) and (m,)");
  }
  const long n = xa.shape(0), m = ua.shape(0);
  if (!(dt > 0.0) || !std::isfinite(dt)) {
    throw py::value_error("dt: expected the model's step in s (> 0)");
  }
  auto dynamics =
      std::make_shared<PythonDynamics>(f, jacobian, static_cast<int>(n), static_cast<int>(m));
  ControlLoopSpec box;
  SetInputBox(u_lower, u_upper, m, &box);
  ControlLoopSpec spec = PythonModelLoopSpec(
      dynamics, model_name, VectorArg(x_nominal, "x_nominal", n).map(),
      VectorArg(u_nominal, "u_nominal", m).map(), dt, box.input_lower, box.input_upper);
  spec.relinearize = relinearize;
  return FromSpec<T>(type, spec, Q, R, N, state_bounds, Qf, settings_obj, database, relinearize);
}

template <class T>
T* FromSpec(const std::string& type, const ControlLoopSpec& spec, const py::handle& Q,
            const py::handle& R, int N, const py::handle& state_bounds, const py::handle& Qf,
            const py::handle& settings_obj, const py::handle& database, bool relinearize) {
  const long n = spec.model.A.rows(), m = spec.model.B.cols();
  py::dict settings;
  if (!settings_obj.is_none()) {
    if (!py::isinstance<py::dict>(settings_obj)) {
      throw py::type_error("settings: expected a dict of controller settings");
    }
    settings = settings_obj.attr("copy")();  // the caller's dict is left as it was
  }
  const auto put = [&settings](const char* key, const char* argument, const py::object& value) {
    if (settings.contains(key)) {
      throw py::value_error(std::string("settings: '") + key + "' is also given as the argument " +
                            argument + "; give it once");
    }
    settings[key] = value;
  };
  put("horizon", "N", py::int_(N));
  put("Q", "Q", Weight(Q, "Q", n));
  put("R", "R", Weight(R, "R", m));
  if (py::isinstance<py::str>(Qf)) {
    put("Qf", "Qf",
        py::reinterpret_borrow<py::object>(
            Qf));  // "dare" (the registry refuses any other word, naming Qf)
  } else if (!Qf.is_none()) {
    put("Qf", "Qf", Weight(Qf, "Qf", n));
  }
  if (!state_bounds.is_none()) {
    py::list list;
    for (const auto& e : state_bounds) {
      std::tuple<int, double, double> b;
      try {
        b = e.cast<std::tuple<int, double, double>>();
      } catch (const py::cast_error&) {
        throw py::type_error("state_bounds: expected (index, lower, upper) entries, got " +
                             py::repr(e).cast<std::string>());
      }
      py::dict d;
      d["index"] = std::get<0>(b);
      d["lower"] = std::get<1>(b);
      d["upper"] = std::get<2>(b);
      list.append(d);
    }
    put("state_bounds", "state_bounds", list);
  }
  if (!database.is_none()) put("database", "database", py::str(database));
  if ((type == "epc" || type == "robust_epc") && !settings.contains("worker")) {
    py::dict worker;
    worker["mode"] = "deterministic";
    worker["latency_s"] = 0.0;
    settings["worker"] = worker;
  }
  ConfigNode node = ToConfig(settings, "settings");
  std::unique_ptr<Controller> c;
  ExplicitBuildInterrupt interrupt;
  try {
    // A Python model is simulated from the database builder's threads, which take the GIL.
    py::gil_scoped_release release;
    c = ControllerRegistry::Instance().Create(type, spec, node);
  } catch (const ClRrtStopped& stopped) {
    interrupt.Raise(stopped);
  }
  node.CheckAllKeysUsed();
  Controller* raw = c.get();
  std::shared_ptr<Controller> owner(std::move(c));
  T* out = new T(owner, raw, spec, type, relinearize);
  out->set_origin("settings=" + py::repr(settings).cast<std::string>());
  return out;
}

/// Builds the controller of a scenario's loop as `epc run` would, keeping the plant, trajectory
/// and loop structure it was built with alive.
template <class T>
T FromScenario(const std::string& want_type, const std::string& scenario, const py::handle& loop,
               const py::handle& variant, const py::handle& overrides, bool quick,
               const py::handle& seed_obj) {
  const std::string path = ResolveScenario(scenario);
  const std::vector<std::string> all = RunOverrides(path, quick, overrides);
  auto parts = std::make_shared<ScenarioParts>();
  parts->root = LoadScenarioConfig(path, variant.is_none() ? "" : variant.cast<std::string>(), all);
  const ConfigNode& root = parts->root;
  if (root.Has("waiting_for")) {
    throw std::runtime_error(path + ": scenario is waiting for " +
                             root.Get<std::string>("waiting_for") + " (not runnable yet)");
  }
  std::uint64_t seed = static_cast<std::uint64_t>(root.Get<long>("seed", 0));
  if (!seed_obj.is_none()) seed = seed_obj.cast<std::uint64_t>();
  if (root.Has("metrics")) parts->metrics = root.Child("metrics");
  if (root.Has("disturbances")) {
    parts->disturbances = std::make_unique<ConfigNode>(root.Child("disturbances"));
  }
  parts->plant = PlantRegistry::Instance().Create(
      PlantContext{root.Child("plant"), parts->disturbances.get(), parts->metrics, seed});
  parts->trajectory = BuildScenarioTrajectory(root.Child("trajectory"), seed);
  parts->control = root.Child("control");
  const std::string structure =
      parts->control.Get<std::string>("structure", parts->plant.default_structure);
  ExplicitBuildInterrupt interrupt;  // the structure builds its loops' databases
  try {
    py::gil_scoped_release release;
    parts->structure = StructureRegistry::Instance().Create(
        structure, StructureContext{parts->control, parts->plant, *parts->trajectory.trajectory});
  } catch (const ClRrtStopped& stopped) {
    interrupt.Raise(stopped);
  }
  const std::vector<ControlLoop*> loops = parts->structure->loops();
  ControlLoop* chosen = loops.back();
  std::string known;
  for (ControlLoop* l : loops)
    known += (known.empty() ? "" : ", ") + l->name() + " (" + l->type() + ")";
  if (!loop.is_none()) {
    const std::string name = loop.cast<std::string>();
    chosen = nullptr;
    for (ControlLoop* l : loops) {
      if (l->name() == name) chosen = l;
    }
    if (chosen == nullptr) {
      throw py::value_error("loop: scenario '" + scenario + "' has no loop '" + name +
                            "' (loops: " + known + ")");
    }
  }
  if (!want_type.empty() && chosen->type() != want_type) {
    throw py::value_error("scenario '" + scenario + "': loop '" + chosen->name() + "' runs " +
                          chosen->type() + ", not " + want_type + " (loops: " + known + ")");
  }
  return T(parts, &chosen->controller(), chosen->spec(), chosen->type());
}

constexpr const char* kComputeDoc =
    R"doc(compute(x, reference, covariance=None, reference_input=None, context=None, time=0.0, measurement_matrix=None, measurement_covariance=None) -> (u, info)

One control step. x: state estimate (n,). reference: (n, N) window r_1..r_N of absolute states,
or (n,) held over the horizon. covariance: (n, n) state covariance or None. reference_input:
(m, N) nominal inputs along the reference or None. context: what a context-conditioned learner
reads (see the loop's context names) or None. measurement_matrix (k, n) and
measurement_covariance (k, k): the estimator's sensor C and the covariance V of its last
measurement, which Robust EPC propagates (5.3); both or neither. Returns the command u (m,), always finite, and
info: {"status": "ok" | "intermediate" | "fallback" | "bad_estimate", "controller_index": the
database element used (-1: none), "time_us": wall time of the call, "qp_iterations",
"candidates", for adaptive controllers "disturbance_estimate" (m,), and for Robust EPC
"tube_input_delta" (m,), the tightening of the current command (5.8), and
"tube_emptied_inputs", the inputs whose whole interval it consumed (a RuntimeWarning says so
once)}. Raises ValueError /
TypeError naming a wrongly shaped or typed argument. The GIL is released while it computes.)doc";

constexpr const char* kArraysDoc =
    R"doc((A, B, c, Q, R, N, *, dt, u_lower=None, u_upper=None, state_bounds=None, Qf=None, x_nominal=None, u_nominal=None, model_name="custom", settings=None)

The MPC problem (4.2) on the affine model x_{k+1} - x* = A (x_k - x*) + B (u_k - u*) + c with
horizon N and prediction step dt (s): Q (n, n) or its diagonal (n,), R (m, m) or (m,), terminal
weight Qf (default Q); u_lower, u_upper (m,) the actuator box (default unbounded);
state_bounds a list of (index, lower, upper) box bounds on x_k (absolute, +-inf allowed);
x_nominal, u_nominal the linearization point (default 0; u* is the safe command). `settings` takes
any other key of the controller's settings block in a scenario file (see the registry); every key
is checked, an unknown one raises epc.ConfigError.)doc";

template <class T, class Base>
py::class_<T, Base> BindKind(py::module_& m, const char* name, const std::string& type,
                             const std::string& doc) {
  py::class_<T, Base> c(m, name, doc.c_str());
  c.def(py::init([type](const py::object& A, const py::object& B, const py::object& c_,
                        const py::object& Q, const py::object& R, int N, double dt,
                        const py::object& u_lower, const py::object& u_upper,
                        const py::object& state_bounds, const py::object& Qf,
                        const py::object& x_nominal, const py::object& u_nominal,
                        const std::string& model_name, const py::object& settings,
                        const py::object& database) {
          return FromArrays<T>(type, A, B, c_, Q, R, N, dt, u_lower, u_upper, state_bounds, Qf,
                               x_nominal, u_nominal, model_name, settings, database);
        }),
        py::arg("A"), py::arg("B"), py::arg("c").none(true), py::arg("Q"), py::arg("R"),
        py::arg("N"), py::kw_only(), py::arg("dt"), py::arg("u_lower") = py::none(),
        py::arg("u_upper") = py::none(), py::arg("state_bounds") = py::none(),
        py::arg("Qf") = py::none(), py::arg("x_nominal") = py::none(),
        py::arg("u_nominal") = py::none(), py::arg("model_name") = "custom",
        py::arg("settings") = py::none(), py::arg("database") = py::none(),
        (std::string(name) + kArraysDoc).c_str());
  c.def("__repr__", [name](const T& self) { return self.Repr(name); });
  c.def_static(
      "from_dynamics",
      [type](const py::object& f, const py::object& x_nominal, const py::object& u_nominal,
             const py::object& Q, const py::object& R, int N, double dt, const py::object& jacobian,
             const py::object& u_lower, const py::object& u_upper, const py::object& state_bounds,
             const py::object& Qf, const std::string& model_name, const py::object& settings,
             const py::object& database, bool relinearize) {
        return FromDynamics<T>(type, f, x_nominal, u_nominal, Q, R, N, dt, jacobian, u_lower,
                               u_upper, state_bounds, Qf, model_name, settings, database,
                               relinearize);
      },
      py::arg("f"), py::arg("x_nominal"), py::arg("u_nominal"), py::arg("Q"), py::arg("R"),
      py::arg("N"), py::kw_only(), py::arg("dt"), py::arg("jacobian") = py::none(),
      py::arg("u_lower") = py::none(), py::arg("u_upper") = py::none(),
      py::arg("state_bounds") = py::none(), py::arg("Qf") = py::none(),
      py::arg("model_name") = "custom", py::arg("settings") = py::none(),
      py::arg("database") = py::none(), py::arg("relinearize") = false,
      py::return_value_policy::take_ownership,
      (std::string("from_dynamics(f, x_nominal, u_nominal, Q, R, N, *, dt, jacobian=None, "
                   "u_lower=None, u_upper=None, state_bounds=None, Qf=None, "
                   "model_name=\"custom\", settings=None, database=None, relinearize=False) -> ") +
       name +
       "\n\nThe controller on a nonlinear model written in Python: f(x, u) -> dx/dt (arrays (n,) "
       "and (m,)), integrated by RK4. The controller's affine model is the RK4 step's "
       "linearization about (x_nominal, u_nominal) at dt, its Jacobians from jacobian(x, u) -> "
       "(A_c, B_c) ((n, n), (n, m)) or from central differences of f. relinearize=True "
       "linearizes about (x, the last command) before every compute() (successive "
       "linearization), and linearize() and simulate() use the model. The other arguments are "
       "the constructor's. An explicit_nmpc build (settings={\"build\": {...}}) simulates f "
       "from its threads, taking the GIL for each call: slow, but it works.")
          .c_str());
  c.def_static(
      "from_scenario",
      [type](const std::string& scenario, const py::object& loop, const py::object& variant,
             const py::object& overrides, bool quick, const py::object& seed) {
        T* out = new T(FromScenario<T>(type, scenario, loop, variant, overrides, quick, seed));
        out->set_origin(
            "scenario='" + scenario + "'" +
            (variant.is_none() ? "" : ", variant='" + variant.cast<std::string>() + "'"));
        return out;
      },
      py::arg("scenario"), py::arg("loop") = py::none(), py::arg("variant") = py::none(),
      py::arg("overrides") = py::none(), py::arg("quick") = false, py::arg("seed") = py::none(),
      py::return_value_policy::take_ownership,
      (std::string("from_scenario(scenario, loop=None, variant=None, overrides=None, quick=False, "
                   "seed=None) -> ") +
       name +
       "\n\nThe controller of a scenario's loop (default: the fastest, e.g. 'loop' or 'inner'), "
       "built as `epc run` builds it, on the loop's model (its linearize() and simulate() are "
       "the scenario's nominal model). variant and overrides ({dotted.key: value} or "
       "['key=value']) as for epc.run; quick as for epc.run (as `epc reproduce --quick`). Raises "
       "epc.ConfigError for a bad scenario, ValueError if the loop runs another controller.")
          .c_str());
  return c;
}

}  // namespace

void BindControllers(py::module_& m) {
  py::class_<PyController>(m, "Controller", R"doc(
A controller of epc built by the library's registry (controllers/registry.hpp) for one control
loop; epc.LinearMpc, epc.Epc and epc.ExplicitNmpc are its kinds, and from_scenario() of any kind
gives the controller a scenario's loop runs.
)doc")
      .def("compute", &PyController::Compute, py::arg("x"), py::arg("reference"),
           py::arg("covariance") = py::none(), py::arg("reference_input") = py::none(),
           py::arg("context") = py::none(), py::arg("time") = 0.0,
           py::arg("measurement_matrix") = py::none(),
           py::arg("measurement_covariance") = py::none(), kComputeDoc)
      .def("set_model", &PyController::SetModel, py::arg("A"), py::arg("B"),
           py::arg("c") = py::none(),
           "set_model(A, B, c=None) -> bool: successive linearization, the affine model in "
           "deviation coordinates about (x*, u*) from the next compute on. False (nothing "
           "changes) for controllers that keep a fixed model.")
      .def("linearize", &PyController::Linearize, py::arg("x"), py::arg("u"), py::arg("dt") = 0.0,
           "linearize(x, u, dt=0) -> (A, B, c): the loop's nonlinear model linearized about "
           "(x, u) at step dt (default the loop's), in deviation coordinates about (x*, u*); "
           "for controllers built with from_scenario.")
      .def("simulate", &PyController::Simulate, py::arg("x"), py::arg("u"), py::arg("duration"),
           "simulate(x, u, duration) -> x_next: the loop's nominal nonlinear model integrated "
           "over duration s with u held; for controllers built with from_scenario (when the loop "
           "provides it).")
      .def_property_readonly(
          "state_size", [](const PyController& c) { return c.controller().state_size(); }, "n")
      .def_property_readonly(
          "input_size", [](const PyController& c) { return c.controller().input_size(); }, "m")
      .def_property_readonly(
          "horizon", [](const PyController& c) { return c.controller().horizon(); },
          "N, the columns compute() expects in reference")
      .def_property_readonly("type", &PyController::type,
                             "registry name (linear_mpc, epc, explicit_nmpc, ...)")
      .def_property_readonly(
          "dt", [](const PyController& c) { return c.spec().dt; }, "prediction step, s")
      .def_property_readonly(
          "x_nominal", [](const PyController& c) { return ToNumpy(c.spec().x_nominal); }, "x*")
      .def_property_readonly(
          "u_nominal", [](const PyController& c) { return ToNumpy(c.spec().u_nominal); }, "u*")
      .def_property_readonly(
          "u_lower", [](const PyController& c) { return ToNumpy(c.spec().input_lower); },
          "actuator box, lower")
      .def_property_readonly(
          "u_upper", [](const PyController& c) { return ToNumpy(c.spec().input_upper); },
          "actuator box, upper")
      .def_property_readonly(
          "model",
          [](const PyController& c) {
            const AffineModel& a = c.spec().model;
            return py::make_tuple(ToNumpy(a.A), ToNumpy(a.B), ToNumpy(a.c));
          },
          "(A, B, c) the controller was built on")
      .def_property_readonly(
          "compute_times_us",
          [](const PyController& c) {
            const auto& t = c.controller().compute_times_us();
            return ToNumpy(Eigen::VectorXd(
                Eigen::Map<const Eigen::VectorXd>(t.data(), static_cast<Eigen::Index>(t.size()))));
          },
          "wall time of every compute so far, us")
      .def_property_readonly(
          "status_counts",
          [](const PyController& c) {
            py::dict d;
            const auto& s = c.controller().status_counts();
            for (std::size_t i = 0; i < s.size(); ++i) {
              d[ToString(static_cast<ControllerStatus>(i))] = s[i];
            }
            return d;
          },
          "how many computes returned each status");

  BindKind<PyLinearMpc, PyController>(
      m, "LinearMpc", "linear_mpc",
      "Linear MPC baseline: an online QP every step with soft state and hard input constraints "
      "(slack as in (3.12)-(3.13)), warm-started from the previous active set.\n\nLinearMpc");

  BindKind<PyEpc, PyController>(
      m, "Epc", "epc",
      "Experience-driven Predictive Control, Alg. 4.1 (Ch. 4): stored active sets of the "
      "condensed QP (4.3) with their affine laws (4.5)-(4.7), walked from the law applied "
      "last and its observed successors, then by importance (settings `search_order: "
      "importance` walks Alg. 4.1's order; both apply the same command); a "
      "miss uses the short-horizon soft MPC (3.12)-(3.13) while the full QP is solved and its "
      "active set stored. A `learner` block in settings adds model adaptation (Sect. 4.1.1). "
      "Built from arrays, the background solve runs deterministically with no latency (the "
      "active set learned on a miss is used from the next step) unless settings give a "
      "`worker`.\n\nEpc")
      .def(
          "save_database",
          [](const PyEpc& e, const std::string& path) {
            py::gil_scoped_release release;
            e.epc().SaveDatabase(path);
          },
          py::arg("path"),
          "save_database(path): writes the experience database in the file format of "
          "`epc run --db-out` (atomically).")
      .def(
          "load_database",
          [](PyEpc& e, const std::string& path) {
            py::gil_scoped_release release;
            std::lock_guard<std::mutex> lock(e.mutex());
            e.epc().LoadDatabase(path);
          },
          py::arg("path"),
          "load_database(path): replaces the database by a file of save_database or `epc run "
          "--db-out`. Raises ValueError naming the mismatch for a file of another model, "
          "horizon or constraint layout (the database is then unchanged), RuntimeError if it "
          "cannot be read.")
      .def(
          "wait_for_worker",
          [](PyEpc& e) {
            py::gil_scoped_release release;
            e.epc().WaitForWorker();
          },
          "wait_for_worker(): blocks until a background QP solve has finished (its active set "
          "is stored at the next compute).")
      .def_property_readonly(
          "database_size", [](const PyEpc& e) { return e.epc().database().size(); },
          "stored controllers (active sets)")
      .def_property_readonly(
          "last_hit", [](const PyEpc& e) { return e.epc().last_step().hit; },
          "the last compute applied a stored law")
      .def_property_readonly(
          "last_solution", [](const PyEpc& e) { return ToNumpy(e.epc().last_solution()); },
          "full input sequence (deviations, m N) of the last hit");

  BindKind<PyRobustEpc, PyEpc>(
      m, "RobustEpc", "robust_epc",
      "Robust EPC, Alg. 5.1 (Ch. 5): EPC on the chance-constrained tube MPC (5.10)-(5.11). "
      "Each compute propagates the belief (covariance, and the sensor's measurement_matrix and "
      "measurement_covariance when given) over the horizon with the ancillary gains (5.16), "
      "tightens the constraints by (5.7)-(5.8), starts from mu_0 (5.18) and adds the ancillary "
      "feedback (5.4). Settings: alpha (default 0.001), chi_square_dof (0: n), "
      "process_noise_std (n), tube (belief | fixed | set_propagation) with fixed_state_delta and "
      "fixed_input_delta for `fixed`, input_margin (belief: (5.8), the default | estimate: the "
      "estimate's deviation from the mean, which no unobserved direction grows), "
      "reuse_tolerance (default 0, recomputed every step as in the thesis; tau in (0, 1) keeps "
      "a tube at most 1 + tau wider than the exact one while it still covers the belief), "
      "split_groups (default true: the belief recursion runs per independent state group; "
      "false: the full n x n recursion), and "
      "every key of Epc.\n\nRobustEpc")
      .def_property_readonly(
          "tube",
          [](const PyRobustEpc& e) {
            const RobustEpc& r = e.robust();
            const ChanceConstraintTube& t = r.tube();
            py::dict d;
            d["type"] = std::string(ToString(t.settings().type));
            d["chi_square"] = t.chi_square();
            d["state_delta"] = ToNumpy(t.state_delta());
            d["input_delta"] = ToNumpy(t.input_delta());
            d["initial_state_delta"] = ToNumpy(t.initial_state_delta());
            py::list gains, covariances;
            for (const auto& S : t.gains()) gains.append(ToNumpy(S));
            for (const auto& P : t.covariances()) covariances.append(ToNumpy(P));
            d["gains"] = gains;
            d["covariances"] = covariances;
            d["saturated_rows"] = t.saturated_rows();
            d["reused_updates"] = t.reused_updates();
            d["first_empty_step"] = t.first_empty_step();
            d["initial_mean"] = ToNumpy(r.initial_mean());
            d["projected"] = r.last_step().projected;
            d["outside_nominal"] = r.last_step().outside_nominal;
            return d;
          },
          "the tube of the last compute: type, chi_square (chi^2_d(alpha)), state_delta "
          "(|S|, N; column k-1 tightens x_k), input_delta (m, N), initial_state_delta, gains "
          "S_0..S_{N-1} (m, n) with u = S_k (x - mu_k), covariances Sigma_0..Sigma_N, "
          "saturated_rows, reused_updates, first_empty_step, initial_mean mu_0, projected, "
          "outside_nominal");

  BindKind<PyExplicitNmpc, PyController>(
      m, "ExplicitNmpc", "explicit_nmpc",
      "Explicit adaptive NMPC, Alg. 6.2 (Ch. 6): a database of active sets from closed-loop RRT "
      "experience (Alg. 6.1) queried in Markov order, with a safety controller when the search "
      "finds none. From arrays it needs database=FILE (from `epc explicit-build`); "
      "from_scenario builds or loads the database as the scenario says.\n\nExplicitNmpc")
      .def_property_readonly(
          "database_size", [](const PyExplicitNmpc& e) { return e.nmpc().database().size(); },
          "stored controllers")
      .def(
          "save_database",
          [](const PyExplicitNmpc& e, const std::string& path) { e.nmpc().database().Save(path); },
          py::arg("path"),
          "save_database(path): the database in the file format of `epc explicit-build`.")
      .def_property_readonly(
          "totals",
          [](const PyExplicitNmpc& e) {
            const ExplicitTotals& t = e.nmpc().totals();
            py::dict d;
            d["queries"] = t.queries;
            d["hits"] = t.hits;
            d["safety_calls"] = t.safety_calls;
            d["candidates"] = t.candidates;
            d["budget_ended"] = t.budget_ended;
            d["query_us"] = t.query_us;
            return d;
          },
          "running totals of the queries (coverage = hits / queries)")
      .def_static(
          "build",
          [](py::args args, py::kwargs kwargs) {
            if (!kwargs.contains("build")) {
              throw py::type_error(
                  "build(): missing the keyword argument build={...} (Alg. "
                  "6.1's settings, e.g. sample_lower, sample_upper)");
            }
            py::dict settings;
            if (kwargs.contains("settings") && !kwargs["settings"].is_none()) {
              settings = kwargs["settings"].attr("copy")();
            }
            if (settings.contains("build")) {
              throw py::value_error("build: given both as build= and in settings; give it once");
            }
            settings["build"] = kwargs["build"];
            py::dict rest;
            for (const auto& item : kwargs) {
              const std::string key = item.first.cast<std::string>();
              if (key != "build" && key != "settings") rest[item.first] = item.second;
            }
            rest["settings"] = settings;
            const py::object cls = py::type::of<PyExplicitNmpc>();
            if (rest.contains("f")) return cls.attr("from_dynamics")(*args, **rest);
            return cls(*args, **rest);
          },
          "build(A, B, c, Q, R, N, *, dt, build, ...) or build(f=..., x_nominal=..., ..., "
          "build=...) -> ExplicitNmpc\n\nBuilds the database of a user's own problem now "
          "(Alg. 6.1): the constructor's arguments (or from_dynamics' when f= is given) with "
          "build={...} the builder's settings. Without a flat-output map the references are "
          "setpoints drawn in the state box: sample_lower and sample_upper have n entries; "
          "consecutive_covered (M), segment_s, max_branches, threads and seed as in a scenario. "
          "A linear model simulates itself.")
      .def(
          "export_c",
          [](PyExplicitNmpc& e, const std::string& dir, bool cached, double replay_s,
             const py::object& replay_lower, const py::object& replay_upper, double hold_s,
             std::uint64_t seed, double primal_tolerance, double dual_tolerance,
             double dependency_tolerance) {
            ExplicitCExportSettings settings;
            settings.cached = cached;
            settings.primal_tolerance = primal_tolerance;
            settings.dual_tolerance = dual_tolerance;
            settings.dependency_tolerance = dependency_tolerance;
            try {
              settings.Validate();
            } catch (const std::invalid_argument& ex) {
              throw py::value_error(ex.what());
            }
            if (!(replay_s >= 0.0) || !std::isfinite(replay_s)) {
              throw py::value_error("replay_s: expected a finite duration >= 0 s");
            }
            const ExplicitNmpc& nmpc = e.nmpc();
            const long n = nmpc.setup().problem.state_size;
            const ExplicitCExport exported(nmpc, settings);
            std::vector<ReplayQuery> records;
            if (replay_s > 0.0) {
              if (replay_lower.is_none() || replay_upper.is_none()) {
                throw py::value_error(
                    "replay_lower, replay_upper: replay_s > 0 needs the setpoint box (n,)");
              }
              records = RecordSetpointReplay(
                  nmpc, e.spec(), VectorArg(replay_lower, "replay_lower", n).map(),
                  VectorArg(replay_upper, "replay_upper", n).map(), replay_s, hold_s, seed);
            }
            exported.Write(dir, "epc.ExplicitNmpc.export_c", replay_s > 0.0 ? &records : nullptr,
                           {{"source", "epc.ExplicitNmpc.export_c"}});
            const py::object json = py::module_::import("json");
            const py::object file =
                py::module_::import("builtins").attr("open")(dir + "/export.json");
            py::object summary = json.attr("load")(file);
            file.attr("close")();
            return summary;
          },
          py::arg("dir"), py::arg("cached") = false, py::arg("replay_s") = 0.0,
          py::arg("replay_lower") = py::none(), py::arg("replay_upper") = py::none(),
          py::arg("hold_s") = 2.0, py::arg("seed") = 1, py::arg("primal_tolerance") = 1e-5,
          py::arg("dual_tolerance") = 1e-5, py::arg("dependency_tolerance") = 1e-3,
          "export_c(dir, cached=False, replay_s=0.0, replay_lower=None, replay_upper=None, "
          "hold_s=2.0, seed=1, primal_tolerance=1e-5, dual_tolerance=1e-5, "
          "dependency_tolerance=1e-3) -> dict\n\nThe database as C source for the "
          "microcontroller runtime (embedded/, Sect. 6.3), as `epc explicit-export` writes it: "
          "epc_database.{c,h}, epc_database_config.h and export.json (returned as a dict), "
          "checked by the runtime's epc_init. replay_s > 0 also records that long a closed loop "
          "(the model, or the affine model, following setpoints drawn in [replay_lower, "
          "replay_upper] and held hold_s each) for `epc explicit-replay-check` and the QEMU "
          "replay (embedded/scripts/replay.sh). Raises RuntimeError if the database is beyond "
          "the runtime (e.g. ordering other than markov or markov_simplified).");
}

}  // namespace epc::python
