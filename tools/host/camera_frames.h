// Camera frames for the benchmarks: real ones where the shared data is there, synthetic otherwise.
#ifndef KESTREL_TOOLS_HOST_CAMERA_FRAMES_H_
#define KESTREL_TOOLS_HOST_CAMERA_FRAMES_H_

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace kestrel::host {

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

}  // namespace kestrel::host

#endif  // KESTREL_TOOLS_HOST_CAMERA_FRAMES_H_
