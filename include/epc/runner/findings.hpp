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
///       clamp_metric: ...                       # optional: `metric` is the figure before a
///                                               # saturation; this companion metric says how
///                                               # often/how much the saturation acted
///       figure: {signal: violation, thesis: "3.5", rows: [lqr]}  # optional: the overlay
///                                               # `epc reproduce` draws (FindingFigure)
///     - claim: "The database is as small as the thesis's (Table 6.1)"
///       metric: controllers_learned
///       row: markov
///       thesis_value: 268                       # the thesis's own figure, as a number
///       larger_by_at_most: 1.0                  # ours may exceed it by 100% (twice) at most
///       smaller_by_at_most: 0.5                 # ... and fall short of it by 50% at most
///                                               # (at least one of the two; the other side is
///                                               # then free)
/// @endcode
///
/// Independent trials. The seeds of a row are trials only where they give different runs: two
/// seeds are one trial when every simulated metric of the row (each metric with one value per
/// seed; wall-clock measurements, IsWallClockMetric, aside) is the same. A deterministic
/// scenario thus has 1 distinct run however many seeds it has, while a count that is 0 in five
/// different noisy runs has 5 (with only the checked metric known, distinct values are counted).
/// `ours` states both counts, e.g. "(5 seeds, 5 distinct)". The statistics below are over the
/// seeds (a row's seeds give either one run or, in practice, all different runs).
///
/// Verdicts (EvaluateFinding), from the per-seed values of the metric:
///  - `lower`/`than`, both rows with a single distinct run: **single run** (the seeds were not
///    trials); `ours` gives the direction ("lower" or "not lower") and the relative change.
///  - `lower`/`than` otherwise: Welch's test. With d = mean(than) - mean(lower), the standard
///    error se = sqrt(s_l^2/n_l + s_t^2/n_t) (n: seeds) and the Welch-Satterthwaite
///    degrees of freedom nu = se^4 / sum_i (s_i^2/n_i)^2 / (n_i - 1) (a row without spread, e.g.
///    a single distinct run against a varying row, adds nothing: nu comes from the varying row),
///    **reproduced** when d > t_{0.975, nu} se (one-sided 97.5%, i.e. a two-sided 95% interval
///    of the difference excludes 0; this replaces the former fixed d > 2 se) and, if the thesis
///    gives a reduction, d / |mean(than)| >= half of it; **partly** when d > 0 otherwise;
///    **not reproduced** when d <= 0. Where neither row spreads (se = 0, e.g. a count that is 0
///    in five different runs against one that is 3 in each), every trial differs by d: d > 0 is
///    significant.
///  - `at_most`/`at_least` on a row with a single distinct run: **single run**; `ours` says
///    whether the single value holds the bound.
///  - `at_most`/`at_least` otherwise: **reproduced** when every seed satisfies the bound,
///    **partly** when the mean does, **not reproduced** otherwise.
///  - `thesis_value` (compared with the thesis's own figure M): per seed the relative
///    difference (v - M) / |M| must lie in [-smaller_by_at_most, +larger_by_at_most] (a side not
///    given is unbounded). **reproduced** when every seed's does, **partly** when the mean's
///    does, **not reproduced** otherwise; a single distinct run gives **single run**. `ours`
///    says where ours lies, e.g. "ours 628 ± 0 vs thesis 268: larger by 134% (allowed: at most
///    +100%; held in 0 of 5 seeds, 5 distinct)".
///  - `clamp_metric`: the verdict is that of `metric` (the figure before the saturation, which
///    the clamp cannot make hold); `ours` adds the companion metric of each checked row, e.g.
///    "; clamp_steps: 3 ± 1", or says it has no samples (the verdict is unchanged).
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

/// The overlay `epc reproduce` draws for a finding (scripts/plot_overlay.py): the first seed of
/// every row the finding names, plus `rows`, in one axes. Without the `figure:` key the signal is
/// derived from the metric by the script (tracking error, the constrained column with its limit
/// for violation metrics, the disturbance estimate for rise times, ...).
struct FindingFigure {
  /// Empty (derived), a kind (tracking_error, cross_track, violation, disturbance, path),
  /// `error:COLUMN` or a comma-separated list of log columns, e.g. "py,pz" (Fig. 5.11).
  std::string signal;
  std::string thesis;             ///< the thesis figure it corresponds to, e.g. "4.7"
  std::vector<std::string> rows;  ///< rows drawn beside the finding's (the figure's others)
};

/// One thesis finding.
struct FindingSpec {
  enum class Kind { kLower, kAtMost, kAtLeast, kThesisValue };
  std::string claim;
  std::string thesis;  ///< the thesis's figure, as text (may be empty)
  std::string metric;
  Kind kind = Kind::kLower;
  std::string row;  ///< kLower: the row expected lower; otherwise the row checked ("" = as written)
  std::string than;                ///< kLower: the row it is compared with
  std::string than_metric;         ///< kLower: the metric of `than` (empty: `metric`)
  double bound = 0.0;              ///< kAtMost / kAtLeast
  double thesis_reduction = -1.0;  ///< kLower: 1 - lower/than in the thesis; < 0 when not given
  double thesis_value = 0.0;       ///< kThesisValue: the thesis's figure M (nonzero)
  /// kThesisValue: the largest relative excess (v - M)/|M| allowed; < 0 when unbounded.
  double larger_by_at_most = -1.0;
  /// kThesisValue: the largest relative shortfall (M - v)/|M| allowed; < 0 when unbounded.
  double smaller_by_at_most = -1.0;
  std::vector<FindingSensitivity> sensitivity;
  std::string cause;  ///< the measured cause, for a verdict other than reproduced
  /// The companion metric of a pre-saturation `metric` (how often/how much the clamp acted);
  /// empty when the metric is not a pre-clamp figure.
  std::string clamp_metric;

  FindingFigure figure;  ///< `figure:`, the overlay's signal and extra rows

  /// The rows whose runs the finding reads.
  std::vector<std::string> Rows() const;
  /// The rows its overlay draws: Rows(), then figure.rows, each once.
  std::vector<std::string> FigureRows() const;
};

/// A figure of the thesis that no finding decides (e.g. Fig. 4.15's disturbance estimates), drawn
/// by `epc reproduce` as a finding's overlay is: `thesis.overlays: [{title, signal, thesis,
/// rows}]`, rows required.
struct ScenarioOverlay {
  std::string title;
  FindingFigure figure;
};

/// Reads the `overlays` list of a `thesis:` block; none when absent. @throws ConfigError naming
///   the key for an unknown key, a missing title or rows, or a malformed signal.
std::vector<ScenarioOverlay> ParseOverlays(const ConfigNode& thesis);

/// Reads the `findings` list of a `thesis:` block; none when absent.
/// @throws ConfigError naming the entry and key (unknown row names are checked by the caller).
std::vector<FindingSpec> ParseFindings(const ConfigNode& thesis);

/// Per-row samples of metrics over seeds: row -> metric -> one value per seed.
using RowSamples = std::map<std::string, std::map<std::string, std::vector<double>>>;

/// The verdict and the figures behind it.
struct FindingResult {
  /// "reproduced", "partly", "not reproduced", "single run" or "not run"
  std::string verdict;
  /// our figure, e.g. "0.031 ± 0.002 vs 0.042 ± 0.003 (-26.2%, 5 seeds, 5 distinct)"
  std::string ours;
  /// kLower: mean(lower)/mean(than) - 1; kThesisValue: mean/M - 1 (M < 0: (mean - M)/|M|)
  double relative_change = 0.0;
  int seeds = 0;           ///< values of the checked row (kLower: the lower row)
  int trials = 0;          ///< its independent trials (distinct runs)
  int than_seeds = 0;      ///< kLower: values of the `than` row
  int than_trials = 0;     ///< kLower: its independent trials
  double welch_dof = 0.0;  ///< kLower, statistical verdicts with se > 0: Welch's degrees of freedom
  double t_critical = 0.0;  ///< ... and t_{0.975, welch_dof}, the multiple of se d must exceed
};

/// The verdicts EvaluateFinding gives, in the order REPORT.md counts them.
inline constexpr const char* kFindingVerdicts[] = {"reproduced", "partly", "not reproduced",
                                                   "single run", "not run"};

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

/// The p-quantile of Student's t distribution with `dof` (> 0, may be fractional) degrees of
/// freedom, e.g. StudentTQuantile(0.975, 4) = 2.776; the normal quantile for infinite `dof`.
/// @throws std::invalid_argument for p outside (0, 1) or dof <= 0 (or NaN).
double StudentTQuantile(double p, double dof);

/// Welch-Satterthwaite degrees of freedom of the difference of two means (sample standard
/// deviations s, sizes n); a sample without spread adds nothing. 0 when neither spreads.
double WelchDegreesOfFreedom(const SeedStats& a, const SeedStats& b);

/// True for metrics that measure wall-clock time (`*_us`, `explicit_build_s`): they differ
/// between otherwise identical runs and do not tell trials apart.
bool IsWallClockMetric(const std::string& key);

}  // namespace epc
