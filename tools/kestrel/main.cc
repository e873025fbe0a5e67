// kestrel: the command line around the trainer and the runtime.
#include <cstdio>
#include <exception>

#include "tools/kestrel/commands.h"

namespace kestrel::tools {
int& ExitCode() {
  static int code = 0;
  return code;
}
}  // namespace kestrel::tools

int main(int argc, char** argv) {
  CLI::App app{"Kestrel: 6-DoF camera pose from images. Trains on the desktop, runs onboard in fixed point.",
               "kestrel"};
  app.set_version_flag("--version", "kestrel " KESTREL_VERSION);
  app.require_subcommand(1);
  // Subcommands register here, one line each.
  kestrel::tools::AddImportCommand(app);
  kestrel::tools::AddTrainCommand(app);
  kestrel::tools::AddEvalCommand(app);
  kestrel::tools::AddExportCommand(app);
  kestrel::tools::AddCompareCommand(app);
  kestrel::tools::AddGoldenCommand(app);
  kestrel::tools::AddBenchCommand(app);
  kestrel::tools::AddInspectCommand(app);
  kestrel::tools::AddOnnxCommand(app);
  kestrel::tools::AddRunCommand(app);
  kestrel::tools::AddTestModelCommand(app);
  kestrel::tools::AddSynthCommand(app);
  kestrel::tools::AddStreamCommand(app);
  kestrel::tools::AddDemoCommand(app);
  kestrel::tools::AddExperimentsCommand(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kestrel: error: %s\n", e.what());
    return 1;
  }
  return kestrel::tools::ExitCode();
}
