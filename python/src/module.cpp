// The extension module `epc._epc` and the argument conversions every binding file shares.
//
// Errors: std::invalid_argument becomes ValueError and std::runtime_error RuntimeError (pybind11's
// defaults, with the C++ message); ConfigError (a std::invalid_argument) becomes epc.ConfigError,
// a ValueError subclass, so `except ValueError` catches every bad-input error.
#include <cmath>
#include <cstdio>
#include <sstream>

#include "convert.hpp"
#include "epc/io/config.hpp"

namespace epc::python {

namespace {

std::string Describe(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  if (a.ndim() == 1) s << ",";
  s << ")";
  return s.str();
}

std::string Expect(long rows, long cols) {
  auto dim = [](long d) { return d < 0 ? std::string("any") : std::to_string(d); };
  return "(" + dim(rows) + ", " + dim(cols) + ")";
}

void AppendNumber(double v, std::string* out) {
  if (std::isnan(v)) {
    *out += ".nan";
  } else if (std::isinf(v)) {
    *out += v > 0 ? ".inf" : "-.inf";
  } else {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    std::string s = buf;
    // A YAML reader takes "1" as an integer, which a double-valued key also accepts; keep it.
    *out += s;
  }
}

// As deep as a scenario file may nest (the YAML reader refuses more): a list that contains
// itself would otherwise recurse until the stack overflows.
constexpr int kMaxSettingsDepth = 64;

void AppendYaml(const py::handle& v, const std::string& where, std::string* out, int depth = 0) {
  if (depth > kMaxSettingsDepth) {
    throw py::value_error(where + ": lists and dicts nested deeper than " +
                          std::to_string(kMaxSettingsDepth) +
                          " levels (one that contains itself?)");
  }
  if (v.is_none()) {
    *out += "~";
  } else if (py::isinstance<py::bool_>(v)) {
    *out += v.cast<bool>() ? "true" : "false";
  } else if (py::isinstance<py::int_>(v)) {
    *out += py::str(v).cast<std::string>();
  } else if (py::isinstance<py::float_>(v)) {
    AppendNumber(v.cast<double>(), out);
  } else if (py::isinstance<py::str>(v)) {
    // JSON string escapes are valid in a YAML double-quoted scalar.
    *out += py::module_::import("json").attr("dumps")(v).cast<std::string>();
  } else if (py::isinstance<py::dict>(v)) {
    *out += "{";
    bool first = true;
    for (const auto& [key, value] : v.cast<py::dict>()) {
      if (!py::isinstance<py::str>(key)) {
        throw py::type_error(where + ": keys must be strings, got " +
                             py::repr(key).cast<std::string>());
      }
      if (!first) *out += ", ";
      first = false;
      AppendYaml(key, where, out, depth + 1);
      *out += ": ";
      AppendYaml(value, where + "." + key.cast<std::string>(), out, depth + 1);
    }
    *out += "}";
  } else if (py::isinstance<py::array>(v) || py::hasattr(v, "tolist")) {
    // numpy arrays and numpy scalars.
    AppendYaml(v.attr("tolist")(), where, out, depth + 1);
  } else if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
    *out += "[";
    bool first = true;
    for (const auto& e : v) {
      if (!first) *out += ", ";
      first = false;
      AppendYaml(e, where, out, depth + 1);
    }
    *out += "]";
  } else {
    throw py::type_error(where + ": expected a number, string, bool, None, list or dict, got " +
                         py::str(v.get_type().attr("__name__")).cast<std::string>());
  }
}

}  // namespace

py::array AsFloatArray(const py::handle& obj, const char* name) {
  if (py::isinstance<py::array>(obj)) {
    py::array a = py::reinterpret_borrow<py::array>(obj);
    if (a.dtype().is(py::dtype::of<double>())) return a;  // read in place
    // Integer and other floating arrays convert to float64 as numpy's own functions do (a
    // copy); booleans, complex numbers and objects are refused rather than guessed at.
    const char kind = a.dtype().kind();
    if (kind != 'i' && kind != 'u' && kind != 'f') {
      throw py::type_error(std::string(name) + ": expected a real numeric array, got dtype " +
                           py::str(a.dtype()).cast<std::string>());
    }
    return py::module_::import("numpy").attr("asarray")(a, py::arg("dtype") = "float64");
  }
  if (!(py::isinstance<py::list>(obj) || py::isinstance<py::tuple>(obj) ||
        py::isinstance<py::float_>(obj) || py::isinstance<py::int_>(obj)) ||
      py::isinstance<py::bool_>(obj)) {
    throw py::type_error(std::string(name) +
                         ": expected a float64 array or a list of numbers, got " +
                         py::str(obj.get_type().attr("__name__")).cast<std::string>());
  }
  py::object np = py::module_::import("numpy");
  try {
    return np.attr("asarray")(obj, py::arg("dtype") = np.attr("float64"));
  } catch (py::error_already_set& e) {
    throw py::value_error(std::string(name) + ": not an array of numbers (" + e.what() + ")");
  }
}

MatrixArg::MatrixArg(const py::handle& obj, const char* name, long rows, long cols)
    : array_(AsFloatArray(obj, name)) {
  if (array_.ndim() != 2) {
    throw py::value_error(std::string(name) + ": expected a 2-D array of shape " +
                          Expect(rows, cols) + ", got shape " + Describe(array_));
  }
  rows_ = static_cast<long>(array_.shape(0));
  cols_ = static_cast<long>(array_.shape(1));
  if ((rows >= 0 && rows_ != rows) || (cols >= 0 && cols_ != cols)) {
    throw py::value_error(std::string(name) + ": expected shape " + Expect(rows, cols) + ", got " +
                          Describe(array_));
  }
  const auto s0 = array_.strides(0), s1 = array_.strides(1);
  const bool fortran = (s0 == static_cast<py::ssize_t>(sizeof(double)) || rows_ <= 1) &&
                       (s1 == static_cast<py::ssize_t>(rows_ * sizeof(double)) || cols_ <= 1);
  if (fortran) {
    data_ = static_cast<const double*>(array_.data());
    return;
  }
  copy_.resize(rows_, cols_);
  const char* base = static_cast<const char*>(array_.data());
  for (long j = 0; j < cols_; ++j) {
    for (long i = 0; i < rows_; ++i) {
      copy_(i, j) = *reinterpret_cast<const double*>(base + i * s0 + j * s1);
    }
  }
  data_ = copy_.data();
}

VectorArg::VectorArg(const py::handle& obj, const char* name, long size)
    : array_(AsFloatArray(obj, name)) {
  if (array_.ndim() != 1) {
    throw py::value_error(std::string(name) + ": expected a 1-D array of length " +
                          (size < 0 ? std::string("any") : std::to_string(size)) + ", got shape " +
                          Describe(array_));
  }
  size_ = static_cast<long>(array_.shape(0));
  if (size >= 0 && size_ != size) {
    throw py::value_error(std::string(name) + ": expected length " + std::to_string(size) +
                          ", got " + std::to_string(size_));
  }
  const auto s = array_.strides(0);
  if (s == static_cast<py::ssize_t>(sizeof(double)) || size_ <= 1) {
    data_ = static_cast<const double*>(array_.data());
    return;
  }
  copy_.resize(size_);
  const char* base = static_cast<const char*>(array_.data());
  for (long i = 0; i < size_; ++i) copy_(i) = *reinterpret_cast<const double*>(base + i * s);
  data_ = copy_.data();
}

py::array_t<double> ToNumpy(const Eigen::VectorXd& v) {
  py::array_t<double> a(v.size());
  std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return a;
}

py::array_t<double> ToNumpy(const Eigen::MatrixXd& m) {
  // Column-major, as Eigen stores it: numpy sees a Fortran-ordered array, which the bindings
  // take back without a copy.
  py::array_t<double, py::array::f_style> a({m.rows(), m.cols()});
  std::copy(m.data(), m.data() + m.size(), a.mutable_data());
  return a;
}

std::string ToYaml(const py::handle& value, const std::string& where) {
  std::string out;
  AppendYaml(value, where, &out);
  return out;
}

ConfigNode ToConfig(const py::handle& value, const std::string& source) {
  if (value.is_none()) return ConfigNode::LoadString("{}", source);
  if (!py::isinstance<py::dict>(value)) {
    throw py::type_error(source + ": expected a dict, got " +
                         py::str(value.get_type().attr("__name__")).cast<std::string>());
  }
  return ConfigNode::LoadString(ToYaml(value, source), source);
}

std::vector<std::string> ToOverrides(const py::handle& value) {
  std::vector<std::string> out;
  if (value.is_none()) return out;
  if (py::isinstance<py::dict>(value)) {
    for (const auto& [key, v] : value.cast<py::dict>()) {
      if (!py::isinstance<py::str>(key)) {
        throw py::type_error("overrides: keys must be dotted key strings, got " +
                             py::repr(key).cast<std::string>());
      }
      const std::string k = key.cast<std::string>();
      out.push_back(k + "=" + ToYaml(v, "overrides." + k));
    }
    return out;
  }
  if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value)) {
    for (const auto& e : value) {
      if (!py::isinstance<py::str>(e)) {
        throw py::type_error("overrides: expected 'key=value' strings, got " +
                             py::repr(e).cast<std::string>());
      }
      out.push_back(e.cast<std::string>());
    }
    return out;
  }
  throw py::type_error("overrides: expected a dict {dotted.key: value} or a list of 'key=value'");
}

}  // namespace epc::python

PYBIND11_MODULE(_epc, m) {
  namespace py = pybind11;
  m.doc() =
      "epc: experience-driven predictive control (C++ core). Import the package `epc`, which "
      "re-exports everything here and adds epc.run() and epc.list_scenarios().";
  m.attr("__version__") = EPC_VERSION;
  py::register_exception<epc::ConfigError>(m, "ConfigError", PyExc_ValueError);
  epc::python::BindQp(m);
  epc::python::BindLearning(m);
  epc::python::BindControllers(m);
  epc::python::BindRunner(m);
}
