#include "firmware-sim/bitflip_trials.h"

#include <time.h>

#include <cinttypes>
#include <cstdio>
#include <cstring>

#include "firmware-sim/fault_injector.h"
#include "firmware-sim/heap_counter.h"
#include "firmware-sim/simulator.h"
#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "kestrel/session.h"

namespace kestrel::fwsim {
namespace {

double NowSeconds() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) / 1e9;
}

// The fixed input every loaded flip is run on.
alignas(16) int8_t g_input[1 << 20];

bool InValue(const Model& model, uint64_t byte) {
  for (const fb::Buffer* buffer : *model.fb().buffers()) {
    if (buffer->data() == nullptr) continue;
    const uint64_t begin = static_cast<uint64_t>(buffer->data()->data() - model.data());
    if (byte >= begin && byte < begin + buffer->data()->size()) return true;
  }
  return false;
}

// One pose of `model` on g_input in the static arena; false if it does not fit there.
bool RunOnce(const Model& model, size_t input_bytes, Pose* pose) {
  const SessionOptions options;
  MemoryReport need;
  if (!Session::Measure(model, options, Arena(), ArenaCapacity(), &need).ok()) return false;
  if (need.arena_bytes > ArenaCapacity()) return false;
  Session session;
  if (!session.Init(model, options, Arena(), need.arena_bytes).ok()) return false;
  return session.PushInput(g_input, input_bytes, pose).ok();
}

}  // namespace

BitflipReport RunBitflipTrials(const BitflipOptions& options) {
  BitflipReport report;
  const double start = NowSeconds();
  size_t size = 0;
  report.status = ReadModelFile(options.model_path, &size);
  if (!report.status.ok()) return report;
  uint8_t* bytes = ModelBuffer();
  Model pristine;
  report.status = pristine.Load(bytes, size);
  if (!report.status.ok()) return report;
  report.coverage = pristine.integrity_coverage();

  // The weights region and its value bytes, from the pristine model's buffers.
  uint64_t begin = size, end = 0;
  for (const fb::Buffer* buffer : *pristine.fb().buffers()) {
    if (buffer->data() == nullptr || buffer->data()->size() == 0) continue;
    const uint64_t b = static_cast<uint64_t>(buffer->data()->data() - pristine.data());
    if (b < begin) begin = b;
    if (b + buffer->data()->size() > end) end = b + buffer->data()->size();
    report.value_bytes += buffer->data()->size();
  }
  if (options.region == FlipRegion::kFile || end <= begin) {
    begin = 0;
    end = size;
  }
  report.region_begin = begin;
  report.region_end = end;

  const size_t input_bytes = TensorBytes(pristine.tensor(pristine.input_tensor()));
  if (input_bytes > sizeof(g_input)) {
    report.status = Status::Error(StatusCode::kInvalidArgument, "bit-flip trials: input of %zu bytes, at most %zu",
                                  input_bytes, sizeof(g_input));
    return report;
  }
  FaultInjector random(FaultKind::kBitflipWeights, 1.0, options.seed);
  for (size_t i = 0; i < input_bytes; ++i) g_input[i] = static_cast<int8_t>(random.Below(256) - 128);
  Pose expected;
  if (!RunOnce(pristine, input_bytes, &expected)) {
    report.status = Status::Error(StatusCode::kArenaTooSmall,
                                  "bit-flip trials: the pristine model does not run in "
                                  "the static arena (KESTREL_FW_SIM_ARENA_BYTES)");
    return report;
  }

  double last_progress = start;
  StartCountingAllocations();
  const int64_t trials = options.every_bit ? static_cast<int64_t>((end - begin) * 8) : options.trials;
  for (int64_t t = 0; t < trials; ++t) {
    const uint64_t bit = begin * 8 + (options.every_bit ? static_cast<uint64_t>(t) : random.Below((end - begin) * 8));
    const uint64_t byte = bit / 8;
    const uint8_t mask = static_cast<uint8_t>(1u << (bit % 8));
    FlipOutcomes& outcomes = InValue(pristine, byte) ? report.in_values : report.outside_values;
    ++outcomes.flips;
    bytes[byte] ^= mask;
    Model flipped;
    const Status loaded = flipped.Load(bytes, size);
    if (loaded.code() == StatusCode::kCorruptWeights || loaded.code() == StatusCode::kCorruptModel) {
      ++outcomes.detected_by_crc;
    } else if (!loaded.ok()) {
      ++outcomes.rejected_by_verifier;
    } else {
      Pose pose;
      const bool same =
          RunOnce(flipped, input_bytes, &pose) && std::memcmp(pose.raw, expected.raw, sizeof(pose.raw)) == 0;
      ++(same ? outcomes.loaded_same_output : outcomes.loaded_different_output);
      if (!same) {
        std::fprintf(stderr,
                     "kestrel-fw-sim: silent corruption: bit %d of byte %" PRIu64 " loads and changes the pose\n",
                     static_cast<int>(bit % 8), byte);
      }
    }
    bytes[byte] ^= mask;
    ++report.trials;
    if (options.progress && NowSeconds() - last_progress > 5.0) {
      last_progress = NowSeconds();
      std::fprintf(stderr, "kestrel-fw-sim: bit-flip trials %" PRId64 "/%" PRId64 "\n", t + 1, trials);
    }
  }
  StopCountingAllocations();
  report.heap_allocations = CountedAllocations();
  report.seconds = NowSeconds() - start;
  return report;
}

}  // namespace kestrel::fwsim
