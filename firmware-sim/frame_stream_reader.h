// A reader for the raw frame stream (docs/frame-stream.md; its constants are
// schema/frame_stream_format.h), in plain C++ over POSIX file calls:
// no library, no heap. Every field is checked as it is read; an error Status names the byte
// offset in the file, the field and what was wrong with it.
#ifndef KESTREL_FIRMWARE_SIM_FRAME_STREAM_READER_H_
#define KESTREL_FIRMWARE_SIM_FRAME_STREAM_READER_H_

#include <cstddef>
#include <cstdint>

#include "kestrel/preprocess.h"
#include "kestrel/status.h"

namespace kestrel::fwsim {

struct StreamHeader {
  uint32_t version = 0;
  uint32_t header_bytes = 0;
  int32_t width = 0;
  int32_t height = 0;
  PixelFormat pixel_format = PixelFormat::kRgb888;
  uint32_t stride_bytes = 0;
  uint32_t frame_count = 0;  // as found, or counted from the file size when the header says 0
  bool frame_count_from_size = false;
  uint32_t record_header_bytes = 0;
  double frame_rate_hz = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  uint64_t pixel_bytes = 0;   // stride_bytes * height
  uint64_t record_bytes = 0;  // record_header_bytes + pixel_bytes
};

struct FrameRecord {
  uint32_t index = 0;
  uint64_t offset = 0;  // of the record in the file
  uint64_t timestamp_us = 0;
  bool has_pose = false;
  double position[3] = {0, 0, 0};
  double orientation[4] = {0, 0, 0, 0};  // (w, x, y, z)
  Frame frame;                           // the pixels, in the caller's buffer
};

class FrameStreamReader {
 public:
  FrameStreamReader() = default;
  ~FrameStreamReader() { Close(); }
  FrameStreamReader(const FrameStreamReader&) = delete;
  FrameStreamReader& operator=(const FrameStreamReader&) = delete;

  // Opens `path` and checks the header against the file size.
  Status Open(const char* path);
  // The same for a stream already in memory: `size` bytes at `bytes`, which must outlive the
  // reader's use of them (until Close or the next Open).
  Status OpenBytes(const uint8_t* bytes, size_t size);
  void Close();

  const StreamHeader& header() const { return header_; }
  bool done() const { return next_ >= header_.frame_count; }

  // Reads the next record; its pixels go to `pixels` (at least header().pixel_bytes bytes of
  // `capacity`). Timestamps must increase from record to record.
  Status Next(uint8_t* pixels, size_t capacity, FrameRecord* record);

 private:
  // Checks the header of the open file or bytes (file_bytes_ set).
  Status ReadHeader();
  Status ReadAt(uint64_t offset, uint8_t* out, size_t bytes, const char* what, uint32_t record) const;
  bool is_open() const { return fd_ >= 0 || memory_open_; }

  int fd_ = -1;
  const uint8_t* memory_ = nullptr;  // OpenBytes: the stream instead of fd_
  bool memory_open_ = false;
  uint64_t file_bytes_ = 0;
  StreamHeader header_;
  uint32_t next_ = 0;
  uint64_t previous_timestamp_us_ = 0;
};

}  // namespace kestrel::fwsim

#endif  // KESTREL_FIRMWARE_SIM_FRAME_STREAM_READER_H_
