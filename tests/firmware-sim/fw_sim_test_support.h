// Test support for firmware-sim: a frame-stream writer of the tests' own (independent of
// tools/synth, so the broken streams can be made field by field and the tests also build
// without OpenCV), small generated models, and a runner for the kestrel-fw-sim executable.
#ifndef KESTREL_TESTS_FIRMWARE_SIM_FW_SIM_TEST_SUPPORT_H_
#define KESTREL_TESTS_FIRMWARE_SIM_FW_SIM_TEST_SUPPORT_H_

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/command.h"
#include "trainer/model_file/model_file.h"
#include "trainer/model_file/random_model.h"

namespace kestrel::fwsim::testing {

using test_support::CommandResult;
using test_support::ScratchDir;

// The fields of a version 1 stream (docs/frame-stream.md), each settable to a wrong value.
struct StreamSpec {
  char magic[8] = {'K', 'S', 'T', 'R', 'E', 'A', 'M', '\0'};
  uint32_t version = 1;
  uint32_t header_bytes = 96;
  uint32_t width = 40;
  uint32_t height = 30;
  uint32_t pixel_format = 0;  // RGB888
  uint32_t stride_bytes = 128;
  int64_t frame_count = -1;  // -1: the number of frames written
  uint32_t record_header_bytes = 72;
  double frame_rate_hz = 10;
  double intrinsics[4] = {40, 40, 19.5, 14.5};
  int frames = 12;
  bool with_pose = true;
  uint32_t seed = 1;
};

inline void PutU32(std::vector<uint8_t>* out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<uint8_t>(v >> (8 * i)));
}
inline void PutU64(std::vector<uint8_t>* out, uint64_t v) {
  for (int i = 0; i < 8; ++i) out->push_back(static_cast<uint8_t>(v >> (8 * i)));
}
inline void PutF64(std::vector<uint8_t>* out, double v) {
  uint64_t bits;
  std::memcpy(&bits, &v, sizeof(bits));
  PutU64(out, bits);
}
inline void SetU32(std::vector<uint8_t>* bytes, size_t offset, uint32_t v) {
  for (int i = 0; i < 4; ++i) (*bytes)[offset + i] = static_cast<uint8_t>(v >> (8 * i));
}
inline void SetU64(std::vector<uint8_t>* bytes, size_t offset, uint64_t v) {
  for (int i = 0; i < 8; ++i) (*bytes)[offset + i] = static_cast<uint8_t>(v >> (8 * i));
}
inline void SetF64(std::vector<uint8_t>* bytes, size_t offset, double v) {
  uint64_t bits;
  std::memcpy(&bits, &v, sizeof(bits));
  SetU64(bytes, offset, bits);
}

// Ground truth of frame i: a slow orbit (any unit quaternion with w >= 0 will do).
inline void TruthPose(int i, double position[3], double orientation[4]) {
  const double a = 0.05 * i;
  position[0] = 10 * std::cos(a);
  position[1] = 10 * std::sin(a);
  position[2] = -30;
  orientation[0] = std::cos(a / 2);
  orientation[1] = 0;
  orientation[2] = 0;
  orientation[3] = std::sin(a / 2);
}

// Header, then `frames` records: timestamps i / rate, random pixels (zero row padding).
inline std::vector<uint8_t> StreamBytes(const StreamSpec& s) {
  std::vector<uint8_t> out(s.magic, s.magic + 8);
  PutU32(&out, s.version);
  PutU32(&out, s.header_bytes);
  PutU32(&out, s.width);
  PutU32(&out, s.height);
  PutU32(&out, s.pixel_format);
  PutU32(&out, s.stride_bytes);
  PutU32(&out, static_cast<uint32_t>(s.frame_count >= 0 ? s.frame_count : s.frames));
  PutU32(&out, s.record_header_bytes);
  PutF64(&out, s.frame_rate_hz);
  for (const double k : s.intrinsics) PutF64(&out, k);
  out.resize(s.header_bytes >= 96 ? s.header_bytes : 96, 0);
  std::mt19937 random(s.seed);
  const uint32_t bpp = s.pixel_format == 2 ? 1 : 3;
  for (int i = 0; i < s.frames; ++i) {
    PutU64(&out, static_cast<uint64_t>(std::llround(i * 1e6 / s.frame_rate_hz)));
    PutU32(&out, s.with_pose ? 1u : 0u);
    PutU32(&out, s.stride_bytes * s.height);
    double position[3] = {0, 0, 0}, orientation[4] = {0, 0, 0, 0};
    if (s.with_pose) TruthPose(i, position, orientation);
    for (const double v : position) PutF64(&out, v);
    for (const double v : orientation) PutF64(&out, v);
    out.resize(out.size() + (s.record_header_bytes - 72), 0);
    for (uint32_t r = 0; r < s.height; ++r) {
      for (uint32_t b = 0; b < s.stride_bytes; ++b) {
        out.push_back(b < s.width * bpp ? static_cast<uint8_t>(random()) : 0);
      }
    }
  }
  return out;
}

inline void WriteBytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good()) << path;
}

// A small model (tiny backbone) written to `path`; returns its bytes.
inline std::vector<uint8_t> WriteTinyModel(const std::string& path, model_file::RandomModelHead head, int input = 32,
                                           int sequence_length = 4) {
  model_file::RandomModelOptions options;
  options.arch = model_file::RandomModelArch::kTiny;
  options.head = head;
  options.input_size = input;
  options.width = 0.5;
  options.seed = 5;
  options.fc_units = 32;
  options.lstm_units = 16;
  options.sequence_length = head == model_file::RandomModelHead::kLstm ? sequence_length : 1;
  options.progress = false;
  const std::vector<uint8_t> bytes = model_file::GenerateRandomModel(options);
  model_file::WriteFileAtomically(path, bytes);
  return bytes;
}

// Runs kestrel-fw-sim (under the cross-compiling emulator, if any) with `args`.
inline CommandResult RunFwSim(const ScratchDir& dir, const std::string& args) {
  return test_support::RunCommand(dir,
                                  std::string(KESTREL_FW_SIM_EMULATOR) + " " + KESTREL_FW_SIM_EXECUTABLE + " " + args);
}

// The CSV kestrel-fw-sim writes, as rows of named columns.
inline std::vector<std::map<std::string, std::string>> ReadCsv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::vector<std::string> names;
  std::vector<std::map<std::string, std::string>> rows;
  auto split = [](const std::string& text) {
    std::vector<std::string> fields;
    std::stringstream s(text);
    std::string field;
    while (std::getline(s, field, ',')) fields.push_back(field);
    if (!text.empty() && text.back() == ',') fields.push_back("");
    return fields;
  };
  if (!std::getline(in, line)) return rows;
  names = split(line);
  while (std::getline(in, line)) {
    const std::vector<std::string> fields = split(line);
    EXPECT_EQ(fields.size(), names.size()) << line;
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < names.size() && i < fields.size(); ++i) row[names[i]] = fields[i];
    rows.push_back(row);
  }
  return rows;
}

// The raw pose of a CSV row ("" for rows without a pose).
inline std::string RawPose(const std::map<std::string, std::string>& row) {
  std::string raw;
  for (const char* k : {"raw_x", "raw_y", "raw_z", "raw_qw", "raw_qx", "raw_qy", "raw_qz"}) raw += row.at(k) + ";";
  return raw;
}

}  // namespace kestrel::fwsim::testing

#endif  // KESTREL_TESTS_FIRMWARE_SIM_FW_SIM_TEST_SUPPORT_H_
