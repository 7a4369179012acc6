#pragma once
/// @file
/// Successor-first search order for EPC's database (beyond the thesis: Ch. 6's Markov ordering,
/// Sect. 6.1.4, applied to Alg. 4.1).
///
/// Alg. 4.1 walks the database by importance (the last use, most recent first). Along a
/// trajectory the next law is most often the one just applied or one that followed it before,
/// so, as the explicit NMPC's Markov chain does with its transition counts
/// @f$ \Phi_{ji} @f$, this order walks: the previous applied element, then its observed
/// successors by decreasing count, then every other element by importance. Only the order of
/// the walk changes; the KKT test decides a hit exactly as before, so both orders find an
/// optimal law whenever one is stored (possibly a different one when several certify the same
/// state, which the KKT conditions make equal in value).
///
/// Transitions are counted between consecutive hits (steps of the intermediate controller in
/// between are skipped). Each element keeps its `max_successors` most frequent successors; an
/// entry whose slot was refilled (ExperienceDatabase::generation) is ignored. `Observe` and
/// `Walk` do not allocate.

#include <span>
#include <string>
#include <vector>

#include "epc/controllers/epc/experience_database.hpp"

namespace epc {

/// How EPC orders its database search.
enum class SearchOrder {
  kImportance,  ///< Alg. 4.1: decreasing importance (the thesis)
  kSuccessors,  ///< the previous element, its successors by count, then importance (above)
};

/// Name of a SearchOrder ("importance", "successors").
const char* ToString(SearchOrder order);
/// @throws std::invalid_argument naming the known orders for an unknown name.
SearchOrder ParseSearchOrder(const std::string& name);

/// Transition counts between stored laws and the walk they give.
class SuccessorOrder {
 public:
  /// @throws std::invalid_argument unless capacity >= 1 and max_successors >= 1.
  SuccessorOrder(int capacity, int max_successors = 8);

  /// The element in `slot` was applied now: counts the transition from the previous applied
  /// element (if its slot still holds it) and makes `slot` the previous one.
  void Observe(const ExperienceDatabase& database, int slot);
  /// Forgets every count and the previous element.
  void Clear();

  /// The walk over `database`: the previous element, its successors by count, then the rest in
  /// order(). The span stays valid until the next call.
  std::span<const int> Walk(const ExperienceDatabase& database);

  /// Successors stored for `slot` that are still valid in `database` (tests and reports).
  int num_successors(const ExperienceDatabase& database, int slot) const;

 private:
  struct Entry {
    int slot = -1;
    unsigned generation = 0;
    long count = 0;
  };
  bool Valid(const ExperienceDatabase& database, const Entry& e) const;

  int capacity_, k_;
  std::vector<Entry> table_;       // capacity_ rows of k_ entries, each row by decreasing count
  std::vector<unsigned> row_gen_;  // generation of the slot when its row was last written
  std::vector<long> mark_;         // walk stamp per slot
  long stamp_ = 0;
  std::vector<int> walk_;
  int previous_ = -1;
  unsigned previous_gen_ = 0;
};

}  // namespace epc
