// Small generated models, loaded models and sessions for the runtime's model, planner and
// session tests (the models come from the test-model generator, trainer/model_file/random_model.h).
#ifndef KESTREL_TESTS_RUNTIME_MODEL_TEST_SUPPORT_H_
#define KESTREL_TESTS_RUNTIME_MODEL_TEST_SUPPORT_H_

#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "kestrel/model.h"
#include "kestrel/preprocess.h"
#include "kestrel/session.h"
#include "trainer/model_file/model_builder.h"
#include "trainer/model_file/model_file.h"
#include "trainer/model_file/random_model.h"

namespace kestrel::testing {

// The tiny architecture at input 16, half width: every operator kind in ~20 KB.
inline model_file::RandomModelOptions SmallModelOptions(model_file::RandomModelHead head, uint32_t seed = 7) {
  model_file::RandomModelOptions options;
  options.arch = model_file::RandomModelArch::kTiny;
  options.head = head;
  options.input_size = 16;
  options.width = 0.5;
  options.seed = seed;
  options.fc_units = 16;
  options.lstm_units = 4;
  options.sequence_length = 3;
  options.progress = false;
  return options;
}

inline std::vector<uint8_t> SmallModel(model_file::RandomModelHead head, uint32_t seed = 7) {
  return model_file::GenerateRandomModel(SmallModelOptions(head, seed));
}

// `bytes` with a PoseCovariance of these variances (measured on `frames` held-out frames).
inline std::vector<uint8_t> WithPoseCovariance(const std::vector<uint8_t>& bytes, const PoseVariances& variances) {
  std::unique_ptr<fb::ModelT> model(fb::GetModel(bytes.data())->UnPack());
  auto covariance = std::make_unique<fb::PoseCovarianceT>();
  covariance->position_variance.assign(variances.position, variances.position + 3);
  covariance->orientation_variance.assign(variances.orientation, variances.orientation + 3);
  covariance->held_out_frames = variances.held_out_frames;
  model->pose_covariance = std::move(covariance);
  return model_file::Serialize(*model);
}

// Test variances: position 0.04, 0.09, 0.16 m^2; orientation 0.001, 0.002, 0.003 rad^2.
inline PoseVariances TestVariances() {
  PoseVariances v;
  v.known = true;
  const float position[3] = {0.04f, 0.09f, 0.16f}, orientation[3] = {0.001f, 0.002f, 0.003f};
  for (int i = 0; i < 3; ++i) v.position[i] = position[i], v.orientation[i] = orientation[i];
  v.held_out_frames = 120;
  return v;
}

// Model bytes in aligned memory with a Model loaded over them.
struct LoadedModel {
  model_file::AlignedBytes bytes;
  Model model;
  explicit LoadedModel(const std::vector<uint8_t>& serialized) : bytes(serialized) {
    const Status status = model.Load(bytes.data(), bytes.size());
    EXPECT_TRUE(status.ok()) << status.message();
  }
};

// A session over `model` with an arena of exactly the size it asks for.
struct TestSession {
  model_file::AlignedBytes arena;
  Session session;
  TestSession(const Model& model, const SessionOptions& options) {
    model_file::AlignedBytes scratch(MemoryPlan::BookkeepingBytes(model));
    MemoryReport report;
    const Status measured = Session::Measure(model, options, scratch.data(), scratch.size(), &report);
    EXPECT_TRUE(measured.ok()) << measured.message();
    arena = model_file::AlignedBytes(report.arena_bytes);
    const Status status = session.Init(model, options, arena.data(), arena.size());
    EXPECT_TRUE(status.ok()) << status.message();
  }
};

// A random RGB frame of any size (the session resizes it).
struct TestFrame {
  std::vector<uint8_t> pixels;
  Frame frame;
  TestFrame(int width, int height, std::mt19937& rng) : pixels(size_t(width) * height * 3) {
    std::uniform_int_distribution<int> byte(0, 255);
    for (auto& p : pixels) p = static_cast<uint8_t>(byte(rng));
    frame.pixels = pixels.data();
    frame.size_bytes = pixels.size();
    frame.width = width;
    frame.height = height;
    frame.stride_bytes = width * 3;
    frame.format = PixelFormat::kRgb888;
  }
  TestFrame(const TestFrame&) = delete;
  TestFrame(TestFrame&& other) noexcept : pixels(std::move(other.pixels)), frame(other.frame) {
    frame.pixels = pixels.data();
  }
};

inline std::vector<TestFrame> RandomFrames(int count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<TestFrame> frames;
  frames.reserve(size_t(count));
  for (int i = 0; i < count; ++i) frames.emplace_back(40, 30, rng);
  return frames;
}

}  // namespace kestrel::testing

#endif  // KESTREL_TESTS_RUNTIME_MODEL_TEST_SUPPORT_H_
