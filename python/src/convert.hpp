#pragma once
// Shared by the binding files: numpy arguments checked by name and viewed without a copy where
// Eigen allows, Python values written as YAML for the strict ConfigNode readers, and the
// registration functions of each binding file.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <optional>
#include <string>

#include "epc/io/config.hpp"

namespace epc::python {

namespace py = pybind11;

/// A float64 matrix argument: a view of a Fortran-ordered (column-major) array, or a copy of any
/// other array, list or scalar. Keeps the array alive while viewed.
class MatrixArg {
 public:
  /// @param rows, cols expected shape; -1 accepts any. A 1-D argument is refused.
  /// @throws py::type_error for another dtype; py::value_error naming `name` for a wrong shape.
  MatrixArg(const py::handle& obj, const char* name, long rows = -1, long cols = -1);
  Eigen::Map<const Eigen::MatrixXd> map() const {
    return Eigen::Map<const Eigen::MatrixXd>(data_, rows_, cols_);
  }
  long rows() const { return rows_; }
  long cols() const { return cols_; }
  bool copied() const { return copy_.size() > 0 || rows_ * cols_ == 0; }

 private:
  py::array array_;
  Eigen::MatrixXd copy_;
  const double* data_ = nullptr;
  long rows_ = 0, cols_ = 0;
};

/// A float64 vector argument (1-D, contiguous: a view; else a copy).
class VectorArg {
 public:
  /// @param size expected length; -1 accepts any.
  VectorArg(const py::handle& obj, const char* name, long size = -1);
  Eigen::Map<const Eigen::VectorXd> map() const {
    return Eigen::Map<const Eigen::VectorXd>(data_, size_);
  }
  long size() const { return size_; }

 private:
  py::array array_;
  Eigen::VectorXd copy_;
  const double* data_ = nullptr;
  long size_ = 0;
};

/// A float64 array of `obj` with a dtype check naming `name` (lists and scalars are converted).
py::array AsFloatArray(const py::handle& obj, const char* name);

/// A numpy copy of an Eigen vector or matrix (owned by Python).
py::array_t<double> ToNumpy(const Eigen::VectorXd& v);
py::array_t<double> ToNumpy(const Eigen::MatrixXd& m);

/// `value` (dict, list, tuple, numpy array, str, bool, int, float, None) as YAML flow text, so
/// the library's strict readers see Python settings exactly as they would see a scenario file
/// (floats with 17 significant digits, so they read back bit-identical).
/// @throws py::type_error naming `where` for a value of another type.
std::string ToYaml(const py::handle& value, const std::string& where);

/// A ConfigNode of a Python mapping (None: an empty mapping); `source` names it in messages.
ConfigNode ToConfig(const py::handle& value, const std::string& source);

/// `key=value` overrides from a mapping {dotted key: value} or a list of "key=value" strings.
std::vector<std::string> ToOverrides(const py::handle& value);

/// The scenario folder: $EPC_SCENARIO_DIR, the scenarios/ installed with the module (the wheel's
/// epc/data/, or share/epc of `make install`), or the source tree's (the build tree's module).
std::string ScenarioDirectory();

/// A scenario file from a name ("pendulum_swing", looked up in ScenarioDirectory()) or a path.
/// @throws ConfigError naming both places tried.
std::string ResolveScenario(const std::string& name_or_path);

/// The overrides a run applies: the scenario's `quick:` list when `quick`, then `overrides`.
std::vector<std::string> RunOverrides(const std::string& path, bool quick,
                                      const py::handle& overrides);

void BindQp(py::module_& m);
void BindLearning(py::module_& m);
void BindControllers(py::module_& m);
void BindRunner(py::module_& m);

}  // namespace epc::python
