// kestrel: the command line around the trainer and the runtime.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <new>
#include <string>

#include "tools/cli/commands.h"

namespace kestrel::tools {
int& ExitCode() {
  static int code = 0;
  return code;
}

namespace {

// Every floating-point flag of every subcommand takes finite numbers only: CLI11 reads "inf",
// "nan" and "1e999" as numbers, and no Kestrel setting means any of them.
void RefuseNonFiniteNumbers(CLI::App* command) {
  const CLI::Validator finite(
      [](std::string& text) -> std::string {
        char* end = nullptr;
        const double value = std::strtod(text.c_str(), &end);
        // Text that is no number at all is CLI11's to refuse, as for any number flag.
        if (end == text.c_str() || std::isfinite(value)) return {};
        return "must be a finite number, not " + text;
      },
      /*validator_desc=*/"");
  for (CLI::Option* option : command->get_options()) {
    if (option->get_type_name().rfind("FLOAT", 0) == 0) option->check(finite);
  }
  for (CLI::App* subcommand : command->get_subcommands({})) RefuseNonFiniteNumbers(subcommand);
}

// The command being run, as typed ("import video"): the chain of parsed subcommands.
std::string CommandName(const CLI::App& app) {
  std::string name;
  for (const CLI::App* command = &app; !command->get_subcommands().empty();) {
    command = command->get_subcommands().front();
    name += (name.empty() ? "" : " ") + command->get_name();
  }
  return name.empty() ? "kestrel" : name;
}

}  // namespace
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
  kestrel::tools::RefuseNonFiniteNumbers(&app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::bad_alloc&) {
    // The last line of defence: the commands check sizes up front (docs/reliability.md), so
    // this is memory the machine did not have for a size within the bounds.
    std::fprintf(stderr,
                 "kestrel: error: %s: out of memory (std::bad_alloc): the machine, or the process's limit (ulimit "
                 "-v), has less memory than the command needs; use smaller sizes (images, --width, --input, --batch) "
                 "or a machine with more memory\n",
                 kestrel::tools::CommandName(app).c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kestrel: error: %s\n", e.what());
    return 1;
  }
  return kestrel::tools::ExitCode();
}
