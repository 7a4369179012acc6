// The `epc` command-line tool: experiments, demos and data export.
#include <cstdio>
#include <exception>
#include <new>

#include "commands.hpp"
#include "did_you_mean.hpp"

int main(int argc, char** argv) {
  CLI::App app{"epc: experience-driven predictive control"};
  app.require_subcommand(1);
  epc::app::RegisterQpExportCommand(app);
  epc::app::RegisterRunCommands(app);
  epc::app::RegisterReproduceCommand(app);
  epc::app::RegisterExplicitCommands(app);
  epc::app::RegisterExplicitExportCommands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    return app.exit(e);  // --help: the help text, exit 0
  } catch (const CLI::ParseError& e) {
    // Every parse error is an error of the README's kind: a message and exit code 1.
    std::fprintf(stderr, "epc: error: %s%s\nRun with --help for more information.\n", e.what(),
                 epc::app::SuggestionFor(app, e).c_str());
    return 1;
  } catch (const epc::app::RunAborted&) {
    return epc::app::kExitAborted;
  } catch (const epc::app::RunInterrupted&) {
    return epc::app::kExitInterrupted;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr,
                 "epc: error: out of memory (a horizon, table size or run too large for "
                 "this machine?)\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "epc: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
