// The runtime's view of a decoded OpenCV image: a Frame over a CV_8UC3 BGR cv::Mat's pixels
// (imread's IMREAD_COLOR result), without a copy. The trainer's loader, the tools and the tests
// hand camera images to Preprocess and Session::Push through it, so that all of them read the
// image the same way. The Mat must outlive the Frame.
#ifndef KESTREL_TRAINER_DATA_BGR_FRAME_H_
#define KESTREL_TRAINER_DATA_BGR_FRAME_H_

#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>

#include "kestrel/preprocess.h"

namespace kestrel::data {

inline Frame BgrFrame(const cv::Mat& bgr) {
  Frame frame;
  frame.pixels = bgr.data;
  frame.width = bgr.cols;
  frame.height = bgr.rows;
  frame.stride_bytes = static_cast<int32_t>(bgr.step[0]);
  frame.size_bytes = bgr.step[0] * static_cast<size_t>(bgr.rows);
  frame.format = PixelFormat::kBgr888;
  return frame;
}

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_BGR_FRAME_H_
