// The raw frame stream firmware-sim reads: a fixed header, then fixed-size records of a
// timestamp, an optional ground-truth pose and the raw pixel bytes of one camera frame, all
// little-endian. The layout, field by field, is in docs/frame-stream.md; its constants are
// schema/frame_stream_format.h, which the reader in firmware-sim shares.
#ifndef KESTREL_TOOLS_SYNTH_FRAME_STREAM_H_
#define KESTREL_TOOLS_SYNTH_FRAME_STREAM_H_

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>

#include "kestrel/preprocess.h"
#include "tools/synth/camera.h"
#include "trainer/geometry/pose.h"

namespace kestrel::synth {

class FrameStreamWriter {
 public:
  // Rows are padded with zeros to a multiple of `row_alignment` bytes (1: no padding).
  FrameStreamWriter(const std::filesystem::path& path, const PinholeCamera& camera, PixelFormat format,
                    int row_alignment, double frame_rate);

  // Appends an 8-bit BGR frame (converted to the stream's pixel format); `pose` may be null.
  void Add(const cv::Mat& bgr, uint64_t timestamp_us, const geometry::CameraPose* pose);
  // Writes the frame count into the header and closes the file. Until then (and in a stream
  // whose writer failed) the header's count is 0.
  void Finish();

  uint32_t stride_bytes() const { return stride_; }
  int frames() const { return frames_; }
  int64_t bytes() const;

 private:
  std::filesystem::path path_;
  std::ofstream out_;
  PinholeCamera camera_;
  PixelFormat format_;
  uint32_t stride_;
  int frames_ = 0;
};

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_FRAME_STREAM_H_
