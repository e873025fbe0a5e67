// The dataset label formats (docs/datasets.md) parsed from a file's bytes: 7-Scenes split files
// and pose files, Cambridge Landmarks label files and Kestrel's pose list. data::LoadDataset reads
// the files and hands their bytes here; the parsers touch no image and need neither OpenCV nor
// libtorch (the fuzz targets in tests/fuzz/ call them directly).
//
// `file` is only the name errors give ("file:line: what", "file: what" where there is no line);
// `root` is the folder image names are relative to.
#ifndef KESTREL_TRAINER_DATA_LABEL_PARSE_H_
#define KESTREL_TRAINER_DATA_LABEL_PARSE_H_

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "trainer/data/camera_intrinsics.h"
#include "trainer/geometry/pose.h"

namespace kestrel::data {

// Largest |coordinate| a label's position may have: the runtime's Q15.16 position output reaches
// +-32768 m, and the margin leaves the network room to predict past the frames it saw. A label
// beyond it (or one like 1e300, which overflows the training loss) is a bad label.
constexpr double kMaxPositionCoordinate = 30000.0;

struct FrameRecord {
  std::filesystem::path image;  // absolute or relative to the working directory, ready to open
  geometry::CameraPose pose;    // camera centre and q_wc (w >= 0)
  std::string recording;        // "seq-01", "seq5", ...: sequences never cross recordings
  int64_t frame_number = 0;     // order inside the recording
  // Parts of a recording between frames left out as bad (LoadOptions::skip_bad) count from 0:
  // a sequence never spans such a gap.
  int segment = 0;
  // The frame's depth image (7-Scenes' 16-bit millimetres), "" when it has none: 7-Scenes and
  // Cambridge take X.depth.png beside X.color.png (X.png) when it exists, the pose list its
  // optional ninth column.
  std::filesystem::path depth;
  // The camera's intrinsics, nullopt when unknown (Dataset::intrinsics_from says from where).
  std::optional<CameraIntrinsics> camera;
};

// Whether frames `a` and `b` may sit in one sequence: one recording, no skipped frame between.
inline bool InOneSequence(const FrameRecord& a, const FrameRecord& b) {
  return a.recording == b.recording && a.segment == b.segment;
}

// Why a frame could not be used.
enum class BadItemKind : uint8_t {
  kBadLabel,         // a pose line or pose file that does not parse or is not a valid pose
  kMissingImage,     // the label's image does not exist
  kEmptyImage,       // the image file has 0 bytes
  kCorruptImage,     // not an image, truncated, or (skip_bad) does not decode
  kUnlabelledImage,  // 7-Scenes: a frame image without its pose file
  kDuplicateFrame,   // two labels for one (recording, frame number): neither is trusted
};
constexpr int kBadItemKinds = 6;

struct BadItem {
  BadItemKind kind = BadItemKind::kBadLabel;
  std::string message;  // "file:line: what" (line only where there is one)
  // Where the frame sat, when the item says (-1: a line without a usable image name).
  std::string recording;
  int64_t frame_number = -1;
};

// One frame's label or image is unusable (the loaders record it as a BadItem and go on);
// what() is the item's message.
class BadItemError : public std::runtime_error {
 public:
  BadItemError(BadItemKind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  BadItemKind kind() const { return kind_; }
  // The item, at the frame's place when known.
  BadItem item(const std::string& recording = "", int64_t frame_number = -1) const {
    return BadItem{kind_, what(), recording, frame_number};
  }

 private:
  BadItemKind kind_;
};

// How every dataset error names its place: "file:line", or "file" where there is no line.
std::string Where(const std::filesystem::path& file, int line);
// "file:line: what".
std::string Located(const std::filesystem::path& file, int line, const std::string& what);
// Something wrong that is not one frame's: loading stops (std::runtime_error).
[[noreturn]] void Fail(const std::filesystem::path& file, int line, const std::string& what);
// One frame's problem, which --skip-bad may skip.
[[noreturn]] void FailItem(BadItemKind kind, const std::filesystem::path& file, int line, const std::string& what);

// A frame with the label line or pose file it came from (for messages about its image).
struct LabelledFrame {
  FrameRecord frame;
  std::filesystem::path source;
  int line = 0;
};

// What label files gave: the frames in file order and the bad items.
struct ParsedLabels {
  std::vector<LabelledFrame> frames;
  std::vector<BadItem> bad;
};

// 7-Scenes TrainSplit.txt / TestSplit.txt: one "sequenceN" per line (blank lines allowed) ->
// the folders "seq-0N". Throws std::runtime_error naming file and line; a file that names no
// sequence is an error too.
std::vector<std::string> ParseSevenScenesSplit(std::string_view text, const std::filesystem::path& file);

// A 7-Scenes frame-NNNNNN.pose.txt: the 4x4 camera-to-world matrix, row by row. Throws
// BadItemError (kBadLabel) naming file and line when it is not a rigid transform with a position
// inside +-kMaxPositionCoordinate.
geometry::CameraPose ParseSevenScenesPose(std::string_view text, const std::filesystem::path& file);

// A Cambridge dataset_train.txt / dataset_test.txt: 3 header lines, then
// "seqN/frameNNNNN.png X Y Z W P Q R" per frame. Appends the frames (image: root / name) and a
// BadItem per bad line to `out`; throws std::runtime_error when the header is missing.
void ParseCambridgeLabels(std::string_view text, const std::filesystem::path& root, const std::filesystem::path& file,
                          ParsedLabels* out);

// A pose list (poses_train.txt, ...): "image x y z qw qx qy qz [depth]" per frame, '#' comments.
// Appends the frames and a BadItem per bad line to `out`. With `require_images` a named depth
// image must exist (the only file this looks at).
void ParsePoseList(std::string_view text, const std::filesystem::path& root, const std::filesystem::path& file,
                   bool require_images, ParsedLabels* out);

// The number in a frame's file name: the last run of digits of the name without its extension
// ("frame00042.png" -> 42, "frame-000042.color.png" -> 42). -1 when there is none.
int64_t FrameNumberFromName(const std::filesystem::path& image);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_LABEL_PARSE_H_
