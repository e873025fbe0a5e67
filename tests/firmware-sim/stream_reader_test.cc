// The frame stream reader: what it reads back, and a clear error (offset and field) for every
// malformed header and record.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "firmware-sim/frame_stream_reader.h"
#include "fw_sim_test_support.h"

namespace kestrel::fwsim {
namespace {

using testing::ScratchDir;
using testing::StreamBytes;
using testing::StreamSpec;

std::vector<uint8_t> g_pixels(1 << 20);

// Opens `bytes` as a stream and reads every record; the first error, or ok.
Status ReadAll(const ScratchDir& dir, const std::vector<uint8_t>& bytes, std::vector<FrameRecord>* records = nullptr) {
  const std::string path = dir.File("stream.kstream");
  testing::WriteBytes(path, bytes);
  FrameStreamReader reader;
  KESTREL_RETURN_IF_ERROR(reader.Open(path.c_str()));
  while (!reader.done()) {
    FrameRecord record;
    KESTREL_RETURN_IF_ERROR(reader.Next(g_pixels.data(), g_pixels.size(), &record));
    if (records != nullptr) records->push_back(record);
  }
  return Status::Ok();
}

void ExpectError(const Status& status, const std::vector<std::string>& parts) {
  ASSERT_FALSE(status.ok());
  for (const std::string& part : parts) {
    EXPECT_NE(std::string(status.message()).find(part), std::string::npos)
        << "'" << part << "' not in: " << status.message();
  }
}

TEST(FrameStreamReader, ReadsWhatWasWritten) {
  ScratchDir dir;
  StreamSpec spec;
  spec.frames = 5;
  const std::vector<uint8_t> bytes = StreamBytes(spec);
  const std::string path = dir.File("s.kstream");
  testing::WriteBytes(path, bytes);
  FrameStreamReader reader;
  ASSERT_TRUE(reader.Open(path.c_str()).ok());
  const StreamHeader& h = reader.header();
  EXPECT_EQ(h.width, 40);
  EXPECT_EQ(h.height, 30);
  EXPECT_EQ(h.stride_bytes, 128u);
  EXPECT_EQ(h.frame_count, 5u);
  EXPECT_FALSE(h.frame_count_from_size);
  EXPECT_EQ(h.frame_rate_hz, 10.0);
  EXPECT_EQ(h.cx, 19.5);
  EXPECT_EQ(h.record_bytes, 72u + 128u * 30u);
  for (int i = 0; i < 5; ++i) {
    FrameRecord r;
    ASSERT_TRUE(reader.Next(g_pixels.data(), g_pixels.size(), &r).ok());
    EXPECT_EQ(r.index, uint32_t(i));
    EXPECT_EQ(r.timestamp_us, uint64_t(i) * 100000);
    EXPECT_TRUE(r.has_pose);
    double position[3], orientation[4];
    testing::TruthPose(i, position, orientation);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(r.position[k], position[k]);
    for (int k = 0; k < 4; ++k) EXPECT_EQ(r.orientation[k], orientation[k]);
    EXPECT_EQ(r.frame.width, 40);
    EXPECT_EQ(r.frame.stride_bytes, 128);
    EXPECT_EQ(r.frame.size_bytes, 128u * 30u);
    const size_t pixels_at = 96 + size_t(i) * h.record_bytes + 72;
    EXPECT_EQ(std::memcmp(r.frame.pixels, bytes.data() + pixels_at, 128 * 30), 0);
  }
  EXPECT_TRUE(reader.done());
}

TEST(FrameStreamReader, CountsTheRecordsOfAnUnfinishedStream) {
  ScratchDir dir;
  StreamSpec spec;
  spec.frame_count = 0;
  spec.frames = 3;
  std::vector<FrameRecord> records;
  ASSERT_TRUE(ReadAll(dir, StreamBytes(spec), &records).ok());
  EXPECT_EQ(records.size(), 3u);
}

TEST(FrameStreamReader, LaterVersionsMayAppendFields) {
  ScratchDir dir;
  StreamSpec spec;
  spec.header_bytes = 128;
  spec.record_header_bytes = 80;
  std::vector<FrameRecord> records;
  ASSERT_TRUE(ReadAll(dir, StreamBytes(spec), &records).ok());
  ASSERT_EQ(records.size(), size_t(spec.frames));
  EXPECT_EQ(records[1].offset, 128u + 80u + 128u * 30u);
}

TEST(FrameStreamReader, TruncatedHeaderNamesTheFieldItEndsIn) {
  ScratchDir dir;
  const std::vector<uint8_t> whole = StreamBytes(StreamSpec());
  for (size_t length = 0; length < 96; ++length) {
    const std::vector<uint8_t> cut(whole.begin(), whole.begin() + static_cast<std::ptrdiff_t>(length));
    ExpectError(ReadAll(dir, cut), {"truncated header", "offset " + std::to_string(length)});
  }
  ExpectError(ReadAll(dir, std::vector<uint8_t>(whole.begin(), whole.begin() + 30)), {"field stride_bytes"});
}

TEST(FrameStreamReader, HeaderFieldErrors) {
  ScratchDir dir;
  struct Case {
    size_t offset;
    uint32_t value;
    std::vector<std::string> message;
  };
  const Case cases[] = {
      {0, 0x4B535452, {"offset 0, field magic", "not a Kestrel frame stream"}},
      {8, 2, {"offset 8, field version: 2"}},
      {12, 95, {"offset 12, field header_bytes: 95"}},
      {16, 0, {"offset 16, field width: 0"}},
      {20, 40000, {"offset 20, field height: 40000"}},
      {24, 3, {"offset 24, field pixel_format: 3"}},
      {28, 119, {"offset 28, field stride_bytes: 119", "width * bytes per pixel = 120"}},
      {36, 71, {"offset 36, field record_header_bytes: 71"}},
      {84, 7, {"offset 84, field reserved"}},
  };
  for (const Case& c : cases) {
    std::vector<uint8_t> bytes = StreamBytes(StreamSpec());
    testing::SetU32(&bytes, c.offset, c.value);
    ExpectError(ReadAll(dir, bytes), c.message);
  }
  std::vector<uint8_t> bytes = StreamBytes(StreamSpec());
  testing::SetF64(&bytes, 40, -10);
  ExpectError(ReadAll(dir, bytes), {"offset 40, field frame_rate_hz: -10"});
  testing::SetF64(&bytes, 40, 10);
  testing::SetF64(&bytes, 56, 0);
  ExpectError(ReadAll(dir, bytes), {"offset 56, field fy"});
}

TEST(FrameStreamReader, ShortLastRecordNamesTheRecordAndOffset) {
  ScratchDir dir;
  StreamSpec spec;
  spec.frames = 4;
  const std::vector<uint8_t> whole = StreamBytes(spec);
  const size_t record = 72 + 128 * 30;
  std::vector<uint8_t> cut(whole.begin(), whole.end() - 100);
  ExpectError(ReadAll(dir, cut), {"offset " + std::to_string(whole.size() - 100), "record 3",
                                  std::to_string(record - 100) + " bytes into a record", "frame_count"});
  // An unfinished stream (count 0) with a partial last record is truncated too.
  testing::SetU32(&cut, 32, 0);
  ExpectError(ReadAll(dir, cut), {"record 3", "unfinished"});
  // Bytes after the declared records.
  std::vector<uint8_t> longer = whole;
  longer.push_back(0);
  ExpectError(ReadAll(dir, longer), {"offset " + std::to_string(whole.size()), "1 bytes follow"});
}

TEST(FrameStreamReader, RecordFieldErrors) {
  ScratchDir dir;
  const size_t record1 = 96 + 72 + 128 * 30;  // offset of record 1
  {
    std::vector<uint8_t> bytes = StreamBytes(StreamSpec());
    testing::SetU64(&bytes, record1, 0);
    ExpectError(ReadAll(dir, bytes),
                {"offset " + std::to_string(record1), "record 1, field timestamp_us", "is not after"});
  }
  {
    std::vector<uint8_t> bytes = StreamBytes(StreamSpec());
    testing::SetU32(&bytes, record1 + 8, 3);
    ExpectError(ReadAll(dir, bytes), {"offset " + std::to_string(record1 + 8), "record 1, field flags"});
  }
  {
    std::vector<uint8_t> bytes = StreamBytes(StreamSpec());
    testing::SetU32(&bytes, record1 + 12, 128 * 30 - 1);
    ExpectError(ReadAll(dir, bytes), {"offset " + std::to_string(record1 + 12), "record 1, field pixel_bytes): 3839"});
  }
  {
    std::vector<uint8_t> bytes = StreamBytes(StreamSpec());
    testing::SetF64(&bytes, record1 + 40, 0.5);
    ExpectError(ReadAll(dir, bytes), {"record 1, field orientation", "unit quaternion"});
  }
  {
    std::vector<uint8_t> bytes = StreamBytes(StreamSpec());
    testing::SetF64(&bytes, record1 + 24, std::nan(""));
    ExpectError(ReadAll(dir, bytes), {"offset " + std::to_string(record1 + 24), "field position[1]"});
  }
}

TEST(FrameStreamReader, FrameBufferTooSmall) {
  ScratchDir dir;
  const std::string path = dir.File("s.kstream");
  testing::WriteBytes(path, StreamBytes(StreamSpec()));
  FrameStreamReader reader;
  ASSERT_TRUE(reader.Open(path.c_str()).ok());
  FrameRecord record;
  ExpectError(reader.Next(g_pixels.data(), 100, &record), {"record 0", "KESTREL_FW_SIM_FRAME_BYTES"});
}

// frame_count * record_bytes can pass 2^64: 2^24 declared records of 2^40 bytes wrap to 0 bytes,
// which a 96-byte file (header only) used to match (found by fuzzing, tests/fuzz/corpus/frame_stream/).
TEST(FrameStreamReader, RecordCountTimesSizePast64BitsIsRefused) {
  ScratchDir dir;
  StreamSpec spec;
  spec.width = 100;
  spec.height = 16384;
  spec.pixel_format = 2;  // GRAY8
  spec.stride_bytes = uint32_t((uint64_t{1} << 40) - (uint64_t{1} << 31)) / 16384;
  spec.record_header_bytes = uint32_t{1} << 31;
  spec.frame_count = int64_t{1} << 24;
  spec.frames = 0;
  const std::vector<uint8_t> bytes = StreamBytes(spec);
  ASSERT_EQ(bytes.size(), 96u);
  ExpectError(ReadAll(dir, bytes), {"offset 96", "record 0", "frame_count (offset 32) says 16777216 records"});
}

// The in-memory reader gives what the file reader gives.
TEST(FrameStreamReader, OpenBytesReadsLikeOpen) {
  ScratchDir dir;
  StreamSpec spec;
  spec.frames = 3;
  const std::vector<uint8_t> bytes = StreamBytes(spec);
  std::vector<FrameRecord> from_file;
  ASSERT_TRUE(ReadAll(dir, bytes, &from_file).ok());
  FrameStreamReader reader;
  ASSERT_TRUE(reader.OpenBytes(bytes.data(), bytes.size()).ok());
  std::vector<uint8_t> pixels(reader.header().pixel_bytes);
  for (const FrameRecord& expected : from_file) {
    FrameRecord record;
    ASSERT_TRUE(reader.Next(pixels.data(), pixels.size(), &record).ok());
    EXPECT_EQ(record.offset, expected.offset);
    EXPECT_EQ(record.timestamp_us, expected.timestamp_us);
    EXPECT_EQ(record.orientation[3], expected.orientation[3]);
  }
  EXPECT_TRUE(reader.done());
  const std::vector<uint8_t> cut(bytes.begin(), bytes.end() - 1);
  ExpectError(reader.OpenBytes(cut.data(), cut.size()), {"record 2", "frame_count"});
}

TEST(FrameStreamReader, MissingFile) {
  FrameStreamReader reader;
  ExpectError(reader.Open("/nonexistent/stream.kstream"), {"cannot open"});
}

}  // namespace
}  // namespace kestrel::fwsim
