#pragma once
/// @file
/// "Did you mean" for a misspelt name (a scenario, a subcommand, a scenario key): the closest
/// known name by edit distance, within a third of the word's length, or a name the word is a
/// prefix of.

#include <string>
#include <vector>

namespace epc {

/// The candidate closest to `word` (Levenshtein distance at most max(1, |word| / 3), a name
/// starting with `word` counting as distance 1), or "" if none is that close. `word` itself is
/// never suggested.
std::string ClosestName(const std::string& word, const std::vector<std::string>& candidates);

/// " (did you mean 'x'?)" for ClosestName's x, or "".
std::string DidYouMean(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace epc
