// Fuzz target: the bytes of a 7-Scenes frame-NNNNNN.pose.txt (a 4x4 camera-to-world matrix, row
// by row) -> data::ParseSevenScenesPose (docs/reliability.md, docs/datasets.md).
//
// Besides the sanitizers it checks (label_fuzz_support.h): the parse gives a finite pose inside
// the position range with a unit quaternion, w >= 0, or throws BadItemError (a bad label) naming
// the file and a line of the input or none; the same bytes give the same bits again.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "tests/fuzz/label_fuzz_support.h"

namespace kestrel::fuzz {
namespace {

// The pose's bits, or the error.
std::string Parse(std::string_view text, const std::vector<std::string>& text_lines) {
  const size_t lines = text_lines.size();
  try {
    const geometry::CameraPose pose = data::ParseSevenScenesPose(text, kLabelFile);
    CheckPose(pose);
    std::string out = "pose ";
    AppendPose(pose, &out);
    return out;
  } catch (const data::BadItemError& error) {
    FUZZ_CHECK(error.kind() == data::BadItemKind::kBadLabel, "a pose file gave a '%d' item", int(error.kind()));
    CheckLocated(error.what(), lines);
    return std::string("error ") + error.what();
  }
}

}  // namespace
}  // namespace kestrel::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  kestrel::fuzz::FuzzLabelText(data, size, kestrel::fuzz::Parse);
  return 0;
}
