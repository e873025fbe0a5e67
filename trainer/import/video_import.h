// `kestrel import video`: a video and a pose log (trainer/import/pose_log.h) as a Kestrel
// dataset (trainer/import/imported_dataset.h). Frames are decoded with OpenCV's VideoCapture
// and written as PNG (lossless: the trainer sees the decoded pixels) to OUT/frames/; frame i
// is at video time i / fps, log time i / fps + time_offset, and gets the log's pose there.
// A frame outside the log's time span is a bad row: the pose is never extrapolated. The video is
// read twice: once without decoding to find the bad rows (nothing is written when there are any
// and skip_bad is off), then to decode the frames it keeps.
#ifndef KESTREL_TRAINER_IMPORT_VIDEO_IMPORT_H_
#define KESTREL_TRAINER_IMPORT_VIDEO_IMPORT_H_

#include <array>
#include <filesystem>
#include <optional>

#include "trainer/import/bad_rows.h"
#include "trainer/import/imported_dataset.h"
#include "trainer/import/pose_log.h"

namespace kestrel::import {

struct VideoImportOptions {
  std::filesystem::path video;
  std::filesystem::path poses;  // the CSV pose log
  std::filesystem::path out;
  PoseLogOptions log;
  double fps = 0;          // 0: the video's own (CAP_PROP_FPS)
  double time_offset = 0;  // log time of the video's first frame, seconds
  int frame_step = 1;      // keep frames 0, step, 2 step, ...
  // fx, fy, cx, cy in pixels, written to cameras.json (PINHOLE); unset: no camera.
  std::optional<std::array<double, 4>> intrinsics;
  SplitOptions split;  // test_folders does not apply (one recording, "frames")
  bool skip_bad = false;
  bool progress = true;
};

struct VideoImportReport {
  int video_frames = 0;  // frames in the video
  int kept_frames = 0;   // after frame_step, inside the log
  double fps = 0;
  int width = 0, height = 0;
  size_t log_rows = 0;
  double log_first_s = 0, log_last_s = 0;
  WrittenDataset written;
  BadRows bad;
};

VideoImportReport ImportVideo(const VideoImportOptions& options);

}  // namespace kestrel::import

#endif  // KESTREL_TRAINER_IMPORT_VIDEO_IMPORT_H_
