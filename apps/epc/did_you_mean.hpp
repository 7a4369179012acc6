#pragma once
// "Did you mean" suggestions for misspelt names (subcommands, options, scenarios).

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "epc/core/closest_name.hpp"

namespace epc::app {

// The library's suggestion (core/closest_name.hpp), shared with the scenario keys' errors.
using epc::ClosestName;
using epc::DidYouMean;

}  // namespace epc::app

namespace epc::app {

/// Text appended to a parse error of `app`: the first argument it could not place, compared with
/// the subcommands (none chosen) or the chosen subcommand's options (" (did you mean 'run'?)").
std::string SuggestionFor(CLI::App& app, const CLI::ParseError& error);

}  // namespace epc::app
