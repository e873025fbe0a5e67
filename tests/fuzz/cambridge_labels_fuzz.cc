// Fuzz target: the bytes of a Cambridge Landmarks dataset_train.txt / dataset_test.txt (3 header
// lines, then "seqN/frameNNNNN.png X Y Z W P Q R") -> data::ParseCambridgeLabels
// (docs/reliability.md, docs/datasets.md).
//
// Besides the sanitizers it checks (label_fuzz_support.h): each label line gives one frame (a
// finite pose inside the position range, unit quaternion, w >= 0, a frame number, a recording)
// or one bad label whose message names the file and the line; a file without its header throws
// std::runtime_error naming the file; the same bytes give the same result again.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "tests/fuzz/label_fuzz_support.h"

namespace kestrel::fuzz {
namespace {

constexpr size_t kHeaderLines = 3;

std::string Parse(std::string_view text, const std::vector<std::string>& lines) {
  data::ParsedLabels parsed;
  try {
    data::ParseCambridgeLabels(text, kLabelRoot, kLabelFile, &parsed);
  } catch (const std::runtime_error& error) {
    FUZZ_CHECK(lines.size() < kHeaderLines, "refused with its header: %s", error.what());
    CheckLocated(error.what(), lines.size());
    return std::string("error ") + error.what();
  }
  FUZZ_CHECK(lines.size() >= kHeaderLines, "accepted without its 3 header lines");
  size_t labels = 0;
  for (size_t i = kHeaderLines; i < lines.size(); ++i) labels += data::Tokens(lines[i]).empty() ? 0 : 1;
  CheckParsedLabels(parsed, lines.size(), labels);
  for (const data::LabelledFrame& f : parsed.frames) {
    FUZZ_CHECK(!f.frame.recording.empty(), "line %d: a frame without a recording", f.line);
  }
  return Describe(parsed);
}

}  // namespace
}  // namespace kestrel::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  kestrel::fuzz::FuzzLabelText(data, size, kestrel::fuzz::Parse);
  return 0;
}
