#include "epc/controllers/epc/experience_database.hpp"

#include <algorithm>
#include <sstream>

#include "epc/core/check.hpp"
#include "epc/core/failsafe_eigen.hpp"

namespace epc {

void ExperienceElement::SetRows(std::span<const int> active, const ConstraintLayout& layout) {
  if (active.data() != rows.data()) rows.assign(active.begin(), active.end());
  pair.resize(rows.size());
  FailsafeResize(&sign, static_cast<Eigen::Index>(rows.size()));
  for (std::size_t i = 0; i < rows.size(); ++i) {
    pair[i] = layout.PairOf(rows[i]);
    sign[static_cast<Eigen::Index>(i)] = layout.IsUpper(rows[i]) ? 1.0 : -1.0;
  }
  law_version = -1;
  last_violated = -1;
  last_dual = -1;
  last_violated_pair = -1;
}

std::string ConstraintLayout::Check(std::span<const int> rows) const {
  std::ostringstream why;
  if (static_cast<int>(rows.size()) > num_variables) {
    why << "active set has " << rows.size() << " rows, more than the " << num_variables
        << " variables (it cannot be linearly independent)";
    return why.str();
  }
  std::vector<char> seen(static_cast<std::size_t>(num_pairs()), 0);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (rows[i] < 0 || rows[i] >= num_rows()) {
      why << "row " << rows[i] << " is outside [0, " << num_rows() << ")";
      return why.str();
    }
    if (i > 0 && rows[i] <= rows[i - 1]) {
      why << "rows must be strictly increasing (" << rows[i - 1] << " then " << rows[i] << ")";
      return why.str();
    }
    char& s = seen[static_cast<std::size_t>(PairOf(rows[i]))];
    if (s) {
      why << "rows " << RowOf(PairOf(rows[i]), true) << " and " << RowOf(PairOf(rows[i]), false)
          << " are both sides of one constraint";
      return why.str();
    }
    s = 1;
  }
  return {};
}

ExperienceDatabase::ExperienceDatabase(ConstraintLayout layout, int capacity)
    : layout_(layout), capacity_(capacity) {
  EPC_CHECK(capacity >= 1, "ExperienceDatabase: capacity must be >= 1, got " << capacity);
  EPC_CHECK(layout.num_variables >= 1 && layout.num_state_rows >= 0,
            "ExperienceDatabase: layout needs num_variables >= 1 and num_state_rows >= 0");
  elements_.resize(static_cast<std::size_t>(capacity));
  used_.assign(static_cast<std::size_t>(capacity), 0);
  generation_.assign(static_cast<std::size_t>(capacity), 0u);
  order_.reserve(static_cast<std::size_t>(capacity));
  Clear();
}

void ExperienceDatabase::Clear() {
  order_.clear();
  free_.clear();
  for (int s = capacity_ - 1; s >= 0; --s) free_.push_back(s);
  std::fill(used_.begin(), used_.end(), 0);
  for (unsigned& g : generation_) ++g;
  for (ExperienceElement& e : elements_) e = ExperienceElement{};
}

int ExperienceDatabase::PositionOf(int slot) const {
  const auto it = std::find(order_.begin(), order_.end(), slot);
  return it == order_.end() ? -1 : static_cast<int>(it - order_.begin());
}

int ExperienceDatabase::Find(std::span<const int> rows) const {
  for (int slot : order_) {
    const std::vector<int>& r = elements_[slot].rows;
    if (r.size() == rows.size() && std::equal(r.begin(), r.end(), rows.begin())) return slot;
  }
  return -1;
}

InsertResult ExperienceDatabase::Insert(std::span<const int> rows, double time) {
  InsertResult result;
  result.rejected = layout_.Check(rows);
  if (!result.rejected.empty()) return result;
  const int existing = Find(rows);
  if (existing >= 0) {
    const auto it = std::find(order_.begin(), order_.end(), existing);
    std::rotate(order_.begin(), it, it + 1);
    elements_[existing].importance = std::max(elements_[existing].importance, time);
    result.slot = existing;
    result.merged = true;
    return result;
  }
  if (free_.empty()) {
    result.evicted = order_.back();
    order_.pop_back();
    used_[result.evicted] = 0;
    ++generation_[static_cast<std::size_t>(result.evicted)];
    free_.push_back(result.evicted);
  }
  const int slot = free_.back();
  free_.pop_back();
  ExperienceElement& e = elements_[slot];
  e.SetRows(rows, layout_);
  e.importance = time;
  e.created = time;
  e.hits = 0;
  e.last_hit = 0.0;
  used_[slot] = 1;
  ++generation_[static_cast<std::size_t>(slot)];
  order_.insert(order_.begin(), slot);
  result.slot = slot;
  return result;
}

void ExperienceDatabase::Touch(int position, double time) {
  EPC_ASSERT(position >= 0 && position < size());
  const int slot = order_[position];
  ExperienceElement& e = elements_[slot];
  e.importance = time;
  e.last_hit = time;
  ++e.hits;
  std::rotate(order_.begin(), order_.begin() + position, order_.begin() + position + 1);
}

}  // namespace epc
