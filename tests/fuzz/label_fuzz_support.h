// What the label-file fuzz targets (seven_scenes_pose, seven_scenes_split, cambridge_labels,
// pose_list, camera_intrinsics) check beyond the sanitizers, in one place: every error names
// the file and, where it has one, a line of the input; every accepted pose is finite, inside
// the position range and a unit quaternion with w >= 0; the same bytes parse the same way twice.
// Any exception other than the documented std::runtime_error escapes the target, which libFuzzer
// records as a crash.
#ifndef KESTREL_TESTS_FUZZ_LABEL_FUZZ_SUPPORT_H_
#define KESTREL_TESTS_FUZZ_LABEL_FUZZ_SUPPORT_H_

#include <cinttypes>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "tests/fuzz/fuzz_check.h"
#include "trainer/data/label_parse.h"
#include "trainer/data/text_file.h"

namespace kestrel::fuzz {

// The name the parsers are given for the input (errors must start with it).
constexpr const char* kLabelFile = "fuzz-root/labels.txt";
constexpr const char* kLabelRoot = "fuzz-root";

// `message` is "FILE: what" or "FILE:LINE: what" with LINE one of the input's `lines` lines
// (line_wanted: it must have one), and says something after the location.
inline void CheckLocated(const std::string& message, size_t lines, bool line_wanted = false) {
  const size_t file = std::strlen(kLabelFile);
  FUZZ_CHECK(message.compare(0, file, kLabelFile) == 0, "the error does not start with the file name: %s",
             message.c_str());
  FUZZ_CHECK(message.size() > file && message[file] == ':', "no ':' after the file name: %s", message.c_str());
  size_t what = file + 1;
  if (message.size() > what && message[what] != ' ') {
    char* end = nullptr;
    const long line = std::strtol(message.c_str() + what, &end, 10);
    FUZZ_CHECK(end != message.c_str() + what && *end == ':', "no line number after the file name: %s", message.c_str());
    FUZZ_CHECK(line >= 1 && size_t(line) <= lines, "line %ld of %zu lines: %s", line, lines, message.c_str());
    what = size_t(end - message.c_str()) + 1;
  } else {
    FUZZ_CHECK(!line_wanted, "the error names no line: %s", message.c_str());
  }
  FUZZ_CHECK(message.size() > what + 1 && message[what] == ' ', "nothing said after the location: %s", message.c_str());
}

inline void CheckPose(const geometry::CameraPose& pose) {
  for (int axis = 0; axis < 3; ++axis) {
    const double x = pose.position[axis];
    FUZZ_CHECK(std::isfinite(x) && std::abs(x) <= data::kMaxPositionCoordinate, "position %d = %g", axis, x);
  }
  const Eigen::Quaterniond& q = pose.orientation;
  FUZZ_CHECK(q.coeffs().allFinite(), "quaternion not finite");
  FUZZ_CHECK(std::abs(q.squaredNorm() - 1.0) < 1e-9, "quaternion norm^2 %.12f", q.squaredNorm());
  FUZZ_CHECK(q.w() >= 0, "quaternion w %g < 0", q.w());
}

// The bits of a double, for outputs that must repeat exactly.
inline void AppendBits(double value, std::string* out) {
  uint64_t bits;
  std::memcpy(&bits, &value, sizeof(bits));
  char text[20];
  std::snprintf(text, sizeof(text), "%016" PRIx64 " ", bits);
  *out += text;
}

inline void AppendPose(const geometry::CameraPose& pose, std::string* out) {
  for (int i = 0; i < 3; ++i) AppendBits(pose.position[i], out);
  for (int i = 0; i < 4; ++i) AppendBits(pose.orientation.coeffs()[i], out);
}

// Everything a parse of a label file gave, as text (to compare two parses of the same bytes).
inline std::string Describe(const data::ParsedLabels& parsed) {
  std::string out;
  for (const data::LabelledFrame& f : parsed.frames) {
    out += f.frame.image.string() + "|" + f.frame.recording + "|" + std::to_string(f.frame.frame_number) + "|" +
           f.frame.depth.string() + "|" + f.source.string() + ":" + std::to_string(f.line) + "|";
    AppendPose(f.frame.pose, &out);
    out += "\n";
  }
  for (const data::BadItem& item : parsed.bad) {
    out += std::to_string(int(item.kind)) + "|" + item.message + "|" + item.recording + "|" +
           std::to_string(item.frame_number) + "\n";
  }
  return out;
}

// The checks on a label file's frames and bad items: `lines` lines of which `labels` were label
// lines (not blank, not a comment, not the header): each gave one frame or one bad item.
inline void CheckParsedLabels(const data::ParsedLabels& parsed, size_t lines, size_t labels) {
  FUZZ_CHECK(parsed.frames.size() + parsed.bad.size() == labels, "%zu frames + %zu bad items from %zu label lines",
             parsed.frames.size(), parsed.bad.size(), labels);
  for (const data::LabelledFrame& f : parsed.frames) {
    CheckPose(f.frame.pose);
    FUZZ_CHECK(f.frame.frame_number >= 0, "frame number %" PRId64, f.frame.frame_number);
    FUZZ_CHECK(f.source == kLabelFile, "frame from %s", f.source.c_str());
    FUZZ_CHECK(f.line >= 1 && size_t(f.line) <= lines, "frame of line %d of %zu", f.line, lines);
  }
  for (const data::BadItem& item : parsed.bad) {
    FUZZ_CHECK(item.kind == data::BadItemKind::kBadLabel, "a label line gave a '%d' item", int(item.kind));
    CheckLocated(item.message, lines, true);
  }
}

// One fuzz input as label text: runs `parse(text, lines)` (a description of what the parser gave,
// or of why it refused; `lines` the text's lines) twice, and the same bytes must give the same
// result.
template <typename Parse>
void FuzzLabelText(const uint8_t* data, size_t size, Parse parse) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const std::vector<std::string> lines = data::SplitLines(text);
  const std::string first = parse(text, lines);
  FUZZ_CHECK(parse(text, lines) == first, "a second parse differs from the first: %s", first.c_str());
}

}  // namespace kestrel::fuzz

#endif  // KESTREL_TESTS_FUZZ_LABEL_FUZZ_SUPPORT_H_
