#include "epc/runner/run_log.hpp"

#include <algorithm>
#include <cstdio>
#include <stdexcept>

namespace epc {

int RunLog::AddColumn(const std::string& name) {
  if (!data_.empty()) throw std::invalid_argument("RunLog: column '" + name + "' added after rows");
  if (Has(name)) throw std::invalid_argument("RunLog: duplicate column '" + name + "'");
  columns_.push_back(name);
  return static_cast<int>(columns_.size()) - 1;
}

int RunLog::AddColumns(const std::vector<std::string>& names, const std::string& prefix) {
  const int first = static_cast<int>(columns_.size());
  for (const std::string& n : names) AddColumn(prefix + n);
  return first;
}

void RunLog::Reserve(std::size_t rows) { data_.reserve(rows * columns_.size()); }

double* RunLog::BeginRow() {
  data_.resize(data_.size() + columns_.size(), 0.0);
  return data_.data() + data_.size() - columns_.size();
}

bool RunLog::Has(const std::string& name) const {
  return std::find(columns_.begin(), columns_.end(), name) != columns_.end();
}

int RunLog::Index(const std::string& name) const {
  const auto it = std::find(columns_.begin(), columns_.end(), name);
  if (it == columns_.end()) throw std::invalid_argument("RunLog: no column '" + name + "'");
  return static_cast<int>(it - columns_.begin());
}

std::vector<double> RunLog::Column(const std::string& name) const {
  const int c = Index(name);
  std::vector<double> out(rows());
  for (std::size_t r = 0; r < out.size(); ++r) out[r] = At(r, c);
  return out;
}

void RunLog::Write(std::ostream& o) const {
  for (std::size_t c = 0; c < columns_.size(); ++c) o << (c ? "," : "") << columns_[c];
  o << '\n';
  char buf[32];
  for (std::size_t r = 0; r < rows(); ++r) {
    for (std::size_t c = 0; c < columns_.size(); ++c) {
      std::snprintf(buf, sizeof buf, "%.9g", data_[r * columns_.size() + c]);
      o << (c ? "," : "") << buf;
    }
    o << '\n';
  }
}

}  // namespace epc
