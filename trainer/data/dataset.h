// Camera pose datasets on disk: 7-Scenes, Cambridge Landmarks and Kestrel's plain pose list
// (docs/datasets.md). Every loader returns the same thing: frames with their image path and
// their label in the conventions of trainer/geometry/pose.h, ordered by recording (natural
// order: seq2 before seq10), then frame number. Bad input throws std::runtime_error naming the
// file (and line) at fault.
#ifndef KESTREL_TRAINER_DATA_DATASET_H_
#define KESTREL_TRAINER_DATA_DATASET_H_

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "trainer/geometry/pose.h"

namespace kestrel::data {

// kAll takes every recording of the folder and needs no split files (7-Scenes folders without
// TrainSplit.txt / TestSplit.txt, such as the format sample).
enum class Split { kTrain, kTest, kAll };

enum class DatasetFormat { kAuto, kSevenScenes, kCambridge, kPoseList };

struct FrameRecord {
  std::filesystem::path image;  // absolute or relative to the working directory, ready to open
  geometry::CameraPose pose;    // camera centre and q_wc (w >= 0)
  std::string recording;        // "seq-01", "seq5", ...: sequences never cross recordings
  int64_t frame_number = 0;     // order inside the recording
};

struct Dataset {
  std::filesystem::path root;
  DatasetFormat format = DatasetFormat::kAuto;  // the format that was read (never kAuto)
  Split split = Split::kAll;
  std::vector<FrameRecord> frames;  // by recording, then frame number
};

struct LoadOptions {
  // false: read the labels only and do not look for the images (the Cambridge label files in
  // ../shared/data have no images). true: a missing image is an error naming its path.
  bool require_images = true;
};

// Which format a folder holds: a pose list file (poses_train.txt / poses_test.txt /
// poses.txt), Cambridge label files (dataset_train.txt / dataset_test.txt), or 7-Scenes
// (TrainSplit.txt / TestSplit.txt or seq-XX folders). Throws when none matches.
DatasetFormat DetectFormat(const std::filesystem::path& root);

Dataset LoadDataset(const std::filesystem::path& root, Split split, DatasetFormat format = DatasetFormat::kAuto,
                    const LoadOptions& options = {});

// A window of `length` consecutive frames of one recording: dataset.frames[first ...
// first + length - 1]. Length 1 is a single frame.
struct Window {
  size_t first = 0;
  int length = 1;
};

// Every window of `length` consecutive frames (in frame-number order) that lies inside one
// recording, starting at frames 0, stride, 2 * stride, ... of each recording. A recording
// shorter than `length` gives none. Throws for length < 1 or stride < 1.
std::vector<Window> MakeSequences(const Dataset& dataset, int length, int stride);

// "train", "test", "all"; "auto", "7scenes", "cambridge", "list". Parse* throw on other names.
std::string ToString(Split split);
std::string ToString(DatasetFormat format);
Split ParseSplit(const std::string& name);
DatasetFormat ParseDatasetFormat(const std::string& name);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_DATASET_H_
