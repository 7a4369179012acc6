#include "epc/controllers/epc/shifted_active_set.hpp"

#include <algorithm>

#include "epc/core/check.hpp"

namespace epc {
namespace {

// Appends the row of (pair at step k, side) for every step k in [first, last].
void AppendSteps(int first, int last, int offset, int per_step, int within, bool upper,
                 const ConstraintLayout& layout, std::vector<int>* out) {
  for (int k = first; k <= last; ++k) {
    out->push_back(layout.RowOf(offset + k * per_step + within, upper));
  }
}

}  // namespace

bool ShiftActiveSet(std::span<const int> rows, const ConstraintLayout& layout,
                    const HorizonRows& horizon, int steps, std::vector<int>* shifted) {
  const int N = horizon.horizon;
  EPC_ASSERT(horizon.bounded_states * N == layout.num_state_rows);
  EPC_ASSERT(horizon.inputs * N == layout.num_variables);
  EPC_ASSERT(steps >= 1 && steps <= N);
  shifted->clear();
  for (int row : rows) {
    const int pair = layout.PairOf(row);
    const bool upper = layout.IsUpper(row);
    const bool state = pair < layout.num_state_rows;
    const int offset = state ? 0 : layout.num_state_rows;
    const int per_step = state ? horizon.bounded_states : horizon.inputs;
    const int k = (pair - offset) / per_step;  // 0-based position in the horizon
    const int within = (pair - offset) % per_step;
    if (k >= steps)
      AppendSteps(k - steps, k - steps, offset, per_step, within, upper, layout, shifted);
    // The last step's rows also fill the steps entering at the end of the horizon.
    if (k == N - 1) AppendSteps(N - steps, N - 1, offset, per_step, within, upper, layout, shifted);
  }
  std::sort(shifted->begin(), shifted->end());
  // Steps k - steps and the entering ones are distinct positions, so no row repeats; the count
  // can still exceed the variables (rows entering at the end).
  if (static_cast<int>(shifted->size()) > layout.num_variables) {
    shifted->clear();
    return false;
  }
  return !rows.empty();
}

}  // namespace epc
