// Fuzz target: the bytes of a Kestrel pose list (poses_train.txt: "image x y z qw qx qy qz
// [depth]" per frame, '#' comments) -> data::ParsePoseList, without looking for images
// (docs/reliability.md, docs/datasets.md).
//
// Besides the sanitizers it checks (label_fuzz_support.h): each label line gives one frame (a
// finite pose inside the position range, unit quaternion, w >= 0, a frame number >= 0) or one
// bad label whose message names the file and the line; nothing else is thrown; the same bytes
// give the same result again.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "tests/fuzz/label_fuzz_support.h"

namespace kestrel::fuzz {
namespace {

std::string Parse(std::string_view text, const std::vector<std::string>& lines) {
  data::ParsedLabels parsed;
  data::ParsePoseList(text, kLabelRoot, kLabelFile, /*require_images=*/false, &parsed);
  size_t labels = 0;
  for (const std::string& line : lines) {
    const std::vector<std::string> tokens = data::Tokens(line);
    labels += tokens.empty() || tokens[0][0] == '#' ? 0 : 1;
  }
  CheckParsedLabels(parsed, lines.size(), labels);
  return Describe(parsed);
}

}  // namespace
}  // namespace kestrel::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  kestrel::fuzz::FuzzLabelText(data, size, kestrel::fuzz::Parse);
  return 0;
}
