// Fuzz target: the bytes of a raw frame stream (.kstream, docs/frame-stream.md) ->
// fwsim::FrameStreamReader: OpenBytes, then up to kMaxRecords records through Next
// (docs/reliability.md).
//
// Besides the sanitizers it checks: a header that opens agrees with the file (header_bytes +
// frame_count * record_bytes is the file's size, every field in its documented range); each
// record read has the offset the layout gives, a timestamp after the previous one, a finite
// pose with a unit quaternion where it has one and exactly the file's pixel bytes; a frame
// buffer one byte short is refused; every error says where (an offset or a record); the same
// bytes read through a file (Open) give the same header, records and errors as from memory.
#include <sys/mman.h>
#include <unistd.h>

#include <cinttypes>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "firmware-sim/frame_stream_reader.h"
#include "schema/frame_stream_format.h"
#include "tests/fuzz/fuzz_check.h"

namespace kestrel::fuzz {
namespace {

constexpr int kMaxRecords = 8;
// Records with more pixel bytes than this are only checked to be refused by a smaller buffer.
constexpr uint64_t kMaxPixelBytes = uint64_t{1} << 20;

void CheckWhere(const Status& status) {
  const char* message = status.message();
  FUZZ_CHECK(std::strstr(message, "offset") != nullptr || std::strstr(message, "record") != nullptr,
             "the error says neither offset nor record: %s", message);
}

void CheckHeader(const fwsim::StreamHeader& h, size_t size) {
  FUZZ_CHECK(h.version == frame_stream::kVersion, "version %u", h.version);
  FUZZ_CHECK(h.header_bytes >= frame_stream::kHeaderBytes && h.header_bytes <= size, "header_bytes %u", h.header_bytes);
  FUZZ_CHECK(h.width >= 1 && h.width <= kMaxImageSide && h.height >= 1 && h.height <= kMaxImageSide, "%d x %d", h.width,
             h.height);
  FUZZ_CHECK(static_cast<uint32_t>(h.pixel_format) <= static_cast<uint32_t>(PixelFormat::kGray8), "pixel format %u",
             static_cast<uint32_t>(h.pixel_format));
  FUZZ_CHECK(uint64_t{h.stride_bytes} >= uint64_t(h.width) * uint64_t(BytesPerPixel(h.pixel_format)) &&
                 h.stride_bytes <= uint32_t{INT32_MAX},
             "stride %u", h.stride_bytes);
  FUZZ_CHECK(h.record_header_bytes >= frame_stream::kRecordHeaderBytes, "record_header_bytes %u",
             h.record_header_bytes);
  FUZZ_CHECK(std::isfinite(h.frame_rate_hz) && h.frame_rate_hz > 0, "frame rate %g", h.frame_rate_hz);
  FUZZ_CHECK(std::isfinite(h.fx) && h.fx > 0 && std::isfinite(h.fy) && h.fy > 0, "focal lengths %g, %g", h.fx, h.fy);
  FUZZ_CHECK(std::isfinite(h.cx) && std::isfinite(h.cy), "principal point %g, %g", h.cx, h.cy);
  FUZZ_CHECK(h.pixel_bytes == uint64_t{h.stride_bytes} * uint64_t(h.height), "pixel_bytes %" PRIu64, h.pixel_bytes);
  FUZZ_CHECK(h.record_bytes == h.record_header_bytes + h.pixel_bytes, "record_bytes %" PRIu64, h.record_bytes);
  const unsigned __int128 total = h.header_bytes + static_cast<unsigned __int128>(h.frame_count) * h.record_bytes;
  FUZZ_CHECK(total == size, "header_bytes %u + %u records of %" PRIu64 " bytes is not the file's %zu bytes",
             h.header_bytes, h.frame_count, h.record_bytes, size);
}

// Everything the reader gave for the stream, as text (to compare the memory and file readers).
std::string Read(fwsim::FrameStreamReader* reader, const Status& opened, const uint8_t* data, size_t size) {
  if (!opened.ok()) {
    CheckWhere(opened);
    return std::string("open: ") + opened.message();
  }
  const fwsim::StreamHeader& h = reader->header();
  CheckHeader(h, size);
  char text[256];
  std::snprintf(text, sizeof(text), "header %u %u %dx%d f%u s%u n%u%s r%u %a %a %a %a %a\n", h.version, h.header_bytes,
                h.width, h.height, static_cast<uint32_t>(h.pixel_format), h.stride_bytes, h.frame_count,
                h.frame_count_from_size ? "(size)" : "", h.record_header_bytes, h.frame_rate_hz, h.fx, h.fy, h.cx,
                h.cy);
  std::string out = text;
  if (h.frame_count == 0) return out;
  if (h.pixel_bytes > kMaxPixelBytes) {
    uint8_t small[64];
    fwsim::FrameRecord record;
    const Status refused = reader->Next(small, sizeof(small), &record);
    FUZZ_CHECK(!refused.ok(), "a %" PRIu64 "-byte record went into a %zu-byte buffer", h.pixel_bytes, sizeof(small));
    CheckWhere(refused);
    return out + "too large: " + refused.message();
  }
  // Exactly the record's pixel bytes, so ASan sees a write past them.
  const std::unique_ptr<uint8_t[]> pixels(new uint8_t[h.pixel_bytes]);
  {
    fwsim::FrameRecord record;
    const Status short_buffer = reader->Next(pixels.get(), h.pixel_bytes - 1, &record);
    FUZZ_CHECK(!short_buffer.ok(), "a buffer one byte short was accepted");
  }
  uint64_t previous = 0;
  for (uint32_t i = 0; i < h.frame_count && i < uint32_t{kMaxRecords}; ++i) {
    fwsim::FrameRecord record;
    const Status next = reader->Next(pixels.get(), h.pixel_bytes, &record);
    if (!next.ok()) {
      CheckWhere(next);
      return out + "record error: " + next.message();
    }
    const uint64_t offset = h.header_bytes + uint64_t{i} * h.record_bytes;
    FUZZ_CHECK(record.index == i && record.offset == offset, "record %u at %" PRIu64, record.index, record.offset);
    FUZZ_CHECK(i == 0 || record.timestamp_us > previous, "record %u: timestamp %" PRIu64 " after %" PRIu64, i,
               record.timestamp_us, previous);
    previous = record.timestamp_us;
    if (record.has_pose) {
      double norm = 0;
      for (double p : record.position) FUZZ_CHECK(std::isfinite(p), "record %u: position %g", i, p);
      for (double q : record.orientation) norm += q * q;
      FUZZ_CHECK(std::fabs(std::sqrt(norm) - 1.0) <= 1e-6, "record %u: |q| = %.9f", i, std::sqrt(norm));
    }
    const Frame& frame = record.frame;
    FUZZ_CHECK(frame.pixels == pixels.get() && frame.size_bytes == h.pixel_bytes && frame.width == h.width &&
                   frame.height == h.height && uint32_t(frame.stride_bytes) == h.stride_bytes &&
                   frame.format == h.pixel_format,
               "record %u: the frame does not match the header", i);
    FUZZ_CHECK(std::memcmp(pixels.get(), data + offset + h.record_header_bytes, h.pixel_bytes) == 0,
               "record %u: the pixels are not the file's", i);
    std::snprintf(text, sizeof(text), "record %u %" PRIu64 " %d %a %a %a %a %a %a %a\n", i, record.timestamp_us,
                  record.has_pose ? 1 : 0, record.position[0], record.position[1], record.position[2],
                  record.orientation[0], record.orientation[1], record.orientation[2], record.orientation[3]);
    out += text;
  }
  return out;
}

// The same bytes through the file reader (an in-memory file).
std::string ReadAsFile(const uint8_t* data, size_t size) {
  const int fd = memfd_create("kstream", MFD_CLOEXEC);
  FUZZ_CHECK(fd >= 0, "memfd_create failed");
  size_t written = 0;
  while (written < size) {
    const ssize_t n = ::write(fd, data + written, size - written);
    FUZZ_CHECK(n > 0, "write to the memfd failed");
    written += size_t(n);
  }
  char path[64];
  std::snprintf(path, sizeof(path), "/proc/self/fd/%d", fd);
  std::string out;
  {
    fwsim::FrameStreamReader reader;
    const Status opened = reader.Open(path);
    out = Read(&reader, opened, data, size);
  }
  ::close(fd);
  return out;
}

void FuzzFrameStream(const uint8_t* data, size_t size) {
  fwsim::FrameStreamReader reader;
  const Status opened = reader.OpenBytes(data, size);
  const std::string from_memory = Read(&reader, opened, data, size);
  const std::string from_file = ReadAsFile(data, size);
  FUZZ_CHECK(from_memory == from_file, "memory and file readers differ:\n%s---\n%s", from_memory.c_str(),
             from_file.c_str());
}

}  // namespace
}  // namespace kestrel::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  kestrel::fuzz::FuzzFrameStream(data, size);
  return 0;
}
