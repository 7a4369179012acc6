#pragma once
/// @file
/// A thesis finding checked against our runs over several seeds (`epc reproduce`).
///
/// A scenario's `thesis:` block lists what the thesis finds, one entry per claim:
/// @code
/// thesis:
///   findings:
///     - claim: "EPC-LWPR lowers the peak error in the region vs L1 (Fig. 4.7)"
///       thesis: "-26.8%"                       # the thesis's figure, as text
///       metric: region_position_error_peak_mean_m
///       lower: epc_lwpr_loose_limits            # this row's mean is expected below ...
///       than: l1_adaptive_loose_limits          # ... this row's
///       thesis_reduction: 0.268                 # optional: 1 - lower/than in the thesis
///       than_metric: ...                        # optional: compare with another metric (e.g.
///                                               # a late-half against an early-half figure)
///       sensitivity:                            # optional: parameters the thesis leaves open,
///         - {label: "low-pass cutoff", keys: [control.inner.settings.cutoff_hz,
///                                             control.inner.settings.learner.filter.cutoff_hz]}
///       cause: "..."                            # optional: the measured cause, shown when the
///                                               # verdict is not "reproduced"
///     - claim: "NPE holds the z-velocity limit (Fig. 3.5)"
///       metric: velocity_violation_count
///       row: npe                                # checked row (default: the file as written)
///       at_most: 0                              # or at_least:
/// @endcode
///
/// Verdicts (EvaluateFinding), from the per-seed values of the metric:
///  - `lower`/`than`: with d = mean(than) - mean(lower) and the standard error of the difference
///    se = sqrt(s_l^2/n_l + s_t^2/n_t), **reproduced** when d > 2 se and d > 0 and, if the thesis
///    gives a reduction, d / |mean(than)| >= half of it; **partly** when d > 0 otherwise;
///    **not reproduced** when d <= 0.
///  - `at_most`/`at_least`: **reproduced** when every seed satisfies the bound, **partly** when the
///    mean does, **not reproduced** otherwise.
/// A row or metric without samples gives **not run**.

#include <map>
#include <string>
#include <vector>

#include "epc/io/config.hpp"

namespace epc {

/// A parameter the thesis leaves unspecified: the keys (dotted, as in `--set`) that carry it in
/// the rows, each scaled where present.
struct FindingSensitivity {
  std::string label;
  std::vector<std::string> keys;
};

/// One thesis finding.
struct FindingSpec {
  enum class Kind { kLower, kAtMost, kAtLeast };
  std::string claim;
  std::string thesis;  ///< the thesis's figure, as text (may be empty)
  std::string metric;
  Kind kind = Kind::kLower;
  std::string row;  ///< kLower: the row expected lower; otherwise the row checked ("" = as written)
  std::string than;                ///< kLower: the row it is compared with
  std::string than_metric;         ///< kLower: the metric of `than` (empty: `metric`)
  double bound = 0.0;              ///< kAtMost / kAtLeast
  double thesis_reduction = -1.0;  ///< kLower: 1 - lower/than in the thesis; < 0 when not given
  std::vector<FindingSensitivity> sensitivity;
  std::string cause;  ///< the measured cause, for a verdict other than reproduced

  /// The rows whose runs the finding reads.
  std::vector<std::string> Rows() const;
};

/// Reads the `findings` list of a `thesis:` block; none when absent.
/// @throws ConfigError naming the entry and key (unknown row names are checked by the caller).
std::vector<FindingSpec> ParseFindings(const ConfigNode& thesis);

/// Per-row samples of metrics over seeds: row -> metric -> one value per seed.
using RowSamples = std::map<std::string, std::map<std::string, std::vector<double>>>;

/// The verdict and the figures behind it.
struct FindingResult {
  std::string verdict;  ///< "reproduced", "partly", "not reproduced" or "not run"
  std::string ours;     ///< our figure, e.g. "0.031 ± 0.002 vs 0.042 ± 0.003 (-26.2%, 5 seeds)"
  double relative_change = 0.0;  ///< kLower: mean(lower)/mean(than) - 1
};

/// Evaluates `spec` on `samples` (rules in the file comment).
FindingResult EvaluateFinding(const FindingSpec& spec, const RowSamples& samples);

/// Mean and sample standard deviation over seeds (0 for fewer than two values); metrics.hpp's
/// MeanStd is the population statistic of a time series.
struct SeedStats {
  double mean = 0.0;
  double std = 0.0;
  int count = 0;
};
SeedStats ComputeSeedStats(const std::vector<double>& values);

}  // namespace epc
