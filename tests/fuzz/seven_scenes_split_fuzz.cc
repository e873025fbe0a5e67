// Fuzz target: the bytes of a 7-Scenes TrainSplit.txt / TestSplit.txt (one "sequenceN" per
// line) -> data::ParseSevenScenesSplit (docs/reliability.md, docs/datasets.md).
//
// Besides the sanitizers it checks: an accepted file gives one folder "seq-NN" (two or more
// digits) per non-blank line, in order; a refused one throws std::runtime_error naming the file
// and a line of the input (or none: a file that names no sequence); the same bytes give the
// same result again.
#include <cctype>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "tests/fuzz/label_fuzz_support.h"

namespace kestrel::fuzz {
namespace {

std::string Parse(std::string_view text, const std::vector<std::string>& lines) {
  try {
    const std::vector<std::string> folders = data::ParseSevenScenesSplit(text, kLabelFile);
    size_t named = 0;
    for (const std::string& line : lines) named += data::Tokens(line).empty() ? 0 : 1;
    FUZZ_CHECK(folders.size() == named && named > 0, "%zu folders from %zu non-blank lines", folders.size(), named);
    std::string out = "folders";
    for (const std::string& folder : folders) {
      bool digits = folder.size() >= 6 && folder.compare(0, 4, "seq-") == 0;
      for (size_t i = 4; digits && i < folder.size(); ++i) digits = std::isdigit(static_cast<unsigned char>(folder[i]));
      FUZZ_CHECK(digits, "folder '%s' is not seq-NN", folder.c_str());
      out += " " + folder;
    }
    return out;
  } catch (const std::runtime_error& error) {
    CheckLocated(error.what(), lines.size());
    return std::string("error ") + error.what();
  }
}

}  // namespace
}  // namespace kestrel::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  kestrel::fuzz::FuzzLabelText(data, size, kestrel::fuzz::Parse);
  return 0;
}
