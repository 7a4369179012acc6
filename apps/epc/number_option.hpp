#pragma once
// Range checks of the numeric command-line options. CLI11's Range lets NaN through (every
// comparison with NaN is false), so a NaN tolerance or budget would switch a check off.

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string>

namespace epc::app {

/// Accepts a finite number in the interval from `lower` to `upper` (each end included or not);
/// the message names the interval and what was given.
inline CLI::Validator FiniteIn(double lower, double upper, bool lower_included = true,
                               bool upper_included = true) {
  std::ostringstream name;
  name << (lower_included ? "[" : "(") << lower << ", " << upper << (upper_included ? "]" : ")");
  const std::string interval = name.str();
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        const bool parsed = !text.empty() && end != nullptr && *end == '\0';
        const bool inside = parsed && std::isfinite(v) &&
                            (lower_included ? v >= lower : v > lower) &&
                            (upper_included ? v <= upper : v < upper);
        if (inside) return "";
        return "expected a finite number in " + interval + ", got '" + text + "'";
      },
      "NUMBER in " + interval);
}

}  // namespace epc::app
