// What every import writes: Kestrel's pose list (docs/datasets.md) split into train and test,
// and the intrinsics of the cameras that took the frames (cameras.json, below). The result
// loads with data::LoadDataset like any pose list, so `kestrel train --data OUT` reads it.
//
// cameras.json is described in trainer/data/camera_intrinsics.h, which reads it. "depth_maps", when
// the import had them, maps images to {"file": depth map (named as the images are), "scale":
// metres per stored value}.
#ifndef KESTREL_TRAINER_IMPORT_IMPORTED_DATASET_H_
#define KESTREL_TRAINER_IMPORT_IMPORTED_DATASET_H_

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "trainer/data/camera_intrinsics.h"
#include "trainer/geometry/pose.h"

namespace kestrel::import {

struct ImportedFrame {
  std::filesystem::path image;  // as it opens from the working directory
  std::string folder;           // the folder the split by folder looks at ("seq-02"; "" at the top)
  geometry::CameraPose pose;
  int64_t camera_id = 0;  // 0: no camera in the table
  // A depth map of the frame (COLMAP's dense depth_maps/NAME.geometric.bin), "" when none, and
  // the factor that turns its values into metres of the dataset's world frame.
  std::filesystem::path depth_map;
  double depth_scale = 1.0;
};

// Which frames are test frames. Frames are ordered as the loader orders them (folder in natural
// order, then the number in the file name); with test_every N, frames 0, N, 2N, ... of that
// order are test frames; with test_folders, the frames of those folders. At most one of the two.
struct SplitOptions {
  int test_every = 0;
  std::vector<std::string> test_folders;
};

struct WrittenDataset {
  std::filesystem::path root;
  int train_frames = 0;
  int test_frames = 0;
  int cameras = 0;
  int depth_maps = 0;
  std::vector<std::filesystem::path> files;  // what was written
  // What data::LoadDataset leaves out of it with skip_bad (an image that is there but does
  // not decode): data::SkippedReport of each split, "" when nothing.
  std::string loader_report;
};

// Writes out/poses_train.txt, out/poses_test.txt (when the split has test frames) and
// out/cameras.json, and removes a poses.txt or an unneeded poses_test.txt already there. Images
// are written relative to `out` (absolute when the two share no folder below the file system's
// root). Throws for an image path with white space (the pose list cannot hold it), for two
// frames of one image, and for a bad split. Then loads what it wrote as `kestrel train` will
// (data::LoadDataset, images checked; with skip_bad also decoded), so a dataset the trainer
// cannot read is an error here.
WrittenDataset WriteImportedDataset(const std::filesystem::path& out, std::vector<ImportedFrame> frames,
                                    const std::vector<data::CameraIntrinsics>& cameras, const SplitOptions& split,
                                    bool skip_bad);

}  // namespace kestrel::import

#endif  // KESTREL_TRAINER_IMPORT_IMPORTED_DATASET_H_
