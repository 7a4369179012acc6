#include "epc/runner/findings.hpp"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace epc {
namespace {

std::string Format(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

std::string FormatMeanStd(const SeedStats& s) { return Format(s.mean) + " ± " + Format(s.std); }

const std::vector<double>* Find(const RowSamples& samples, const std::string& row,
                                const std::string& metric) {
  const auto r = samples.find(row);
  if (r == samples.end()) return nullptr;
  const auto m = r->second.find(metric);
  if (m == r->second.end() || m->second.empty()) return nullptr;
  return &m->second;
}

// A total order on runs' metric tuples in which NaN (an unmeasured figure) equals NaN.
bool RunLess(const std::vector<double>& a, const std::vector<double>& b) {
  for (std::size_t i = 0; i < a.size(); ++i) {
    const bool na = std::isnan(a[i]), nb = std::isnan(b[i]);
    if (na || nb) {
      if (na != nb) return nb;  // numbers before NaN
      continue;
    }
    if (a[i] != b[i]) return a[i] < b[i];
  }
  return false;
}

// The number of distinct runs among the `n` seeds of a row: seeds are one trial when every
// simulated metric of the row with one value per seed agrees.
int DistinctRuns(const std::map<std::string, std::vector<double>>& row, std::size_t n) {
  std::vector<std::vector<double>> runs(n);
  for (const auto& [key, values] : row) {
    if (values.size() != n || IsWallClockMetric(key)) continue;
    for (std::size_t i = 0; i < n; ++i) runs[i].push_back(values[i]);
  }
  std::sort(runs.begin(), runs.end(), RunLess);
  int distinct = 0;
  for (std::size_t i = 0; i < n; ++i) distinct += (i == 0 || RunLess(runs[i - 1], runs[i])) ? 1 : 0;
  return distinct;
}

std::string SeedsText(int n) { return std::to_string(n) + (n == 1 ? " seed" : " seeds"); }

// "5 seeds, 5 distinct" (one row) or "5 seeds, 5 and 1 distinct" (two).
std::string TrialsText(int seeds, int trials, int than_seeds = -1, int than_trials = -1) {
  std::string s = std::to_string(than_seeds < 0 ? seeds : std::min(seeds, than_seeds));
  if (than_seeds >= 0 && than_seeds != seeds) {
    s = std::to_string(seeds) + " and " + std::to_string(than_seeds);
  }
  s += (s == "1" ? " seed, " : " seeds, ") + std::to_string(trials);
  if (than_trials >= 0 && than_trials != trials) s += " and " + std::to_string(than_trials);
  return s + " distinct";
}

// "; clamp_steps: 3 ± 1" or "...: 3 ± 1 vs 0 ± 0" for the checked rows.
std::string ClampText(const FindingSpec& spec, const RowSamples& samples) {
  if (spec.clamp_metric.empty()) return "";
  std::string s = "; " + spec.clamp_metric + ": ";
  const std::vector<std::string> rows = spec.Rows();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (i > 0 && rows[i] == rows[0]) break;  // a metric compared with another of the same row
    if (i > 0) s += " vs ";
    const std::vector<double>* v = Find(samples, rows[i], spec.clamp_metric);
    s += v == nullptr ? "no samples" : FormatMeanStd(ComputeSeedStats(*v));
  }
  return s;
}

bool IsMetricName(const std::string& s) {
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
  });
}

std::vector<std::string> StringList(const ConfigNode& n) {
  if (!n.IsSequence()) n.Fail("expected a list of strings");
  std::vector<std::string> out;
  for (std::size_t i = 0; i < n.size(); ++i) out.push_back(n.Element(i).As<std::string>());
  return out;
}

// `thesis_value` with its allowed relative excess and shortfall (at least one of them).
void ParseThesisValue(const ConfigNode& e, FindingSpec* f) {
  f->kind = FindingSpec::Kind::kThesisValue;
  f->row = e.Get<std::string>("row", "");
  f->thesis_value = e.Get<double>("thesis_value");
  if (!std::isfinite(f->thesis_value) || f->thesis_value == 0.0) {
    e.Child("thesis_value").Fail("expected a finite, nonzero figure");
  }
  if (!e.Has("larger_by_at_most") && !e.Has("smaller_by_at_most")) {
    e.Fail("thesis_value needs larger_by_at_most or smaller_by_at_most (or both)");
  }
  for (const char* key : {"larger_by_at_most", "smaller_by_at_most"}) {
    if (!e.Has(key)) continue;
    const double v = e.Get<double>(key);
    if (!(std::isfinite(v) && v >= 0.0)) {
      e.Child(key).Fail("expected a relative difference >= 0 (e.g. 1.0 for +100%)");
    }
    (std::string(key) == "larger_by_at_most" ? f->larger_by_at_most : f->smaller_by_at_most) = v;
  }
}

// `figure: {signal, thesis, rows}` (with `title` too for a scenario's overlay); any other key is
// refused by name.
FindingFigure ParseFigure(const ConfigNode& n, std::string* title = nullptr) {
  if (!n.IsMap()) n.Fail("expected a mapping with signal, thesis and/or rows");
  FindingFigure fig;
  for (const std::string& key : n.Keys()) {
    const ConfigNode v = n.Child(key);
    if (key == "title" && title != nullptr) {
      *title = v.As<std::string>();
    } else if (key == "signal") {
      if (!v.IsScalar()) v.Fail("expected a signal, e.g. tracking_error or py,pz");
      fig.signal = v.As<std::string>();
      // A kind, `error:COLUMN` or columns separated by commas: names of letters, digits and _.
      const std::string names =
          fig.signal.rfind("error:", 0) == 0 ? fig.signal.substr(6) : fig.signal;
      std::size_t start = 0;
      while (true) {
        const std::size_t comma = names.find(',', start);
        const std::string name = names.substr(start, comma - start);
        if (!IsMetricName(name)) {
          v.Fail(
              "expected tracking_error, cross_track, violation, disturbance, path, "
              "error:COLUMN or log columns separated by commas, got '" +
              fig.signal + "'");
        }
        if (comma == std::string::npos) break;
        start = comma + 1;
      }
    } else if (key == "thesis") {
      fig.thesis = v.As<std::string>();
    } else if (key == "rows") {
      fig.rows = StringList(v);
    } else {
      v.Fail("unknown key '" + key + "' of " + (title != nullptr ? "an overlay" : "figure") +
             " (expected " + (title != nullptr ? "title, " : "") + "signal, thesis, rows)");
    }
  }
  return fig;
}

std::string Percent(double fraction) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.0f%%", 100.0 * fraction);
  return buf;
}

// The thesis_value rule: every seed within the allowed relative difference of the thesis's figure.
FindingResult EvaluateThesisValue(const FindingSpec& spec, const std::vector<double>& v,
                                  int trials) {
  FindingResult r;
  const SeedStats s = ComputeSeedStats(v);
  r.seeds = s.count;
  r.trials = trials;
  const double m = spec.thesis_value;
  const auto relative = [m](double x) { return (x - m) / std::abs(m); };
  const auto ok = [&](double x) {
    const double d = relative(x);
    return (spec.larger_by_at_most < 0.0 || d <= spec.larger_by_at_most) &&
           (spec.smaller_by_at_most < 0.0 || -d <= spec.smaller_by_at_most);
  };
  r.relative_change = relative(s.mean);
  const double d = r.relative_change;
  std::string where = d > 0.0   ? "larger by " + Percent(d)
                      : d < 0.0 ? "smaller by " + Percent(-d)
                                : "equal";
  std::string allowed;
  if (spec.larger_by_at_most >= 0.0) allowed = "at most +" + Percent(spec.larger_by_at_most);
  if (spec.smaller_by_at_most >= 0.0) {
    allowed += (allowed.empty() ? "at most -" : ", -") + Percent(spec.smaller_by_at_most);
  }
  const std::string head = "ours " + (trials == 1 ? Format(s.mean) : FormatMeanStd(s)) +
                           " vs thesis " + Format(m) + ": " + where + " (allowed: " + allowed +
                           "; ";
  if (trials == 1) {
    r.verdict = "single run";
    r.ours =
        head + (ok(s.mean) ? "held" : "not held") + "; " + SeedsText(r.seeds) + ", 1 distinct run)";
    return r;
  }
  int held = 0;
  for (double x : v) held += ok(x) ? 1 : 0;
  r.verdict = held == r.seeds ? "reproduced" : ok(s.mean) ? "partly" : "not reproduced";
  r.ours = head + "held in " + std::to_string(held) + " of " + TrialsText(r.seeds, trials) + ")";
  return r;
}

}  // namespace

std::vector<std::string> FindingSpec::Rows() const {
  if (kind == Kind::kLower) return {row, than};
  return {row};
}

std::vector<std::string> FindingSpec::FigureRows() const {
  std::vector<std::string> out;
  for (const std::vector<std::string>& list : {Rows(), figure.rows}) {
    for (const std::string& r : list) {
      if (std::find(out.begin(), out.end(), r) == out.end()) out.push_back(r);
    }
  }
  return out;
}

SeedStats ComputeSeedStats(const std::vector<double>& values) {
  SeedStats s;
  s.count = static_cast<int>(values.size());
  if (values.empty()) return s;
  for (double v : values) s.mean += v;
  s.mean /= static_cast<double>(values.size());
  if (values.size() >= 2) {
    double ss = 0.0;
    for (double v : values) ss += (v - s.mean) * (v - s.mean);
    s.std = std::sqrt(ss / static_cast<double>(values.size() - 1));
    // Identical runs differ in the last bits of the mean's rounding only.
    if (s.std <= 1e-12 * std::abs(s.mean)) s.std = 0.0;
  }
  return s;
}

double StudentTQuantile(double p, double dof) {
  if (!(p > 0.0 && p < 1.0)) throw std::invalid_argument("StudentTQuantile: p must be in (0, 1)");
  if (!(dof > 0.0)) throw std::invalid_argument("StudentTQuantile: dof must be > 0");
  if (std::isinf(dof)) return boost::math::quantile(boost::math::normal_distribution<double>(), p);
  return boost::math::quantile(boost::math::students_t_distribution<double>(dof), p);
}

double WelchDegreesOfFreedom(const SeedStats& a, const SeedStats& b) {
  double var = 0.0, den = 0.0;
  for (const SeedStats* s : {&a, &b}) {
    if (s->std <= 0.0 || s->count < 2) continue;
    const double v = s->std * s->std / s->count;
    var += v;
    den += v * v / (s->count - 1);
  }
  return den > 0.0 ? var * var / den : 0.0;
}

bool IsWallClockMetric(const std::string& key) {
  const std::string us = "_us";
  return key == "explicit_build_s" ||
         (key.size() >= us.size() && key.compare(key.size() - us.size(), us.size(), us) == 0);
}

std::vector<ScenarioOverlay> ParseOverlays(const ConfigNode& thesis) {
  std::vector<ScenarioOverlay> out;
  if (!thesis.IsMap() || !thesis.Has("overlays")) return out;
  const ConfigNode list = thesis.Child("overlays");
  if (!list.IsSequence()) list.Fail("expected a list of {title, signal, thesis, rows}");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const ConfigNode e = list.Element(i);
    ScenarioOverlay o;
    o.figure = ParseFigure(e, &o.title);
    if (o.title.empty()) e.Fail("an overlay needs a title");
    if (o.figure.rows.empty()) e.Fail("an overlay needs rows (the variants it draws)");
    out.push_back(std::move(o));
  }
  return out;
}

std::vector<FindingSpec> ParseFindings(const ConfigNode& thesis) {
  std::vector<FindingSpec> out;
  if (!thesis.IsMap() || !thesis.Has("findings")) return out;
  const ConfigNode list = thesis.Child("findings");
  if (!list.IsSequence()) list.Fail("expected a list of findings");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const ConfigNode e = list.Element(i);
    if (!e.IsMap()) e.Fail("expected a finding (a mapping with claim, metric, ...)");
    FindingSpec f;
    f.claim = e.Get<std::string>("claim");
    f.thesis = e.Get<std::string>("thesis", "");
    f.metric = e.Get<std::string>("metric");
    f.cause = e.Get<std::string>("cause", "");
    if (e.Has("clamp_metric")) {
      const ConfigNode c = e.Child("clamp_metric");
      if (!c.IsScalar()) c.Fail("expected the name of a metric");
      f.clamp_metric = c.As<std::string>();
      if (!IsMetricName(f.clamp_metric)) {
        c.Fail("expected the name of a metric, got '" + f.clamp_metric + "'");
      }
      if (f.clamp_metric == f.metric) c.Fail("expected a metric other than `metric`");
    }
    const int kinds = static_cast<int>(e.Has("lower")) + static_cast<int>(e.Has("at_most")) +
                      static_cast<int>(e.Has("at_least")) + static_cast<int>(e.Has("thesis_value"));
    if (kinds != 1) {
      e.Fail("a finding needs exactly one of lower/than, at_most, at_least, thesis_value");
    }
    if (e.Has("thesis_value")) {
      ParseThesisValue(e, &f);
    } else if (e.Has("lower")) {
      f.kind = FindingSpec::Kind::kLower;
      f.row = e.Get<std::string>("lower");
      f.than = e.Get<std::string>("than");
      f.than_metric = e.Get<std::string>("than_metric", "");
      f.thesis_reduction = e.Get<double>("thesis_reduction", -1.0);
      if (e.Has("thesis_reduction") && !(f.thesis_reduction > 0.0 && f.thesis_reduction < 1.0)) {
        e.Child("thesis_reduction").Fail("expected a reduction in (0, 1)");
      }
    } else {
      f.kind = e.Has("at_most") ? FindingSpec::Kind::kAtMost : FindingSpec::Kind::kAtLeast;
      f.bound = e.Get<double>(e.Has("at_most") ? "at_most" : "at_least");
      f.row = e.Get<std::string>("row", "");
      if (!std::isfinite(f.bound)) e.Fail("the bound must be finite");
    }
    if (e.Has("figure")) f.figure = ParseFigure(e.Child("figure"));
    if (e.Has("sensitivity")) {
      const ConfigNode s = e.Child("sensitivity");
      if (!s.IsSequence()) s.Fail("expected a list of {label, keys}");
      for (std::size_t j = 0; j < s.size(); ++j) {
        const ConfigNode p = s.Element(j);
        FindingSensitivity fs;
        fs.label = p.Get<std::string>("label");
        fs.keys = StringList(p.Child("keys"));
        if (fs.keys.empty()) p.Child("keys").Fail("expected at least one key");
        f.sensitivity.push_back(std::move(fs));
      }
    }
    out.push_back(std::move(f));
  }
  return out;
}

FindingResult EvaluateFinding(const FindingSpec& spec, const RowSamples& samples) {
  FindingResult r;
  const std::vector<double>* a = Find(samples, spec.row, spec.metric);
  if (a == nullptr) {
    r.verdict = "not run";
    r.ours = "no samples of " + spec.metric;
    return r;
  }
  if (spec.kind == FindingSpec::Kind::kThesisValue) {
    r = EvaluateThesisValue(spec, *a, DistinctRuns(samples.at(spec.row), a->size()));
    r.ours += ClampText(spec, samples);
    return r;
  }
  const SeedStats sa = ComputeSeedStats(*a);
  r.seeds = sa.count;
  r.trials = DistinctRuns(samples.at(spec.row), a->size());
  if (spec.kind != FindingSpec::Kind::kLower) {
    const bool at_most = spec.kind == FindingSpec::Kind::kAtMost;
    auto ok = [&](double v) { return at_most ? v <= spec.bound : v >= spec.bound; };
    const std::string bound = "bound " + Format(spec.bound);
    if (r.trials == 1) {
      r.verdict = "single run";
      r.ours = Format(sa.mean) + " (" + bound + (ok(sa.mean) ? " held" : " not held") + "; " +
               SeedsText(r.seeds) + ", 1 distinct run)";
    } else {
      int held = 0;
      for (double v : *a) held += ok(v) ? 1 : 0;
      r.verdict = held == r.seeds ? "reproduced" : ok(sa.mean) ? "partly" : "not reproduced";
      r.ours = FormatMeanStd(sa) + " (" + bound + " held in " + std::to_string(held) + " of " +
               TrialsText(r.seeds, r.trials) + ")";
    }
    r.ours += ClampText(spec, samples);
    return r;
  }
  const std::string& than_metric = spec.than_metric.empty() ? spec.metric : spec.than_metric;
  const std::vector<double>* b = Find(samples, spec.than, than_metric);
  if (b == nullptr) {
    r.verdict = "not run";
    r.ours = "no samples of " + than_metric + " for " + spec.than;
    return r;
  }
  const SeedStats sb = ComputeSeedStats(*b);
  r.than_seeds = sb.count;
  r.than_trials = DistinctRuns(samples.at(spec.than), b->size());
  const double d = sb.mean - sa.mean;
  const double rel = sb.mean != 0.0 ? d / std::abs(sb.mean) : 0.0;
  r.relative_change = -rel;
  char pct[32];
  std::snprintf(pct, sizeof pct, "%+.1f%%", -100.0 * rel);
  if (r.trials == 1 && r.than_trials == 1) {
    r.verdict = "single run";
    r.ours =
        Format(sa.mean) + " vs " + Format(sb.mean) + " (" + pct + ", " +
        (d > 0.0 ? "lower" : "not lower") + "; " +
        (r.seeds == r.than_seeds ? SeedsText(r.seeds)
                                 : std::to_string(r.seeds) + " and " + SeedsText(r.than_seeds)) +
        ", 1 distinct run)" + ClampText(spec, samples);
    return r;
  }
  const double se = std::sqrt(sa.std * sa.std / sa.count + sb.std * sb.std / sb.count);
  bool significant = d > 0.0;
  if (se > 0.0) {
    r.welch_dof = WelchDegreesOfFreedom(sa, sb);
    r.t_critical = StudentTQuantile(0.975, r.welch_dof);
    significant = significant && d > r.t_critical * se;
  }
  const bool large_enough = spec.thesis_reduction < 0.0 || rel >= 0.5 * spec.thesis_reduction;
  r.verdict = d <= 0.0 ? "not reproduced" : significant && large_enough ? "reproduced" : "partly";
  r.ours = FormatMeanStd(sa) + " vs " + FormatMeanStd(sb) + " (" + pct + ", " +
           TrialsText(r.seeds, r.trials, r.than_seeds, r.than_trials) + ")" +
           ClampText(spec, samples);
  return r;
}

}  // namespace epc
