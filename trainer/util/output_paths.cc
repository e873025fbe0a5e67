#include "trainer/util/output_paths.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>

namespace kestrel::util {
namespace {

namespace fs = std::filesystem;

fs::path Canonical(const fs::path& path) {
  std::error_code error;
  const fs::path canonical = fs::weakly_canonical(fs::absolute(path), error);
  return error ? fs::absolute(path).lexically_normal() : canonical;
}

// Both canonical: `path` lies below `folder` when it starts with the folder and a separator
// (the folder may already end with one: "data/").
bool IsBelow(const fs::path& path, const fs::path& folder) {
  std::string prefix = folder.string();
  if (prefix.empty() || prefix.back() != fs::path::preferred_separator) prefix += fs::path::preferred_separator;
  return path.string().compare(0, prefix.size(), prefix) == 0;
}

}  // namespace

void RequireOutputsApartFromInputs(const std::vector<FlagPath>& outputs, const std::vector<FlagPath>& inputs) {
  for (size_t i = 0; i < outputs.size(); ++i) {
    const FlagPath& output = outputs[i];
    if (output.path.empty()) continue;
    const fs::path target = Canonical(output.path);
    for (const FlagPath& input : inputs) {
      if (input.path.empty()) continue;
      const fs::path source = Canonical(input.path);
      if (source == target) {
        throw std::invalid_argument(output.flag + " " + output.path.string() + " is " + input.flag + " (" +
                                    input.path.string() + "): a command never writes over what it reads");
      }
      if (input.folder_contents && fs::exists(target) && IsBelow(target, source)) {
        throw std::invalid_argument(output.flag + " " + output.path.string() + " is a file of " + input.flag + " " +
                                    input.path.string() + ", which this command reads: write it elsewhere");
      }
    }
    for (size_t j = 0; j < i; ++j) {
      if (!outputs[j].path.empty() && Canonical(outputs[j].path) == target) {
        throw std::invalid_argument(output.flag + " " + output.path.string() + " is also " + outputs[j].flag +
                                    ": each output needs its own file");
      }
    }
  }
}

void RequireWritableOutputs(const std::vector<FlagPath>& outputs) {
  for (const FlagPath& output : outputs) {
    if (output.path.empty()) continue;
    const fs::path target = fs::absolute(output.path);
    const std::string named = output.flag + " " + output.path.string();
    std::error_code error;
    if (fs::is_directory(target, error)) throw std::invalid_argument(named + " is a folder: give a file name");
    const fs::path folder = target.parent_path();
    if (!fs::is_directory(folder, error)) {
      throw std::invalid_argument(named + ": its folder " + folder.string() + " does not exist or is not a folder");
    }
    if (::access(folder.c_str(), W_OK) != 0) {
      throw std::invalid_argument(named + ": cannot write into " + folder.string() + ": " + std::strerror(errno));
    }
  }
}

void RequireOwnOutputFolder(const FlagPath& output, const std::string& marker, const std::string& what) {
  if (output.path.empty()) return;
  const std::string named = output.flag + " " + output.path.string();
  std::error_code error;
  if (!fs::exists(output.path, error)) return;
  if (!fs::is_directory(output.path, error)) {
    throw std::invalid_argument(named + " is a file, not a folder: give a new folder for the " + what);
  }
  if (fs::is_empty(output.path, error) || fs::exists(output.path / marker, error)) return;
  throw std::invalid_argument(named + " is a folder of other files, not a " + what + " (it has no " + marker +
                              "): give a new or empty folder");
}

}  // namespace kestrel::util
