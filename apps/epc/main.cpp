// The `epc` command-line tool: experiments, demos and data export.
#include <cstdio>
#include <exception>
#include <new>

#include "commands.hpp"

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
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const epc::app::RunAborted&) {
    return epc::app::kExitAborted;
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
