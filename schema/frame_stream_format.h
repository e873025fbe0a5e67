// The raw frame stream (.kstream), version 1: the constants of docs/frame-stream.md, which
// describes the layout field by field. The one definition for the writer
// (tools/synth/frame_stream.h) and the reader (firmware-sim/frame_stream_reader.h); it includes
// nothing but <cstdint>, so that firmware-sim, which links only the runtime, may use it.
#ifndef KESTREL_SCHEMA_FRAME_STREAM_FORMAT_H_
#define KESTREL_SCHEMA_FRAME_STREAM_FORMAT_H_

#include <cstdint>

namespace kestrel::frame_stream {

inline constexpr uint8_t kMagic[8] = {'K', 'S', 'T', 'R', 'E', 'A', 'M', '\0'};
inline constexpr uint32_t kVersion = 1;
// Version 1's sizes, the least a reader accepts: a file may declare larger header_bytes and
// record_header_bytes (fields appended by later writers), and a reader uses those as written.
inline constexpr uint32_t kHeaderBytes = 96;
inline constexpr uint32_t kRecordHeaderBytes = 72;
inline constexpr uint32_t kFlagPose = 1u;  // record flags bit 0: the pose fields hold the ground truth

// Byte offsets of the header's fields, all little-endian (u32, f64; the magic is 8 bytes).
namespace header_field {
inline constexpr uint32_t kMagic = 0;
inline constexpr uint32_t kVersion = 8;
inline constexpr uint32_t kHeaderBytes = 12;
inline constexpr uint32_t kWidth = 16;
inline constexpr uint32_t kHeight = 20;
inline constexpr uint32_t kPixelFormat = 24;
inline constexpr uint32_t kStrideBytes = 28;
inline constexpr uint32_t kFrameCount = 32;  // written last: 0 in an unfinished stream
inline constexpr uint32_t kRecordHeaderBytes = 36;
inline constexpr uint32_t kFrameRateHz = 40;
inline constexpr uint32_t kIntrinsics = 48;  // fx, fy, cx, cy
inline constexpr uint32_t kReserved = 80;    // zero up to kHeaderBytes
}  // namespace header_field

// Byte offsets of a record's fields; its pixels start at the header's record_header_bytes.
namespace record_field {
inline constexpr uint32_t kTimestampUs = 0;  // u64
inline constexpr uint32_t kFlags = 8;
inline constexpr uint32_t kPixelBytes = 12;
inline constexpr uint32_t kPosition = 16;     // f64[3]
inline constexpr uint32_t kOrientation = 40;  // f64[4], (w, x, y, z)
}  // namespace record_field

}  // namespace kestrel::frame_stream

#endif  // KESTREL_SCHEMA_FRAME_STREAM_FORMAT_H_
