// Kestrel from C++: loads a model file, runs camera frames through one session, prints the poses.
//
//   kestrel_example_cpp MODEL [FRAMES]                  synthetic 320x240 gradient frames (default 5)
//   kestrel_example_cpp MODEL FRAMES RGB WIDTH HEIGHT   a raw RGB888 image file, FRAMES times
//
// Everything the runtime uses is memory this program owns, sized by asking the runtime.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <vector>

#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/session.h"

namespace {

// Zeroed memory aligned as the runtime requires (model bytes and arena).
struct AlignedBuffer {
  explicit AlignedBuffer(size_t bytes) : size(bytes), storage(bytes + kestrel::MemoryPlan::kAlignment) {}
  uint8_t* data() {
    const auto address = reinterpret_cast<uintptr_t>(storage.data());
    const uintptr_t alignment = kestrel::MemoryPlan::kAlignment;
    return storage.data() + ((alignment - address % alignment) % alignment);
  }
  size_t size;
  std::vector<uint8_t> storage;
};

std::vector<uint8_t> ReadFile(const char* path) {
  std::ifstream file(path, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>());
}

// A diagonal colour gradient that shifts with the frame number.
void Gradient(std::vector<uint8_t>& pixels, int32_t width, int32_t height, int frame) {
  for (int32_t y = 0; y < height; ++y) {
    for (int32_t x = 0; x < width; ++x) {
      uint8_t* p = &pixels[(size_t(y) * size_t(width) + size_t(x)) * 3];
      p[0] = uint8_t((x + 4 * frame) * 255 / (width + 4 * frame));
      p[1] = uint8_t(y * 255 / height);
      p[2] = uint8_t(((x + y) / 2 + 8 * frame) & 0xFF);
    }
  }
}

int Fail(const char* what, const kestrel::Status& status) {
  std::fprintf(stderr, "%s: %s: %s\n", what, kestrel::StatusCodeName(status.code()), status.message());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2 && argc != 3 && argc != 6) {
    std::fprintf(stderr, "usage: %s MODEL [FRAMES [RGB_FILE WIDTH HEIGHT]]\n", argv[0]);
    return 2;
  }
  const int frames = argc > 2 ? std::atoi(argv[2]) : 5;
  const std::vector<uint8_t> file = ReadFile(argv[1]);
  if (file.empty()) {
    std::fprintf(stderr, "cannot read %s\n", argv[1]);
    return 1;
  }
  // The model is a view of its bytes: they stay alive, aligned and unchanged while it is used.
  AlignedBuffer model_bytes(file.size());
  std::copy(file.begin(), file.end(), model_bytes.data());
  kestrel::Model model;
  kestrel::Status status = model.Load(model_bytes.data(), model_bytes.size);
  if (!status.ok()) return Fail(argv[1], status);

  // Ask, then provide: the planner's bookkeeping as scratch, then the arena it measured.
  const kestrel::SessionOptions options;
  AlignedBuffer scratch(kestrel::MemoryPlan::BookkeepingBytes(model));
  kestrel::MemoryReport need;
  status = kestrel::Session::Measure(model, options, scratch.data(), scratch.size, &need);
  if (!status.ok()) return Fail("measure", status);
  AlignedBuffer arena(need.arena_bytes);
  kestrel::Session session;
  status = session.Init(model, options, arena.data(), arena.size);
  if (!status.ok()) return Fail("session", status);
  const kestrel::InputTransform input = kestrel::ModelInputTransform(model);
  std::printf("model %s: %zu bytes, input %dx%dx%d, arena %zu bytes, kernels %s\n", argv[1], file.size(),
              int(input.width), int(input.height), kestrel::OutputChannels(input), need.arena_bytes,
              session.kernel_table().name);

  kestrel::Frame frame;
  frame.width = argc == 6 ? std::atoi(argv[4]) : 320;
  frame.height = argc == 6 ? std::atoi(argv[5]) : 240;
  frame.stride_bytes = frame.width * 3;
  frame.format = kestrel::PixelFormat::kRgb888;
  std::vector<uint8_t> pixels =
      argc == 6 ? ReadFile(argv[3]) : std::vector<uint8_t>(size_t(frame.width) * frame.height * 3);
  frame.pixels = pixels.data();
  frame.size_bytes = pixels.size();

  for (int k = 0; k < frames; ++k) {
    if (argc != 6) Gradient(pixels, frame.width, frame.height, k);
    kestrel::Pose pose;
    status = session.Push(frame, int64_t{k} * 33333, &pose);  // capture time, us (30 frames per second)
    if (!status.ok()) return Fail("push", status);
    std::printf("frame %d at %lld us: position %.4f %.4f %.4f m, orientation (w x y z) %.5f %.5f %.5f %.5f\n", k,
                static_cast<long long>(pose.timestamp_us), pose.position[0], pose.position[1], pose.position[2],
                pose.orientation[0], pose.orientation[1], pose.orientation[2], pose.orientation[3]);
  }
  return 0;
}
