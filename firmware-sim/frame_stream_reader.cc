#include "firmware-sim/frame_stream_reader.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>

#include "schema/frame_stream_format.h"

namespace kestrel::fwsim {

using namespace frame_stream;  // the format's constants

namespace {

// Fixed-width little-endian fields, decoded byte by byte so the host's byte order never matters.
uint32_t U32At(const uint8_t* p) {
  return uint32_t{p[0]} | uint32_t{p[1]} << 8 | uint32_t{p[2]} << 16 | uint32_t{p[3]} << 24;
}
uint64_t U64At(const uint8_t* p) { return uint64_t{U32At(p)} | uint64_t{U32At(p + 4)} << 32; }
double F64At(const uint8_t* p) {
  const uint64_t bits = U64At(p);
  double value;
  std::memcpy(&value, &bits, sizeof(value));
  return value;
}

// The header's fields (docs/frame-stream.md), to name the one a short file ends in.
struct Field {
  uint32_t offset;
  uint32_t bytes;
  const char* name;
};
constexpr Field kHeaderFields[] = {
    {header_field::kMagic, 8, "magic"},
    {header_field::kVersion, 4, "version"},
    {header_field::kHeaderBytes, 4, "header_bytes"},
    {header_field::kWidth, 4, "width"},
    {header_field::kHeight, 4, "height"},
    {header_field::kPixelFormat, 4, "pixel_format"},
    {header_field::kStrideBytes, 4, "stride_bytes"},
    {header_field::kFrameCount, 4, "frame_count"},
    {header_field::kRecordHeaderBytes, 4, "record_header_bytes"},
    {header_field::kFrameRateHz, 8, "frame_rate_hz"},
    {header_field::kIntrinsics, 8, "fx"},
    {header_field::kIntrinsics + 8, 8, "fy"},
    {header_field::kIntrinsics + 16, 8, "cx"},
    {header_field::kIntrinsics + 24, 8, "cy"},
    {header_field::kReserved, kHeaderBytes - header_field::kReserved, "reserved"},
};

const char* HeaderFieldAt(uint64_t offset) {
  for (const Field& f : kHeaderFields) {
    if (offset < uint64_t{f.offset} + f.bytes) return f.name;
  }
  return "reserved";
}

Status StreamError(const char* format, ...) __attribute__((format(printf, 1, 2)));
Status StreamError(const char* format, ...) {
  char text[Status::kMessageCapacity];
  va_list args;
  va_start(args, format);
  std::vsnprintf(text, sizeof(text), format, args);
  va_end(args);
  return Status::Error(StatusCode::kInvalidArgument, "%s", text);
}

}  // namespace

Status FrameStreamReader::Open(const char* path) {
  Close();
  header_ = StreamHeader();
  next_ = 0;
  previous_timestamp_us_ = 0;
  fd_ = ::open(path, O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) return StreamError("cannot open: %s", std::strerror(errno));
  struct stat info;
  if (::fstat(fd_, &info) != 0) return StreamError("cannot stat: %s", std::strerror(errno));
  file_bytes_ = static_cast<uint64_t>(info.st_size);
  return ReadHeader();
}

Status FrameStreamReader::OpenBytes(const uint8_t* bytes, size_t size) {
  Close();
  header_ = StreamHeader();
  next_ = 0;
  previous_timestamp_us_ = 0;
  memory_ = bytes;
  memory_open_ = true;
  file_bytes_ = size;
  return ReadHeader();
}

Status FrameStreamReader::ReadHeader() {
  uint8_t h[kHeaderBytes];
  if (file_bytes_ < kHeaderBytes) {
    return StreamError("truncated header: the file ends at offset %" PRIu64
                       " inside field %s; a version 1 header is %u bytes",
                       file_bytes_, HeaderFieldAt(file_bytes_), kHeaderBytes);
  }
  KESTREL_RETURN_IF_ERROR(ReadAt(0, h, sizeof(h), "header", 0));
  if (std::memcmp(h, kMagic, sizeof(kMagic)) != 0) {
    return StreamError(
        "offset %u, field magic: %02x %02x %02x %02x %02x %02x %02x %02x is not \"KSTREAM\\0\" "
        "(not a Kestrel frame stream)",
        header_field::kMagic, h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7]);
  }
  StreamHeader s;
  s.version = U32At(h + header_field::kVersion);
  if (s.version != kVersion) {
    return StreamError("offset %u, field version: %u, this reader knows version %u", header_field::kVersion, s.version,
                       kVersion);
  }
  s.header_bytes = U32At(h + header_field::kHeaderBytes);
  if (s.header_bytes < kHeaderBytes || s.header_bytes > file_bytes_) {
    return StreamError("offset %u, field header_bytes: %u, needs %u..%" PRIu64
                       " (at least version 1's header, at most the file)",
                       header_field::kHeaderBytes, s.header_bytes, kHeaderBytes, file_bytes_);
  }
  const uint32_t width = U32At(h + header_field::kWidth);
  const uint32_t height = U32At(h + header_field::kHeight);
  if (width < 1 || width > uint32_t{kMaxImageSide}) {
    return StreamError("offset %u, field width: %u outside 1..%d", header_field::kWidth, width, kMaxImageSide);
  }
  if (height < 1 || height > uint32_t{kMaxImageSide}) {
    return StreamError("offset %u, field height: %u outside 1..%d", header_field::kHeight, height, kMaxImageSide);
  }
  s.width = static_cast<int32_t>(width);
  s.height = static_cast<int32_t>(height);
  const uint32_t format = U32At(h + header_field::kPixelFormat);
  if (format > static_cast<uint32_t>(PixelFormat::kGray8)) {
    return StreamError("offset %u, field pixel_format: %u, expected 0 (RGB888), 1 (BGR888) or 2 (GRAY8)",
                       header_field::kPixelFormat, format);
  }
  s.pixel_format = static_cast<PixelFormat>(format);
  s.stride_bytes = U32At(h + header_field::kStrideBytes);
  const uint64_t row_bytes = uint64_t{width} * static_cast<uint64_t>(BytesPerPixel(s.pixel_format));
  if (s.stride_bytes < row_bytes || s.stride_bytes > uint32_t{INT32_MAX}) {
    return StreamError("offset %u, field stride_bytes: %u, needs width * bytes per pixel = %" PRIu64 "..%d",
                       header_field::kStrideBytes, s.stride_bytes, row_bytes, INT32_MAX);
  }
  s.record_header_bytes = U32At(h + header_field::kRecordHeaderBytes);
  if (s.record_header_bytes < kRecordHeaderBytes) {
    return StreamError("offset %u, field record_header_bytes: %u, version 1 records need at least %u",
                       header_field::kRecordHeaderBytes, s.record_header_bytes, kRecordHeaderBytes);
  }
  s.frame_rate_hz = F64At(h + header_field::kFrameRateHz);
  if (!std::isfinite(s.frame_rate_hz) || s.frame_rate_hz <= 0) {
    return StreamError("offset %u, field frame_rate_hz: %g is not a positive finite rate", header_field::kFrameRateHz,
                       s.frame_rate_hz);
  }
  const char* intrinsic_names[] = {"fx", "fy", "cx", "cy"};
  double* intrinsics[] = {&s.fx, &s.fy, &s.cx, &s.cy};
  for (uint32_t i = 0; i < 4; ++i) {
    const uint32_t offset = header_field::kIntrinsics + 8 * i;
    *intrinsics[i] = F64At(h + offset);
    if (!std::isfinite(*intrinsics[i]) || (i < 2 && *intrinsics[i] <= 0)) {
      return StreamError("offset %u, field %s: %g is not %s", offset, intrinsic_names[i], *intrinsics[i],
                         i < 2 ? "a positive finite focal length" : "finite");
    }
  }
  for (uint32_t i = header_field::kReserved; i < kHeaderBytes; ++i) {
    if (h[i] != 0) {
      return StreamError("offset %u, field reserved: 0x%02x, version 1 writes zero", i, h[i]);
    }
  }
  s.pixel_bytes = uint64_t{s.stride_bytes} * height;
  s.record_bytes = s.record_header_bytes + s.pixel_bytes;

  const uint32_t declared = U32At(h + header_field::kFrameCount);
  const uint64_t body = file_bytes_ - s.header_bytes;
  if (declared == 0) {
    const uint64_t whole = body / s.record_bytes;
    if (body % s.record_bytes != 0) {
      return StreamError("offset %" PRIu64 ", record %" PRIu64 ": the file ends %" PRIu64
                         " bytes into a record of %" PRIu64
                         " (frame_count at offset %u is 0: an unfinished, truncated stream)",
                         file_bytes_, whole, body % s.record_bytes, s.record_bytes, header_field::kFrameCount);
    }
    if (whole > UINT32_MAX) {
      return StreamError("offset %u, field frame_count: more than 2^32 - 1 records", header_field::kFrameCount);
    }
    s.frame_count = static_cast<uint32_t>(whole);
    s.frame_count_from_size = true;
  } else {
    // declared * record_bytes can pass 2^64 (up to 2^32 records of up to 2^46 bytes): compare
    // record counts, so a product that wraps around never matches the file's size.
    const uint64_t whole = body / s.record_bytes;
    if (whole < declared) {
      return StreamError("offset %" PRIu64 ", record %" PRIu64 ": the file ends %" PRIu64
                         " bytes into a record of %" PRIu64 "; frame_count (offset %u) says %u records",
                         file_bytes_, whole, body % s.record_bytes, s.record_bytes, header_field::kFrameCount,
                         declared);
    }
    const uint64_t expected = uint64_t{declared} * s.record_bytes;
    if (body > expected) {
      return StreamError("offset %" PRIu64 ": %" PRIu64
                         " bytes follow the last of the %u records that frame_count (offset %u) declares",
                         s.header_bytes + expected, body - expected, declared, header_field::kFrameCount);
    }
    s.frame_count = declared;
  }
  header_ = s;
  return Status::Ok();
}

void FrameStreamReader::Close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  memory_ = nullptr;
  memory_open_ = false;
}

Status FrameStreamReader::ReadAt(uint64_t offset, uint8_t* out, size_t bytes, const char* what, uint32_t record) const {
  if (memory_open_) {
    const size_t available = offset >= file_bytes_ ? 0 : static_cast<size_t>(file_bytes_ - offset);
    if (available < bytes) {
      return StreamError("offset %" PRIu64 " (record %u, %s): the file ends after %zu of %zu bytes", offset + available,
                         record, what, available, bytes);
    }
    if (bytes > 0) std::memcpy(out, memory_ + offset, bytes);
    return Status::Ok();
  }
  size_t done = 0;
  while (done < bytes) {
    const ssize_t got = ::pread(fd_, out + done, bytes - done, static_cast<off_t>(offset + done));
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) {
      return StreamError("offset %" PRIu64 " (record %u, %s): read failed: %s", offset + done, record, what,
                         std::strerror(errno));
    }
    if (got == 0) {
      return StreamError("offset %" PRIu64 " (record %u, %s): the file ends after %zu of %zu bytes", offset + done,
                         record, what, done, bytes);
    }
    done += static_cast<size_t>(got);
  }
  return Status::Ok();
}

Status FrameStreamReader::Next(uint8_t* pixels, size_t capacity, FrameRecord* record) {
  if (!is_open()) return Status::Error(StatusCode::kInvalidArgument, "frame stream: not open");
  if (done()) return Status::Error(StatusCode::kInvalidArgument, "frame stream: no record after the last one");
  const uint32_t index = next_;
  const uint64_t offset = header_.header_bytes + uint64_t{index} * header_.record_bytes;
  if (capacity < header_.pixel_bytes) {
    return Status::Error(StatusCode::kInvalidArgument,
                         "record %u: %" PRIu64 " pixel bytes, the frame buffer holds %zu (KESTREL_FW_SIM_FRAME_BYTES)",
                         index, header_.pixel_bytes, capacity);
  }
  uint8_t r[kRecordHeaderBytes];
  KESTREL_RETURN_IF_ERROR(ReadAt(offset, r, sizeof(r), "record header", index));
  FrameRecord out;
  out.index = index;
  out.offset = offset;
  out.timestamp_us = U64At(r + record_field::kTimestampUs);
  if (index > 0 && out.timestamp_us <= previous_timestamp_us_) {
    return StreamError("offset %" PRIu64 " (record %u, field timestamp_us): %" PRIu64
                       " is not after the previous record's %" PRIu64,
                       offset + record_field::kTimestampUs, index, out.timestamp_us, previous_timestamp_us_);
  }
  const uint32_t flags = U32At(r + record_field::kFlags);
  if ((flags & ~kFlagPose) != 0) {
    return StreamError("offset %" PRIu64 " (record %u, field flags): 0x%08x sets bits other than bit 0 (pose)",
                       offset + record_field::kFlags, index, flags);
  }
  const uint32_t pixel_bytes = U32At(r + record_field::kPixelBytes);
  if (pixel_bytes != header_.pixel_bytes) {
    return StreamError("offset %" PRIu64
                       " (record %u, field pixel_bytes): %u, the header's stride_bytes * height is %" PRIu64,
                       offset + record_field::kPixelBytes, index, pixel_bytes, header_.pixel_bytes);
  }
  out.has_pose = (flags & kFlagPose) != 0;
  if (out.has_pose) {
    double norm_squared = 0;
    for (int i = 0; i < 3; ++i) {
      out.position[i] = F64At(r + record_field::kPosition + 8 * i);
      if (!std::isfinite(out.position[i])) {
        return StreamError("offset %" PRIu64 " (record %u, field position[%d]): %g is not finite",
                           offset + record_field::kPosition + 8 * i, index, i, out.position[i]);
      }
    }
    for (int i = 0; i < 4; ++i) {
      out.orientation[i] = F64At(r + record_field::kOrientation + 8 * i);
      if (!std::isfinite(out.orientation[i])) {
        return StreamError("offset %" PRIu64 " (record %u, field orientation[%d]): %g is not finite",
                           offset + record_field::kOrientation + 8 * i, index, i, out.orientation[i]);
      }
      norm_squared += out.orientation[i] * out.orientation[i];
    }
    if (std::fabs(std::sqrt(norm_squared) - 1.0) > 1e-6) {
      return StreamError("offset %" PRIu64 " (record %u, field orientation): |q| = %.9f, a unit quaternion has 1",
                         offset + record_field::kOrientation, index, std::sqrt(norm_squared));
    }
  }
  KESTREL_RETURN_IF_ERROR(ReadAt(offset + header_.record_header_bytes, pixels, header_.pixel_bytes, "pixels", index));
  out.frame.pixels = pixels;
  out.frame.size_bytes = header_.pixel_bytes;
  out.frame.width = header_.width;
  out.frame.height = header_.height;
  out.frame.stride_bytes = static_cast<int32_t>(header_.stride_bytes);
  out.frame.format = header_.pixel_format;
  previous_timestamp_us_ = out.timestamp_us;
  ++next_;
  *record = out;
  return Status::Ok();
}

}  // namespace kestrel::fwsim
