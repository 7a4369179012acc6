#include "epc/runner/findings.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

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

std::vector<std::string> StringList(const ConfigNode& n) {
  if (!n.IsSequence()) n.Fail("expected a list of strings");
  std::vector<std::string> out;
  for (std::size_t i = 0; i < n.size(); ++i) out.push_back(n.Element(i).As<std::string>());
  return out;
}

}  // namespace

std::vector<std::string> FindingSpec::Rows() const {
  if (kind == Kind::kLower) return {row, than};
  return {row};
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
    const int kinds = static_cast<int>(e.Has("lower")) + static_cast<int>(e.Has("at_most")) +
                      static_cast<int>(e.Has("at_least"));
    if (kinds != 1) e.Fail("a finding needs exactly one of lower/than, at_most, at_least");
    if (e.Has("lower")) {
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
  const SeedStats sa = ComputeSeedStats(*a);
  if (spec.kind != FindingSpec::Kind::kLower) {
    const bool at_most = spec.kind == FindingSpec::Kind::kAtMost;
    auto ok = [&](double v) { return at_most ? v <= spec.bound : v >= spec.bound; };
    int held = 0;
    for (double v : *a) held += ok(v) ? 1 : 0;
    r.verdict = held == sa.count ? "reproduced" : ok(sa.mean) ? "partly" : "not reproduced";
    r.ours = FormatMeanStd(sa) + " (bound " + Format(spec.bound) + " held in " +
             std::to_string(held) + " of " + std::to_string(sa.count) + " seeds)";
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
  const double d = sb.mean - sa.mean;
  const double se = std::sqrt(sa.std * sa.std / sa.count + sb.std * sb.std / sb.count);
  const double rel = sb.mean != 0.0 ? d / std::abs(sb.mean) : 0.0;
  r.relative_change = -rel;
  const bool significant = d > 0.0 && d > 2.0 * se;
  const bool large_enough = spec.thesis_reduction < 0.0 || rel >= 0.5 * spec.thesis_reduction;
  r.verdict = d <= 0.0 ? "not reproduced" : significant && large_enough ? "reproduced" : "partly";
  char pct[32];
  std::snprintf(pct, sizeof pct, "%+.1f%%", -100.0 * rel);
  r.ours = FormatMeanStd(sa) + " vs " + FormatMeanStd(sb) + " (" + pct + ", " +
           std::to_string(std::min(sa.count, sb.count)) + " seeds)";
  return r;
}

}  // namespace epc
