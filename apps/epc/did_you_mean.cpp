#include "did_you_mean.hpp"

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
