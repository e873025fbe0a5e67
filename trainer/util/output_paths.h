// No command writes over what it reads: `kestrel export --out RUN/checkpoint.pt` would replace
// the trained network with the model made from it. Commands name their outputs and inputs by
// flag, and this refuses an output that is one of the inputs, or that another output also
// names, before anything is read or written. Paths are compared as
// std::filesystem::weakly_canonical gives them, so "RUN/./checkpoint.pt", a symbolic link to it
// and a relative spelling are the same file.
#ifndef KESTREL_TRAINER_UTIL_OUTPUT_PATHS_H_
#define KESTREL_TRAINER_UTIL_OUTPUT_PATHS_H_

#include <filesystem>
#include <string>
#include <vector>

namespace kestrel::util {

struct FlagPath {
  std::string flag;  // how the user gave it: "--out", "--checkpoint's best.pt"
  std::filesystem::path path;
  // A folder whose files the command may read, any of them (a dataset: its label files, images
  // and depth maps): a file that exists below it is an input too.
  bool folder_contents = false;
};

// Throws std::invalid_argument naming both flags when an output (empty paths are left out) is
// one of `inputs`, is an existing file below an input with folder_contents, or is named twice
// among `outputs`.
void RequireOutputsApartFromInputs(const std::vector<FlagPath>& outputs, const std::vector<FlagPath>& inputs);

// A command that writes several files checks them all before it writes the first, so a bad
// last output does not leave the others written: each (non-empty) output must not be a folder,
// and its folder must exist and be writable. Throws std::invalid_argument naming the flag.
// (An error only the write itself meets, such as a full disk, can still stop it part way.)
void RequireWritableOutputs(const std::vector<FlagPath>& outputs);

// A command that fills a folder of its own (`kestrel train`'s run, `synth`'s dataset,
// `experiments`' runs, `demo`'s scene) writes into `output.path` only when it does not exist yet,
// is an empty folder, or holds `marker`, the file or folder that command writes there first (its
// own earlier output, which the command then handles: train refuses to overwrite a run, synth
// rewrites its dataset, experiments go on). A file there, or a folder of other things (a home
// folder, another dataset), is refused with std::invalid_argument naming the flag, before
// anything is written.
void RequireOwnOutputFolder(const FlagPath& output, const std::string& marker, const std::string& what);

}  // namespace kestrel::util

#endif  // KESTREL_TRAINER_UTIL_OUTPUT_PATHS_H_
