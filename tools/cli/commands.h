// The `kestrel` subcommands. Each lives in its own cmd_<name>.cc and adds itself to the app
// here; main.cc calls every Add*Command in the order `kestrel --help` lists them.
#ifndef KESTREL_TOOLS_CLI_COMMANDS_H_
#define KESTREL_TOOLS_CLI_COMMANDS_H_

#include <CLI/CLI.hpp>

namespace kestrel::tools {

// A subcommand sets its callback to a function that returns the process exit code through
// this slot; main returns it.
int& ExitCode();

// --use of eval and export: which checkpoint of a run (train::CheckpointChoice).
inline constexpr const char* kCheckpointChoiceHelp =
    "best: refit.pt where the run refitted, else best.pt (the epoch its validation split chose) where it has one, "
    "else checkpoint.pt; validated: best.pt, else checkpoint.pt; last: checkpoint.pt";

void AddTrainCommand(CLI::App& app);        // cmd_train.cc
void AddEvalCommand(CLI::App& app);         // cmd_eval.cc
void AddExportCommand(CLI::App& app);       // cmd_export.cc
void AddCompareCommand(CLI::App& app);      // cmd_compare.cc
void AddGoldenCommand(CLI::App& app);       // cmd_golden.cc
void AddBenchCommand(CLI::App& app);        // cmd_bench.cc
void AddInspectCommand(CLI::App& app);      // cmd_inspect.cc
void AddOnnxCommand(CLI::App& app);         // cmd_onnx.cc
void AddRunCommand(CLI::App& app);          // cmd_run.cc
void AddTestModelCommand(CLI::App& app);    // cmd_testmodel.cc
void AddSynthCommand(CLI::App& app);        // cmd_synth.cc
void AddDemoCommand(CLI::App& app);         // cmd_demo.cc
void AddExperimentsCommand(CLI::App& app);  // cmd_experiments.cc
void AddImportCommand(CLI::App& app);       // cmd_import.cc
void AddStreamCommand(CLI::App& app);       // cmd_stream.cc

}  // namespace kestrel::tools

#endif  // KESTREL_TOOLS_CLI_COMMANDS_H_
