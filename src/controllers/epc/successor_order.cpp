#include "epc/controllers/epc/successor_order.hpp"

#include <string>
#include <utility>

#include "epc/core/check.hpp"

namespace epc {

const char* ToString(SearchOrder order) {
  switch (order) {
    case SearchOrder::kImportance:
      return "importance";
    case SearchOrder::kSuccessors:
      return "successors";
  }
  return "unknown";
}

SearchOrder ParseSearchOrder(const std::string& name) {
  for (SearchOrder o : {SearchOrder::kImportance, SearchOrder::kSuccessors}) {
    if (name == ToString(o)) return o;
  }
  EPC_CHECK(false, "search order must be 'importance' or 'successors', got '" << name << "'");
  return SearchOrder::kImportance;
}

SuccessorOrder::SuccessorOrder(int capacity, int max_successors)
    : capacity_(capacity), k_(max_successors) {
  EPC_CHECK(capacity >= 1, "SuccessorOrder: capacity must be >= 1, got " << capacity);
  EPC_CHECK(max_successors >= 1,
            "SuccessorOrder: max_successors must be >= 1, got " << max_successors);
  const auto c = static_cast<std::size_t>(capacity);
  table_.assign(c * static_cast<std::size_t>(k_), Entry{});
  row_gen_.assign(c, 0u);
  mark_.assign(c, 0);
  walk_.reserve(c);
}

void SuccessorOrder::Clear() {
  std::fill(table_.begin(), table_.end(), Entry{});
  previous_ = -1;
}

bool SuccessorOrder::Valid(const ExperienceDatabase& database, const Entry& e) const {
  return e.slot >= 0 && e.count > 0 && database.generation(e.slot) == e.generation;
}

void SuccessorOrder::Observe(const ExperienceDatabase& database, int slot) {
  EPC_ASSERT(slot >= 0 && slot < capacity_);
  const int from = previous_;
  previous_ = slot;
  const unsigned from_gen = previous_gen_;
  previous_gen_ = database.generation(slot);
  if (from < 0 || from == slot || database.generation(from) != from_gen) return;
  const auto f = static_cast<std::size_t>(from);
  Entry* row = &table_[f * static_cast<std::size_t>(k_)];
  if (row_gen_[f] != from_gen) {  // the row belonged to an earlier element of this slot
    for (int i = 0; i < k_; ++i) row[i] = Entry{};
    row_gen_[f] = from_gen;
  }
  const unsigned to_gen = database.generation(slot);
  int at = -1;
  for (int i = 0; i < k_; ++i) {
    if (row[i].slot == slot && row[i].generation == to_gen) {
      at = i;
      break;
    }
  }
  if (at < 0) {  // a new successor replaces the last entry (the least counted, or a stale one)
    at = k_ - 1;
    for (int i = 0; i < k_; ++i) {
      if (!Valid(database, row[i])) {
        at = i;
        break;
      }
    }
    row[at] = Entry{slot, to_gen, 0};
  }
  ++row[at].count;
  while (at > 0 && (!Valid(database, row[at - 1]) || row[at - 1].count < row[at].count)) {
    std::swap(row[at - 1], row[at]);  // keep the row by decreasing count
    --at;
  }
}

std::span<const int> SuccessorOrder::Walk(const ExperienceDatabase& database) {
  const std::span<const int> order = database.order();
  if (previous_ < 0 || database.generation(previous_) != previous_gen_) return order;
  ++stamp_;
  walk_.clear();
  const auto add = [&](int slot) {
    if (mark_[static_cast<std::size_t>(slot)] == stamp_) return;
    mark_[static_cast<std::size_t>(slot)] = stamp_;
    walk_.push_back(slot);
  };
  add(previous_);
  const auto p = static_cast<std::size_t>(previous_);
  if (row_gen_[p] == previous_gen_) {
    const Entry* row = &table_[p * static_cast<std::size_t>(k_)];
    for (int i = 0; i < k_; ++i) {
      if (Valid(database, row[i])) add(row[i].slot);
    }
  }
  for (int slot : order) add(slot);
  return walk_;
}

int SuccessorOrder::num_successors(const ExperienceDatabase& database, int slot) const {
  const auto s = static_cast<std::size_t>(slot);
  if (row_gen_[s] != database.generation(slot)) return 0;
  int n = 0;
  const Entry* row = &table_[s * static_cast<std::size_t>(k_)];
  for (int i = 0; i < k_; ++i) n += Valid(database, row[i]) ? 1 : 0;
  return n;
}

}  // namespace epc
