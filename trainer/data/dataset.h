// Camera pose datasets on disk: 7-Scenes, Cambridge Landmarks and Kestrel's plain pose list
// (docs/datasets.md). Every loader returns the same thing: frames with their image path and
// their label in the conventions of trainer/geometry/pose.h, ordered by recording (natural
// order: seq2 before seq10), then frame number.
//
// Bad input throws std::runtime_error. A bad item (a frame whose label or image is unusable)
// never stops the loader at the first one: it finds them all and the error names each (file
// and line). With LoadOptions::skip_bad the bad items are left out instead and listed in
// Dataset::skipped. What is not one frame's (a missing split file, a missing sequence folder,
// a file with no frames) is always an error.
#ifndef KESTREL_TRAINER_DATA_DATASET_H_
#define KESTREL_TRAINER_DATA_DATASET_H_

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "trainer/data/camera_intrinsics.h"
#include "trainer/data/label_parse.h"
#include "trainer/geometry/pose.h"

namespace kestrel::data {

// kAll takes every recording of the folder and needs no split files (7-Scenes folders without
// TrainSplit.txt / TestSplit.txt, such as the format sample).
enum class Split { kTrain, kTest, kAll };

enum class DatasetFormat { kAuto, kSevenScenes, kCambridge, kPoseList };

struct Dataset {
  std::filesystem::path root;
  DatasetFormat format = DatasetFormat::kAuto;  // the format that was read (never kAuto)
  Split split = Split::kAll;
  std::vector<FrameRecord> frames;  // by recording, then frame number
  std::vector<BadItem> skipped;     // with LoadOptions::skip_bad: the items left out
  // Where the frames' intrinsics came from: cameras.json, camera-intrinsics.txt, "7-Scenes'
  // published camera" (a 7-Scenes folder without the file), "LoadOptions::camera", or "" when
  // no frame has any.
  std::string intrinsics_from;
  int frames_with_depth = 0;
};

struct LoadOptions {
  // false: read the labels only and do not look for the images (the Cambridge label files in
  // ../shared/data have no images). true: every image must exist, be non-empty, start like an
  // image file OpenCV reads, and (JPEG, PNG) end with its format's end marker, which a
  // truncated copy lacks.
  bool require_images = true;
  // Leave bad items out (Dataset::skipped says which and why) instead of failing. It also
  // decodes every image once while loading (in threads; ~4 ms per 640x480 frame), so images
  // that are damaged inside are left out before training plans its epochs.
  bool skip_bad = false;
  // The camera of frames the dataset does not describe (no cameras.json entry, no
  // camera-intrinsics.txt, not 7-Scenes): `--intrinsics FX,FY,CX,CY`. Never overrides the files.
  std::optional<CameraIntrinsics> camera;
};

// Which format a folder holds: a pose list file (poses_train.txt / poses_test.txt /
// poses.txt), Cambridge label files (dataset_train.txt / dataset_test.txt), or 7-Scenes
// (TrainSplit.txt / TestSplit.txt or seq-XX folders). Throws when none matches.
DatasetFormat DetectFormat(const std::filesystem::path& root);

Dataset LoadDataset(const std::filesystem::path& root, Split split, DatasetFormat format = DatasetFormat::kAuto,
                    const LoadOptions& options = {});

// A window of `length` consecutive frames of one recording (InOneSequence): dataset.frames[first
// ... first + length - 1]. Length 1 is a single frame.
struct Window {
  size_t first = 0;
  int length = 1;
};

// Every window of `length` consecutive frames (in frame-number order) that lies inside one
// recording, starting at frames 0, stride, 2 * stride, ... of each recording. A recording
// shorter than `length` gives none. Throws for length < 1 or stride < 1.
std::vector<Window> MakeSequences(const Dataset& dataset, int length, int stride);

// "skipped 3 of 453 items of DIR (train split): 2 bad labels, 1 corrupt image", then one line
// per item; "" when nothing was skipped.
std::string SkippedReport(const Dataset& dataset);

// Names with their digit runs compared as numbers: "seq2" < "seq10" (the order of recordings).
// Ties ("seq01", "seq1") fall back to plain text order, so the order stays strict.
bool NaturalLess(const std::string& a, const std::string& b);

// "bad label", "missing image", "empty image", "corrupt image", "unlabelled image",
// "duplicate frame".
std::string ToString(BadItemKind kind);

// "train", "test", "all"; "auto", "7scenes", "cambridge", "list". Parse* throw on other names.
std::string ToString(Split split);
std::string ToString(DatasetFormat format);
Split ParseSplit(const std::string& name);
DatasetFormat ParseDatasetFormat(const std::string& name);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_DATASET_H_
