#pragma once
/// @file
/// The time series of a run: one row per control step, columns named by the plant (its state and
/// input names), the loop structure (status, database index, compute time, disturbance estimate
/// per loop) and the runner (time, lap, reference). Components write their values by column
/// index into the row being filled, so the stepping loop does not know which columns exist.
/// Written as `log.csv` (header line of column names, `%.9g` values).

#include <ostream>
#include <string>
#include <vector>

namespace epc {

/// Column-named, row-major table of doubles.
class RunLog {
 public:
  /// Adds a column and returns its index. @throws std::invalid_argument for a duplicate name or
  ///   once rows exist.
  int AddColumn(const std::string& name);
  /// Adds columns `prefix + name` for each name; returns the index of the first.
  int AddColumns(const std::vector<std::string>& names, const std::string& prefix = "");

  /// Reserves memory for `rows` rows.
  void Reserve(std::size_t rows);
  /// Appends a row of zeros and returns a pointer to it (valid until the next BeginRow).
  double* BeginRow();

  std::size_t rows() const { return columns_.empty() ? 0 : data_.size() / columns_.size(); }
  std::size_t cols() const { return columns_.size(); }
  const std::vector<std::string>& columns() const { return columns_; }
  bool Has(const std::string& name) const;
  /// Index of `name`. @throws std::invalid_argument naming the column if absent.
  int Index(const std::string& name) const;
  /// A copy of column `name`. @throws std::invalid_argument if absent.
  std::vector<double> Column(const std::string& name) const;
  double At(std::size_t row, int column) const { return data_[row * columns_.size() + column]; }

  /// CSV with a header line.
  void Write(std::ostream& out) const;

 private:
  std::vector<std::string> columns_;
  std::vector<double> data_;
};

}  // namespace epc
