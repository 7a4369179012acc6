#pragma once
// "Did you mean" suggestions for misspelt names (subcommands, options, scenarios).

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace epc::app {

/// The candidate closest to `word` by edit distance, if close enough to be a likely misspelling
/// (at most a third of the word's length, and at least 1, edits); "" otherwise.
std::string ClosestName(const std::string& word, const std::vector<std::string>& candidates);

/// " (did you mean 'NAME'?)" for ClosestName, or "" when nothing is close.
std::string DidYouMean(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace epc::app

namespace epc::app {

/// Text appended to a parse error of `app`: the first argument it could not place, compared with
/// the subcommands (none chosen) or the chosen subcommand's options (" (did you mean 'run'?)").
std::string SuggestionFor(CLI::App& app, const CLI::ParseError& error);

}  // namespace epc::app
