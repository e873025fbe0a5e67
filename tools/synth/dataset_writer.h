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

class DatasetWriter {
 public:
  // Creates `root` if needed.
  DatasetWriter(DatasetFormat format, std::filesystem::path root, const PinholeCamera& camera);

  // Starts the next sequence (numbered 1, 2, ... in the order they begin) in the training or
  // the test split.
  void BeginSequence(bool train);
  // Writes the next frame of the current sequence: an 8-bit BGR image and its pose.
  void AddFrame(const cv::Mat& image, const geometry::CameraPose& pose);
  // Writes the label or split files and camera-intrinsics.txt.
  void Finish();

  // The image path of frame `frame` (0-based) of sequence `sequence`, relative to the root.
  std::string ImagePath(int sequence, int frame) const;
  // Bytes of every file written so far.
  int64_t bytes_written() const { return bytes_; }

 private:
  void WriteText(const std::string& relative, const std::string& text);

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
