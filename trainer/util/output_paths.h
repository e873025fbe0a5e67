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

}  // namespace kestrel::util

#endif  // KESTREL_TRAINER_UTIL_OUTPUT_PATHS_H_
