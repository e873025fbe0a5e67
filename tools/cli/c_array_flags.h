// --c-array and --c-array-name, which `kestrel export` and `kestrel testmodel` share: the model
// they write, also as a C source file to compile into firmware (docs/integrating.md).
#ifndef KESTREL_TOOLS_CLI_C_ARRAY_FLAGS_H_
#define KESTREL_TOOLS_CLI_C_ARRAY_FLAGS_H_

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

#include "trainer/model_file/model_file.h"

namespace kestrel::tools {

struct CArrayFlags {
  std::string path;
  std::string symbol = "kestrel_model_bytes";

  void AddTo(CLI::App* command) {
    command->add_option("--c-array", path,
                        "Also write the model as a C99 source file: a 64-byte aligned const array NAME and "
                        "NAME_size (docs/integrating.md)");
    command->add_option("--c-array-name", symbol, "The C array's name NAME")->capture_default_str();
  }

  bool asked() const { return !path.empty(); }
  void Write(const uint8_t* bytes, size_t size) const { model_file::WriteModelCSource(path, bytes, size, symbol); }
};

}  // namespace kestrel::tools

#endif  // KESTREL_TOOLS_CLI_C_ARRAY_FLAGS_H_
