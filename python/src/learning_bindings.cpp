// epc.Lwpr, epc.Issgpr and their settings: the perturbation learners of thesis Sect. 2.5 / 4.1.1
// (learning/) with update(x, y) and predict(x) -> (y, stddev) on numpy arrays.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>

#include "convert.hpp"
#include "epc/learning/issgpr.hpp"
#include "epc/learning/lwpr.hpp"

namespace epc::python {
namespace {

/// Settings struct T from an optional settings object and keyword overrides of its fields.
template <class T>
T SettingsFrom(const char* who, const py::handle& settings, const py::kwargs& kwargs) {
  py::object obj = py::cast(settings.is_none() ? T{} : settings.cast<T>());
  for (const auto& [key, value] : kwargs) {
    const std::string k = py::str(key);
    if (k.empty() || k[0] == '_' || !py::hasattr(obj, k.c_str())) {
      std::string known;
      for (const auto& a : py::module_::import("builtins").attr("dir")(obj)) {
        const std::string n = py::str(a);
        if (n[0] != '_') known += (known.empty() ? "" : ", ") + n;
      }
      throw py::value_error(std::string(who) + ": unknown setting '" + k + "' (known: " + known +
                            ")");
    }
    obj.attr(k.c_str()) = value;
  }
  return obj.template cast<T>();
}

/// update() and predict() for one sample or a batch (rows are samples).
template <class L>
void Update(L& l, const py::handle& x, const py::handle& y) {
  const py::array xa = AsFloatArray(x, "x");
  if (xa.ndim() == 2) {
    const MatrixArg X(x, "x", -1, l.num_inputs());
    const MatrixArg Y(y, "y", X.rows(), l.num_outputs());
    const auto Xm = X.map();
    const auto Ym = Y.map();
    py::gil_scoped_release release;
    Eigen::VectorXd xi(l.num_inputs()), yi(l.num_outputs());
    for (long i = 0; i < X.rows(); ++i) {
      xi = Xm.row(i).transpose();
      yi = Ym.row(i).transpose();
      l.Update(xi, yi);
    }
    return;
  }
  const VectorArg xv(x, "x", l.num_inputs());
  const VectorArg yv(y, "y", l.num_outputs());
  l.Update(xv.map(), yv.map());
}

template <class L>
py::tuple Predict(const L& l, const py::handle& x) {
  const py::array xa = AsFloatArray(x, "x");
  if (xa.ndim() == 2) {
    const MatrixArg X(x, "x", -1, l.num_inputs());
    const auto Xm = X.map();
    Eigen::MatrixXd mean(X.rows(), l.num_outputs()), sd(X.rows(), l.num_outputs());
    {
      py::gil_scoped_release release;
      Eigen::VectorXd xi(l.num_inputs()), mi(l.num_outputs()), si(l.num_outputs());
      for (long i = 0; i < X.rows(); ++i) {
        xi = Xm.row(i).transpose();
        l.Predict(xi, mi, si);
        mean.row(i) = mi.transpose();
        sd.row(i) = si.transpose();
      }
    }
    return py::make_tuple(ToNumpy(mean), ToNumpy(sd));
  }
  const VectorArg xv(x, "x", l.num_inputs());
  Eigen::VectorXd mean(l.num_outputs()), sd(l.num_outputs());
  l.Predict(xv.map(), mean, sd);
  return py::make_tuple(ToNumpy(mean), ToNumpy(sd));
}

constexpr const char* kUpdateDoc =
    "update(x, y): learns one sample, x of shape (num_inputs,) and y of shape (num_outputs,), or "
    "a batch, x of shape (k, num_inputs) and y of shape (k, num_outputs) (rows in order). "
    "Raises ValueError for wrong shapes or non-finite values.";
constexpr const char* kPredictDoc =
    "predict(x) -> (y, stddev): the prediction at x (num_inputs,) and its per-output predictive "
    "standard deviation, the learner's confidence (+inf where it has no information); for a "
    "batch x (k, num_inputs), two (k, num_outputs) arrays.";

}  // namespace

void BindLearning(py::module_& m) {
  py::class_<LwprSettings>(m, "LwprSettings",
                           "Settings of epc.Lwpr (learning/lwpr.hpp; the keys of a scenario's "
                           "learner.lwpr block).")
      .def(py::init([](const py::kwargs& kw) {
             return SettingsFrom<LwprSettings>("LwprSettings", py::none(), kw);
           }),
           "LwprSettings(**fields)")
      .def_readwrite("norm_in", &LwprSettings::norm_in, "input scaling (empty: ones)")
      .def_readwrite("norm_out", &LwprSettings::norm_out, "output scaling (empty: ones)")
      .def_readwrite("init_D", &LwprSettings::init_D, "initial distance metric init_D * I")
      .def_readwrite("init_D_matrix", &LwprSettings::init_D_matrix,
                     "full initial metric (empty: init_D * I)")
      .def_readwrite("init_alpha", &LwprSettings::init_alpha, "initial learning rate of M")
      .def_readwrite("w_gen", &LwprSettings::w_gen, "create a field below this activation")
      .def_readwrite("w_prune", &LwprSettings::w_prune, "prune overlap (1: never)")
      .def_readwrite("w_cutoff", &LwprSettings::w_cutoff, "activation below which a field is idle")
      .def_readwrite("penalty", &LwprSettings::penalty, "smoothness penalty gamma on D")
      .def_readwrite("init_lambda", &LwprSettings::init_lambda, "initial forgetting factor")
      .def_readwrite("final_lambda", &LwprSettings::final_lambda, "final forgetting factor")
      .def_readwrite("tau_lambda", &LwprSettings::tau_lambda, "forgetting annealing rate")
      .def_readwrite("init_S2", &LwprSettings::init_S2, "initial PLS statistics a_ss")
      .def_readwrite("add_threshold", &LwprSettings::add_threshold,
                     "add a projection when MSE_r / MSE_{r-1} falls below this")
      .def_readwrite("diag_only", &LwprSettings::diag_only, "diagonal distance metric")
      .def_readwrite("update_D", &LwprSettings::update_D, "adapt the distance metric")
      .def_readwrite("meta", &LwprSettings::meta, "meta-learn the learning rates")
      .def_readwrite("meta_rate", &LwprSettings::meta_rate, "meta-learning rate")
      .def_readwrite("max_receptive_fields", &LwprSettings::max_receptive_fields,
                     "cap on fields per output (a real-time safety limit)");

  py::class_<Lwpr>(m, "Lwpr", R"doc(
Locally Weighted Projection Regression (Vijayakumar, D'Souza, Schaal 2005), the perturbation
learner of thesis Sect. 2.5 / 4.1.1: Gaussian receptive fields, each a local linear model fitted
by incremental partial least squares; the prediction is their activation-weighted mean.
)doc")
      .def(py::init([](int num_inputs, int num_outputs, const py::object& settings,
                       const py::kwargs& kw) {
             return std::make_unique<Lwpr>(num_inputs, num_outputs,
                                           SettingsFrom<LwprSettings>("Lwpr", settings, kw));
           }),
           py::arg("num_inputs"), py::arg("num_outputs"), py::arg("settings") = py::none(),
           "Lwpr(num_inputs, num_outputs, settings=None, **fields): fields override "
           "LwprSettings (e.g. init_D=50). Raises ValueError for invalid dimensions or settings.")
      .def("update", &Update<Lwpr>, py::arg("x"), py::arg("y"), kUpdateDoc)
      .def("predict", &Predict<Lwpr>, py::arg("x"), kPredictDoc)
      .def_property_readonly("num_inputs", &Lwpr::num_inputs, "size of x")
      .def_property_readonly("num_outputs", &Lwpr::num_outputs, "size of y")
      .def_property_readonly("num_samples", &Lwpr::num_samples, "samples learned")
      .def_property_readonly(
          "num_receptive_fields", [](const Lwpr& l) { return l.num_receptive_fields(); },
          "receptive fields over all outputs")
      .def_property_readonly("num_trustworthy_fields", &Lwpr::num_trustworthy_fields,
                             "fields that predict (seen more than 2 num_inputs updates)")
      .def_property_readonly("settings", &Lwpr::settings, "the LwprSettings")
      .def("to_json", &Lwpr::ToJson, "to_json() -> str: the model with a checksum")
      .def_static(
          "from_json",
          [](const std::string& t) { return std::make_unique<Lwpr>(Lwpr::FromJson(t)); },
          py::arg("text"), "from_json(text) -> Lwpr. Raises RuntimeError for a damaged model.")
      .def("save", &Lwpr::Save, py::arg("path"), "save(path): writes to_json() to a file")
      .def_static(
          "load", [](const std::string& p) { return std::make_unique<Lwpr>(Lwpr::Load(p)); },
          py::arg("path"), "load(path) -> Lwpr. Raises RuntimeError naming the problem.");

  py::class_<IssgprSettings>(m, "IssgprSettings",
                             "Settings of epc.Issgpr (learning/issgpr.hpp; the keys of a "
                             "scenario's learner.issgpr block).")
      .def(py::init([](const py::kwargs& kw) {
             return SettingsFrom<IssgprSettings>("IssgprSettings", py::none(), kw);
           }),
           "IssgprSettings(**fields)")
      .def_readwrite("num_frequencies", &IssgprSettings::num_frequencies,
                     "random frequencies D (2D features)")
      .def_readwrite("length_scales", &IssgprSettings::length_scales,
                     "length scale per input (empty: ones)")
      .def_readwrite("signal_std", &IssgprSettings::signal_std, "sigma_f")
      .def_readwrite("noise_std", &IssgprSettings::noise_std, "sigma_n")
      .def_readwrite("norm_out", &IssgprSettings::norm_out, "output scaling (empty: ones)")
      .def_readwrite("seed", &IssgprSettings::seed, "seed of the frequency draws");

  py::class_<Issgpr>(m, "Issgpr", R"doc(
Incremental Sparse Spectrum Gaussian Process Regression (Gijsberts, Metta 2013), the second
perturbation learner of thesis Sect. 2.5 / 4.1.1: Bayesian linear regression on random Fourier
features of a squared-exponential kernel, O(D^2) per sample.
)doc")
      .def(py::init([](int num_inputs, int num_outputs, const py::object& settings,
                       const py::kwargs& kw) {
             return std::make_unique<Issgpr>(num_inputs, num_outputs,
                                             SettingsFrom<IssgprSettings>("Issgpr", settings, kw));
           }),
           py::arg("num_inputs"), py::arg("num_outputs"), py::arg("settings") = py::none(),
           "Issgpr(num_inputs, num_outputs, settings=None, **fields): fields override "
           "IssgprSettings (e.g. num_frequencies=50). Raises ValueError for invalid settings.")
      .def("update", &Update<Issgpr>, py::arg("x"), py::arg("y"), kUpdateDoc)
      .def("predict", &Predict<Issgpr>, py::arg("x"), kPredictDoc)
      .def_property_readonly("num_inputs", &Issgpr::num_inputs, "size of x")
      .def_property_readonly("num_outputs", &Issgpr::num_outputs, "size of y")
      .def_property_readonly("num_samples", &Issgpr::num_samples, "samples learned")
      .def_property_readonly("num_features", &Issgpr::num_features, "2 num_frequencies")
      .def_property_readonly("settings", &Issgpr::settings, "the IssgprSettings")
      .def("reset", &Issgpr::Reset, "reset(): forgets every sample (keeps the frequencies)")
      .def("to_json", &Issgpr::ToJson, "to_json() -> str: the model with a checksum")
      .def_static(
          "from_json",
          [](const std::string& t) { return std::make_unique<Issgpr>(Issgpr::FromJson(t)); },
          py::arg("text"), "from_json(text) -> Issgpr. Raises RuntimeError for a damaged model.")
      .def("save", &Issgpr::Save, py::arg("path"), "save(path): writes to_json() to a file")
      .def_static(
          "load", [](const std::string& p) { return std::make_unique<Issgpr>(Issgpr::Load(p)); },
          py::arg("path"), "load(path) -> Issgpr. Raises RuntimeError naming the problem.");
}

}  // namespace epc::python
