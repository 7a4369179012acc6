#include "did_you_mean.hpp"

#include <algorithm>
#include <cstddef>

namespace epc::app {
namespace {

// Levenshtein distance (insertions, deletions and substitutions, each 1).
std::size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

}  // namespace

std::string ClosestName(const std::string& word, const std::vector<std::string>& candidates) {
  const std::size_t limit = std::max<std::size_t>(1, word.size() / 3);
  std::string best;
  std::size_t best_distance = limit + 1;
  for (const std::string& c : candidates) {
    // A prefix of a longer name (`pendulum` for `pendulum_swing`) is as likely as a typo.
    const std::size_t d = c.rfind(word, 0) == 0 && !word.empty() ? 1 : EditDistance(word, c);
    if (d < best_distance && c != word) {
      best = c;
      best_distance = d;
    }
  }
  return best;
}

std::string DidYouMean(const std::string& word, const std::vector<std::string>& candidates) {
  const std::string best = ClosestName(word, candidates);
  return best.empty() ? "" : " (did you mean '" + best + "'?)";
}

}  // namespace epc::app

namespace epc::app {

std::string SuggestionFor(CLI::App& app, const CLI::ParseError& error) {
  (void)error;  // every kind: a misspelt subcommand surfaces as "a subcommand is required"
  const std::vector<CLI::App*> chosen = app.get_subcommands();
  CLI::App& where = chosen.empty() ? app : *chosen.front();
  const std::vector<std::string> extras = where.remaining();
  if (extras.empty()) return "";
  const std::string& word = extras.front();
  std::vector<std::string> names;
  if (word.rfind("-", 0) == 0) {
    for (const CLI::Option* o : where.get_options()) {
      for (const std::string& n : o->get_lnames()) names.push_back("--" + n);
    }
    return DidYouMean(word, names);
  }
  if (!chosen.empty()) return "";
  for (const CLI::App* sub : app.get_subcommands({})) names.push_back(sub->get_name());
  return ": unknown subcommand '" + word + "'" + DidYouMean(word, names);
}

}  // namespace epc::app
