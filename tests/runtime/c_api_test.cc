// The C API (kestrel/kestrel.h): the same poses as the C++ Session, in memory the caller sizes by
// asking, with status codes and messages for every misuse, and no heap.
#include "kestrel/kestrel.h"

#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <vector>

#include "firmware-sim/heap_counter.h"
#include "model_test_support.h"

namespace kestrel {
namespace {

using model_file::AlignedBytes;
using model_file::RandomModelHead;
using RawPose = std::array<int32_t, 7>;

kestrel_frame CFrame(const Frame& frame) {
  kestrel_frame c = {};
  c.pixels = frame.pixels;
  c.size_bytes = frame.size_bytes;
  c.width = frame.width;
  c.height = frame.height;
  c.stride_bytes = frame.stride_bytes;
  c.format = static_cast<int32_t>(frame.format);
  for (int i = 0; i < 2; ++i) {
    c.chroma[i] = kestrel_plane{frame.chroma[i].data, frame.chroma[i].size_bytes, frame.chroma[i].stride_bytes};
  }
  c.yuv_encoding = static_cast<int32_t>(frame.encoding);
  return c;
}

// A model loaded through the C API over aligned bytes.
struct CModel {
  AlignedBytes bytes;
  AlignedBytes memory{kestrel_model_object_size()};
  kestrel_model* model = nullptr;
  explicit CModel(const std::vector<uint8_t>& serialized) : bytes(serialized) {
    kestrel_status status;
    EXPECT_EQ(kestrel_model_load(memory.data(), memory.size(), bytes.data(), bytes.size(), &model, &status), KESTREL_OK)
        << status.message;
  }
};

// A session through the C API in a buffer of exactly the size it asks for; the buffer is also
// the measuring scratch.
struct CSession {
  AlignedBytes buffer;
  kestrel_session* session = nullptr;
  CSession(const kestrel_model* model, const kestrel_session_options* options) {
    AlignedBytes scratch(kestrel_session_scratch_size(model));
    size_t need = 0;
    kestrel_status status;
    EXPECT_EQ(kestrel_session_get_buffer_size(model, options, scratch.data(), scratch.size(), &need, &status),
              KESTREL_OK)
        << status.message;
    EXPECT_GE(need, scratch.size());
    buffer = AlignedBytes(need);
    EXPECT_EQ(kestrel_session_init(model, options, buffer.data(), buffer.size(), &session, &status), KESTREL_OK)
        << status.message;
  }
};

RawPose Raw(const int32_t* raw) {
  RawPose result;
  std::copy(raw, raw + 7, result.begin());
  return result;
}

TEST(CApi, PosesEqualTheCppSession) {
  for (const RandomModelHead head : {RandomModelHead::kLstm, RandomModelHead::kFullyConnected}) {
    for (const HeadMode mode : {HeadMode::kSlidingWindow, HeadMode::kCarriedState}) {
      const std::vector<uint8_t> serialized = testing::SmallModel(head);
      const testing::LoadedModel cpp_model(serialized);
      SessionOptions cpp_options;
      cpp_options.head_mode = mode;
      testing::TestSession cpp(cpp_model.model, cpp_options);

      const CModel c_model(serialized);
      kestrel_session_options options = kestrel_session_default_options();
      options.head_mode = mode == HeadMode::kCarriedState ? KESTREL_HEAD_CARRIED_STATE : KESTREL_HEAD_SLIDING_WINDOW;
      CSession c(c_model.model, &options);
      ASSERT_NE(c.session, nullptr);

      const auto frames = testing::RandomFrames(6, 5);
      for (size_t k = 0; k < frames.size(); ++k) {
        if (k == 4) {  // a reset in the middle
          cpp.session.Reset();
          kestrel_session_reset(c.session);
        }
        Pose expected;
        const int64_t timestamp = 1000 + 33333 * int64_t(k);
        ASSERT_TRUE(cpp.session.Push(frames[k].frame, timestamp, &expected).ok());
        const kestrel_frame frame = CFrame(frames[k].frame);
        kestrel_pose pose;
        kestrel_status status;
        ASSERT_EQ(kestrel_session_push(c.session, &frame, timestamp, &pose, &status), KESTREL_OK) << status.message;
        EXPECT_EQ(pose.timestamp_us, timestamp);
        EXPECT_EQ(pose.reset_counter, k >= 4 ? 1u : 0u);
        EXPECT_EQ(pose.covariance_known, 0);
        EXPECT_EQ(status.code, KESTREL_OK);
        EXPECT_STREQ(status.message, "");
        EXPECT_EQ(Raw(pose.raw), Raw(expected.raw)) << "frame " << k;
        EXPECT_EQ(0, std::memcmp(pose.position, expected.position, sizeof(pose.position)));
        EXPECT_EQ(0, std::memcmp(pose.orientation, expected.orientation, sizeof(pose.orientation)));
      }
    }
  }
}

TEST(CApi, YuvFramesAndTheCovariancePassThrough) {
  const PoseVariances v = testing::TestVariances();
  const std::vector<uint8_t> serialized =
      testing::WithPoseCovariance(testing::SmallModel(RandomModelHead::kFullyConnected), v);
  const testing::LoadedModel cpp_model(serialized);
  testing::TestSession cpp(cpp_model.model, SessionOptions());
  const CModel c_model(serialized);
  CSession c(c_model.model, nullptr);
  ASSERT_NE(c.session, nullptr);
  // An NV12 frame, 40x30 with padded strides, in BT.709 full range.
  std::vector<uint8_t> luma(44 * 30), chroma(42 * 15);
  for (size_t i = 0; i < luma.size(); ++i) luma[i] = uint8_t(i * 7);
  for (size_t i = 0; i < chroma.size(); ++i) chroma[i] = uint8_t(100 + i % 57);
  Frame nv12{luma.data(), luma.size(), 40, 30, 44, PixelFormat::kNv12};
  nv12.chroma[0] = Plane{chroma.data(), chroma.size(), 42};
  nv12.encoding = YuvEncoding::kBt709Full;
  Pose expected;
  ASSERT_TRUE(cpp.session.Push(nv12, 99, &expected).ok());
  const kestrel_frame frame = CFrame(nv12);
  kestrel_pose pose;
  kestrel_status status;
  ASSERT_EQ(kestrel_session_push(c.session, &frame, 99, &pose, &status), KESTREL_OK) << status.message;
  EXPECT_EQ(Raw(pose.raw), Raw(expected.raw));
  EXPECT_EQ(pose.covariance_known, 1);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(pose.position_variance[i], v.position[i]);
    EXPECT_EQ(pose.orientation_variance[i], v.orientation[i]);
  }
  kestrel_frame bad = frame;
  bad.chroma[0].size_bytes = 10;
  EXPECT_EQ(kestrel_session_push(c.session, &bad, 99, &pose, &status), KESTREL_INVALID_ARGUMENT);
  EXPECT_NE(std::string(status.message).find("chroma[0]"), std::string::npos) << status.message;
  bad = frame;
  bad.yuv_encoding = 4;
  EXPECT_EQ(kestrel_session_push(c.session, &bad, 99, &pose, &status), KESTREL_INVALID_ARGUMENT);
  EXPECT_NE(std::string(status.message).find("unknown YUV encoding"), std::string::npos) << status.message;
  bad = frame;
  bad.format = 8;
  EXPECT_EQ(kestrel_session_push(c.session, &bad, 99, &pose, &status), KESTREL_INVALID_ARGUMENT);
  EXPECT_NE(std::string(status.message).find("unknown pixel format"), std::string::npos) << status.message;
}

TEST(CApi, InputShapeAndNullOptionsAreTheDefaults) {
  const CModel c_model(testing::SmallModel(RandomModelHead::kLstm));
  int32_t width = 0, height = 0, channels = 0;
  kestrel_model_input_shape(c_model.model, &width, &height, &channels);
  EXPECT_EQ(width, 16);
  EXPECT_EQ(height, 16);
  EXPECT_EQ(channels, 3);
  AlignedBytes scratch(kestrel_session_scratch_size(c_model.model));
  const kestrel_session_options defaults = kestrel_session_default_options();
  size_t with_defaults = 0, with_null = 0;
  EXPECT_EQ(kestrel_session_get_buffer_size(c_model.model, &defaults, scratch.data(), scratch.size(), &with_defaults,
                                            nullptr),
            KESTREL_OK);
  EXPECT_EQ(
      kestrel_session_get_buffer_size(c_model.model, nullptr, scratch.data(), scratch.size(), &with_null, nullptr),
      KESTREL_OK);
  EXPECT_EQ(with_defaults, with_null);
  EXPECT_EQ(kestrel_model_reverify(c_model.model, nullptr), KESTREL_OK);
}

TEST(CApi, ModelErrorsHaveCodesAndMessages) {
  const std::vector<uint8_t> serialized = testing::SmallModel(RandomModelHead::kFullyConnected);
  AlignedBytes bytes(serialized);
  AlignedBytes memory(kestrel_model_object_size() + KESTREL_ALIGNMENT);
  kestrel_model* model = reinterpret_cast<kestrel_model*>(&memory);  // any non-null value: must be reset
  kestrel_status status;

  EXPECT_EQ(kestrel_model_load(nullptr, 0, bytes.data(), bytes.size(), &model, &status), KESTREL_INVALID_ARGUMENT);
  EXPECT_EQ(model, nullptr);
  EXPECT_EQ(status.code, KESTREL_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(status.message, "null"), nullptr) << status.message;

  EXPECT_EQ(kestrel_model_load(memory.data() + 1, memory.size() - 1, bytes.data(), bytes.size(), &model, &status),
            KESTREL_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(status.message, "aligned"), nullptr) << status.message;

  EXPECT_EQ(
      kestrel_model_load(memory.data(), kestrel_model_object_size() - 1, bytes.data(), bytes.size(), &model, &status),
      KESTREL_BUFFER_TOO_SMALL);
  EXPECT_NE(std::strstr(status.message, "needs"), nullptr) << status.message;

  EXPECT_EQ(kestrel_model_load(memory.data(), memory.size(), bytes.data(), bytes.size() / 2, &model, &status),
            KESTREL_INVALID_MODEL);
  EXPECT_EQ(model, nullptr);
  EXPECT_STRNE(status.message, "");

  // A flipped weight bit: the CRC catches it at load, and in reverify after a good load.
  ASSERT_EQ(kestrel_model_load(memory.data(), memory.size(), bytes.data(), bytes.size(), &model, nullptr), KESTREL_OK);
  const size_t weight = bytes.size() / 2;
  bytes.data()[weight] ^= 1;
  const kestrel_status_code reverified = kestrel_model_reverify(model, &status);
  EXPECT_TRUE(reverified == KESTREL_CORRUPT_WEIGHTS || reverified == KESTREL_INVALID_MODEL) << status.message;
  EXPECT_EQ(kestrel_model_load(nullptr, 0, nullptr, 0, nullptr, nullptr), KESTREL_INVALID_ARGUMENT);
}

TEST(CApi, SessionErrorsHaveCodesAndMessages) {
  const CModel c_model(testing::SmallModel(RandomModelHead::kLstm));
  AlignedBytes scratch(kestrel_session_scratch_size(c_model.model));
  size_t need = 0;
  kestrel_status status;
  EXPECT_EQ(kestrel_session_get_buffer_size(c_model.model, nullptr, scratch.data(), scratch.size() - 1, &need, &status),
            KESTREL_BUFFER_TOO_SMALL);
  EXPECT_EQ(need, 0u);
  ASSERT_EQ(kestrel_session_get_buffer_size(c_model.model, nullptr, scratch.data(), scratch.size(), &need, &status),
            KESTREL_OK);

  AlignedBytes buffer(need);
  kestrel_session* session = nullptr;
  EXPECT_EQ(kestrel_session_init(c_model.model, nullptr, buffer.data(), need - 1, &session, &status),
            KESTREL_BUFFER_TOO_SMALL);
  EXPECT_EQ(session, nullptr);
  EXPECT_STRNE(status.message, "");
  EXPECT_EQ(kestrel_session_init(c_model.model, nullptr, buffer.data(), 8, &session, &status),
            KESTREL_BUFFER_TOO_SMALL);
  EXPECT_EQ(kestrel_session_init(c_model.model, nullptr, nullptr, need, &session, &status), KESTREL_INVALID_ARGUMENT);

  kestrel_session_options options = kestrel_session_default_options();
  options.head_mode = 7;
  EXPECT_EQ(kestrel_session_init(c_model.model, &options, buffer.data(), need, &session, &status),
            KESTREL_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(status.message, "head mode"), nullptr) << status.message;
  options = kestrel_session_default_options();
  options.kernels = 99;
  EXPECT_NE(kestrel_session_init(c_model.model, &options, buffer.data(), need, &session, &status), KESTREL_OK);
  EXPECT_STRNE(status.message, "");

  ASSERT_EQ(kestrel_session_init(c_model.model, nullptr, buffer.data(), need, &session, &status), KESTREL_OK);
  std::vector<uint8_t> pixels(30);
  kestrel_frame frame = CFrame(Frame{pixels.data(), pixels.size(), 4, 4, 12, PixelFormat::kRgb888});
  kestrel_pose pose;
  EXPECT_EQ(kestrel_session_push(session, &frame, 0, &pose, &status), KESTREL_INVALID_ARGUMENT);  // 30 < 48 bytes
  EXPECT_STRNE(status.message, "");
  frame.format = 9;
  frame.size_bytes = 48;
  pixels.resize(48);
  frame.pixels = pixels.data();
  EXPECT_EQ(kestrel_session_push(session, &frame, 0, &pose, &status), KESTREL_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(status.message, "pixel format"), nullptr) << status.message;
  EXPECT_EQ(kestrel_session_push(session, nullptr, 0, &pose, &status), KESTREL_INVALID_ARGUMENT);
}

TEST(CApi, StatusCodeNames) {
  EXPECT_STREQ(kestrel_status_code_name(KESTREL_OK), "ok");
  EXPECT_STREQ(kestrel_status_code_name(KESTREL_INVALID_ARGUMENT), "invalid argument");
  EXPECT_STREQ(kestrel_status_code_name(KESTREL_INVALID_MODEL), "invalid model");
  EXPECT_STREQ(kestrel_status_code_name(KESTREL_CORRUPT_WEIGHTS), "corrupt weights");
  EXPECT_STREQ(kestrel_status_code_name(KESTREL_UNSUPPORTED), "unsupported");
  EXPECT_STREQ(kestrel_status_code_name(KESTREL_BUFFER_TOO_SMALL), "buffer too small");
  EXPECT_STREQ(kestrel_status_code_name(KESTREL_INTERNAL), "internal");
  EXPECT_STREQ(kestrel_status_code_name(KESTREL_CORRUPT_MODEL), "corrupt model");
  EXPECT_STREQ(kestrel_status_code_name(static_cast<kestrel_status_code>(8)), "unknown");  // in the enum's range
}

TEST(CApi, NoHeap) {
  const std::vector<uint8_t> serialized = testing::SmallModel(RandomModelHead::kLstm);
  const AlignedBytes bytes(serialized);
  const auto frames = testing::RandomFrames(10, 3);
  AlignedBytes model_memory(kestrel_model_object_size());
  AlignedBytes buffer(1 << 20);
  kestrel_model* model = nullptr;
  kestrel_session* session = nullptr;
  size_t need = 0;
  kestrel_status status;
  kestrel_pose pose;

  fwsim::StartCountingAllocations();
  const kestrel_status_code loaded =
      kestrel_model_load(model_memory.data(), model_memory.size(), bytes.data(), bytes.size(), &model, &status);
  const kestrel_status_code measured =
      kestrel_session_get_buffer_size(model, nullptr, buffer.data(), buffer.size(), &need, &status);
  const kestrel_status_code initialised = kestrel_session_init(model, nullptr, buffer.data(), need, &session, &status);
  int pushed = 0;
  for (const auto& f : frames) {
    const kestrel_frame frame = CFrame(f.frame);
    pushed += kestrel_session_push(session, &frame, 0, &pose, &status) == KESTREL_OK;
  }
  fwsim::StopCountingAllocations();

  EXPECT_EQ(loaded, KESTREL_OK);
  EXPECT_EQ(measured, KESTREL_OK);
  EXPECT_EQ(initialised, KESTREL_OK);
  EXPECT_EQ(pushed, 10);
  EXPECT_EQ(fwsim::CountedAllocations(), 0);
}

}  // namespace
}  // namespace kestrel
