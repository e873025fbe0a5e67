// Writes rendered frames with their exact poses in the on-disk layout of Cambridge Landmarks or
// 7-Scenes, so the trainer reads a synthetic scene through its real loaders.
//
// Cambridge: seqN/frameNNNNN.png (N from 1, frames from 00001), dataset_train.txt and
//   dataset_test.txt: 3 header lines, then `seqN/frameNNNNN.png X Y Z W P Q R` with X Y Z the
//   camera centre and W P Q R the world-to-camera quaternion (geometry::CambridgeQuaternion).
// 7-Scenes: seq-NN/frame-NNNNNN.color.png and frame-NNNNNN.pose.txt (4x4 camera-to-world,
//   geometry::CameraToWorld; frames from 000000), TrainSplit.txt / TestSplit.txt with one
//   `sequenceN` line per sequence.
// Both: camera-intrinsics.txt, the 3x3 matrix K (as the 7-Scenes copies in ../shared/data).
// With depth (AddFrame's depth_m): each image's depth beside it, its name the image's with
// `.color.png` (else `.png`) replaced by `.depth.png` (DepthPath): seq-NN/frame-NNNNNN.depth.png
// (7-Scenes' own names) or seqN/frameNNNNN.depth.png. A 16-bit grey PNG of z-depth in
// millimetres, rounded; 0 = no depth (the sky), and so is a depth beyond 65.535 m
// (DepthMillimetres).
#ifndef KESTREL_TOOLS_SYNTH_DATASET_WRITER_H_
#define KESTREL_TOOLS_SYNTH_DATASET_WRITER_H_

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "tools/synth/camera.h"
#include "trainer/geometry/pose.h"

namespace kestrel::synth {

enum class DatasetFormat { kCambridge, kSevenScenes };
// "cambridge", "7scenes"; false for anything else.
bool ParseDatasetFormat(const std::string& name, DatasetFormat* format);
std::string DatasetFormatName(DatasetFormat format);

// The depth image's path for an image path: X.color.png -> X.depth.png, else X.png -> X.depth.png.
std::string DepthPath(const std::string& image_path);

// CV_32F metres (0 = none) -> CV_16U millimetres, rounded to the nearest; 0 stays 0 (none), and
// a depth that would exceed 65535 mm, negative or not finite becomes 0 (none) too.
cv::Mat DepthMillimetres(const cv::Mat& depth_m);

class DatasetWriter {
 public:
  // Creates `root` if needed.
  DatasetWriter(DatasetFormat format, std::filesystem::path root, const PinholeCamera& camera);

  // Starts the next sequence (numbered 1, 2, ... in the order they begin) in the training or
  // the test split.
  void BeginSequence(bool train);
  // Writes the next frame of the current sequence: an 8-bit BGR image and its pose, and when
  // depth_m is not null its depth (CV_32F metres, 0 = none; RenderWithDepth) as DepthPath.
  void AddFrame(const cv::Mat& image, const geometry::CameraPose& pose, const cv::Mat* depth_m = nullptr);
  // Writes the label or split files and camera-intrinsics.txt.
  void Finish();

  // The image path of frame `frame` (0-based) of sequence `sequence`, relative to the root.
  std::string ImagePath(int sequence, int frame) const;
  // Bytes of every file written so far.
  int64_t bytes_written() const { return bytes_; }

 private:
  void WriteText(const std::string& relative, const std::string& text);
  void WriteImage(const std::string& relative, const cv::Mat& image);

  DatasetFormat format_;
  std::filesystem::path root_;
  PinholeCamera camera_;
  int sequence_ = 0;
  int frame_ = 0;
  bool train_ = true;
  std::vector<int> train_sequences_;
  std::vector<int> test_sequences_;
  std::string train_labels_;
  std::string test_labels_;
  int64_t bytes_ = 0;
};

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_DATASET_WRITER_H_
