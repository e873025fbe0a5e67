// Camera frames for the benchmarks (kestrel bench, bench/peers, the ONNX tests): real ones where the
// shared data is there, synthetic otherwise; decoded through image_file.h like every image a user
// gives.
#ifndef KESTREL_TRAINER_DATA_CAMERA_FRAMES_H_
#define KESTREL_TRAINER_DATA_CAMERA_FRAMES_H_

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace kestrel::data {

struct CameraFrames {
  std::vector<cv::Mat> images;  // BGR, 8 bit
  std::string description;      // where they came from, for the report
};

// Up to `count` frames (in file name order) from the *.jpg / *.png files of `dir`; with an empty
// `dir`, the 7-Scenes test frames of the shared data ($KESTREL_SHARED_DATA, else the build's
// KESTREL_SHARED_DATA) or, when those are missing, `count` synthetic 640x480 frames (smooth
// colour gradients, a moving textured square and sensor-like noise). Throws std::runtime_error
// when `dir` is given but holds no readable image.
CameraFrames LoadCameraFrames(const std::string& dir, int count);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_CAMERA_FRAMES_H_
