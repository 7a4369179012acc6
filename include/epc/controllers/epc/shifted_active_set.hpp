#pragma once
/// @file
/// The receding-horizon shift of an active set (a candidate for the KKT test of Alg. 4.1).
///
/// The rows of (4.5) are stacked step by step: pair p < n_s is bounded state s = p mod |S| of the
/// prediction step k = p / |S| + 1 (k = 1..N), pair n_s + j is input i = j mod m of step
/// k = j / m (k = 0..N-1). Tracking a moving reference, the problem of the next control step is
/// the present one moved one step along the trajectory, so where a state or input bound binds
/// over a run of horizon steps, the run of the next step's optimum is the present run moved one
/// step earlier: every control step then crosses into a new critical region of (4.5)-(4.7) and
/// needs an active set the database may never have seen (a velocity bound binding over a run of
/// the N = 25 steps of Ch. 5, for instance, moves an end of the run every step). The shift by
/// `steps` maps the row of step k to step k - steps, drops the rows that leave the front of the
/// horizon, and repeats the last step's rows over the `steps` steps that enter at its end (the
/// bound binding at the end of the horizon is taken to keep binding beyond it).
///
/// The shifted set is only a guess: it is applied when, and only when, it passes the KKT test
/// (4.7) for the current data like any stored element, so the command is then the optimum of
/// (4.3) exactly as a stored law's would be.

#include <span>
#include <vector>

#include "epc/controllers/epc/experience_database.hpp"

namespace epc {

/// How the pairs of a ConstraintLayout are stacked over the horizon.
struct HorizonRows {
  int horizon = 0;         ///< N
  int bounded_states = 0;  ///< |S|: state pairs per prediction step (n_s = |S| N)
  int inputs = 0;          ///< m: input pairs per step (n_v = m N)
};

/// Writes to `shifted` the active set `rows` (sorted one-sided rows of `layout`) moved `steps`
/// (1..N) steps earlier as described in the file comment, sorted. Does not allocate when
/// `shifted` has capacity for 2 |rows| entries.
/// @returns false (and `shifted` empty) when `rows` is empty (its shift is itself) or the shift
///   has more rows than variables (it cannot be an independent active set); the shift of a
///   non-empty set may be the empty set (the unconstrained optimum).
bool ShiftActiveSet(std::span<const int> rows, const ConstraintLayout& layout,
                    const HorizonRows& horizon, int steps, std::vector<int>* shifted);

}  // namespace epc
