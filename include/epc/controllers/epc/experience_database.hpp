#pragma once
/// @file
/// The EPC controller database @f$ \mathcal{M} @f$ of Alg. 4.1 (Ch. 4.1.3).
///
/// An element is an active set @f$ a @f$ of the condensed QP (4.3): the sorted one-sided row
/// indices in the row order of (4.5),
/// @f[ \Gamma = [\mathcal{S}\mathcal{B};\, -\mathcal{S}\mathcal{B};\, I;\, -I], @f]
/// i.e. rows @f$ [0, n_s) @f$ are state upper bounds, @f$ [n_s, 2n_s) @f$ state lower bounds,
/// @f$ [2n_s, 2n_s + n_v) @f$ input upper bounds and @f$ [2n_s + n_v, 2n_s + 2n_v) @f$ input lower
/// bounds (@f$ n_s = |S| N @f$, @f$ n_v = m N @f$). As (4.5)-(4.7) show, the active set is all that
/// has to be stored: the affine law and its KKT certificate are rebuilt from the current
/// @f$ (A, B, \tilde c) @f$. Each element also carries its importance (the last time it was used,
/// Sect. 3.1.2) and usage statistics, and, as a derived cache that is never persisted, the
/// precomputed law of KktQuery for one model version.
///
/// Elements live in fixed slots (a slot index is stable while the element exists); `order()` lists
/// the occupied slots by decreasing importance. A hit moves its element to the front
/// (importance = now, which keeps the order sorted because time does not decrease); a new element
/// enters at the front; when the table is full, the last (least important) element is evicted.
/// `Touch` does not allocate; `Insert` (the named growth call) may.

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

namespace epc {

/// The row layout of (4.5) for a problem with `num_state_rows` = |S| N rows of S B and
/// `num_variables` = m N inputs. Constraints come in pairs (upper and lower side of one row of
/// [S B; I]); pair p < n_s is state row p, pair n_s + j is input j.
struct ConstraintLayout {
  int num_state_rows = 0;  ///< n_s
  int num_variables = 0;   ///< n_v

  int num_pairs() const { return num_state_rows + num_variables; }
  /// One-sided rows: 2 (n_s + n_v).
  int num_rows() const { return 2 * num_pairs(); }
  /// The pair (row of [S B; I]) a one-sided row belongs to.
  int PairOf(int row) const {
    if (row < 2 * num_state_rows) return row < num_state_rows ? row : row - num_state_rows;
    const int j = row - 2 * num_state_rows;
    return num_state_rows + (j < num_variables ? j : j - num_variables);
  }
  /// True for an upper-bound row (Gamma row = +[S B; I] row).
  bool IsUpper(int row) const {
    if (row < 2 * num_state_rows) return row < num_state_rows;
    return row - 2 * num_state_rows < num_variables;
  }
  /// The one-sided row of pair p, side `upper`.
  int RowOf(int pair, bool upper) const {
    if (pair < num_state_rows) return upper ? pair : num_state_rows + pair;
    const int j = pair - num_state_rows;
    return 2 * num_state_rows + (upper ? j : num_variables + j);
  }

  /// Empty string if `rows` is a valid active set (strictly increasing, in range, at most one side
  /// per pair, at most n_v rows); otherwise why not.
  std::string Check(std::span<const int> rows) const;
};

/// One experience: an active set and what we know about its use.
struct ExperienceElement {
  std::vector<int> rows;    ///< sorted one-sided row indices (the active set a)
  double importance = 0.0;  ///< last use (insertion or hit) time, s
  double created = 0.0;     ///< insertion time, s
  long hits = 0;            ///< KKT hits so far
  double last_hit = 0.0;    ///< time of the last hit (meaningful when hits > 0)

  // ---- derived, never persisted ----
  std::vector<int> pair;  ///< pair of each active row
  Eigen::VectorXd sign;   ///< +1 (upper) / -1 (lower) of each active row
  /// Model version the precomputed law below belongs to; -1 when there is none.
  long law_version = -1;
  /// M_aa^-1 = (Gamma_a H^-1 Gamma_a')^-1 (|a| x |a|): lambda_a = -Minv s_a (see KktQuery).
  Eigen::MatrixXd Minv;
  /// Pairs not in the active set, increasing (n_s + n_v - |a| of them).
  std::vector<int> inactive;
  /// R = G_in H^-1 Gamma_a' Minv ((n_s + n_v - |a|) x |a|): y_in = y0_in + R s_a.
  Eigen::MatrixXd R;
  /// Position in `inactive` of the pair that rejected this element last; -1 for none.
  int last_violated = -1;
  /// Active row whose multiplier rejected this element last; -1 for none.
  int last_dual = -1;
  /// Pair that rejected this element on the setup path last; -1 for none.
  int last_violated_pair = -1;

  int size() const { return static_cast<int>(rows.size()); }
  /// Sets the active set `rows` (sorted one-sided rows of `layout`) with its pairs and signs,
  /// and drops any law derived from the previous rows. Keeps the usage statistics.
  void SetRows(std::span<const int> active, const ConstraintLayout& layout);
};

/// Result of ExperienceDatabase::Insert.
struct InsertResult {
  int slot = -1;         ///< slot of the (new or merged) element; -1 if rejected
  bool merged = false;   ///< the active set was already stored (importance refreshed)
  int evicted = -1;      ///< slot whose element was evicted to make room, or -1
  std::string rejected;  ///< non-empty (the reason) if the active set was invalid
};

/// The bounded, importance-ordered table of experiences.
class ExperienceDatabase {
 public:
  /// @throws std::invalid_argument if capacity < 1 or the layout is empty.
  ExperienceDatabase(ConstraintLayout layout, int capacity);

  /// Adds the active set `rows` with importance `time`, or refreshes the element that already has
  /// it (duplicates are merged). Evicts the least important element when full. May allocate.
  InsertResult Insert(std::span<const int> rows, double time);

  /// Records a hit of the element at `position` in order(): importance = last_hit = time, hits++,
  /// and moves it to the front. Does not allocate.
  void Touch(int position, double time);
  /// Position in order() of the occupied `slot`, or -1. Does not allocate.
  int PositionOf(int slot) const;
  /// Incremented whenever `slot` receives a new element or loses its element (Insert, eviction,
  /// Clear): what was learned about a slot holds while its generation is unchanged.
  unsigned generation(int slot) const { return generation_[static_cast<std::size_t>(slot)]; }

  /// Removes every element.
  void Clear();

  /// Occupied slots by decreasing importance.
  std::span<const int> order() const { return order_; }
  int size() const { return static_cast<int>(order_.size()); }
  int capacity() const { return capacity_; }
  const ConstraintLayout& layout() const { return layout_; }
  const ExperienceElement& element(int slot) const { return elements_[slot]; }
  ExperienceElement& mutable_element(int slot) { return elements_[slot]; }
  /// Slot of the element with exactly these rows, or -1.
  int Find(std::span<const int> rows) const;

 private:
  ConstraintLayout layout_;
  int capacity_;
  std::vector<ExperienceElement> elements_;  // capacity_ slots
  std::vector<char> used_;
  std::vector<unsigned> generation_;
  std::vector<int> order_;
  std::vector<int> free_;
};

}  // namespace epc
