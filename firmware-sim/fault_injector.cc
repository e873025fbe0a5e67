#include "firmware-sim/fault_injector.h"

#include <cstring>

#include "kestrel/schema/kestrel_model_generated.h"

namespace kestrel::fwsim {
namespace {

struct KindName {
  FaultKind kind;
  const char* name;
};
constexpr KindName kKindNames[] = {
    {FaultKind::kNone, "none"},
    {FaultKind::kBitflipWeights, "bitflip-weights"},
    {FaultKind::kTruncateFrame, "truncate-frame"},
    {FaultKind::kDropFrame, "drop-frame"},
    {FaultKind::kStaleState, "stale-state"},
};

}  // namespace

const char* FaultKindName(FaultKind kind) {
  for (const KindName& k : kKindNames) {
    if (k.kind == kind) return k.name;
  }
  return "unknown";
}

bool ParseFaultKind(const char* name, FaultKind* kind) {
  for (const KindName& k : kKindNames) {
    if (std::strcmp(k.name, name) == 0) {
      *kind = k.kind;
      return true;
    }
  }
  return false;
}

uint64_t WeightBytes(const Model& model) {
  uint64_t total = 0;
  for (const fb::Buffer* buffer : *model.fb().buffers()) {
    if (buffer->data() != nullptr) total += buffer->data()->size();
  }
  return total;
}

bool FaultInjector::Strikes() {
  // 53 random bits as a double in [0, 1).
  const double u = static_cast<double>(random_() >> 11) * 0x1.0p-53;
  return u < rate_;
}

uint64_t FaultInjector::Below(uint64_t n) {
  // Reject the top partial block of 2^64 mod n values.
  const uint64_t limit = UINT64_MAX - UINT64_MAX % n;
  uint64_t r;
  do {
    r = random_();
  } while (r >= limit);
  return r % n;
}

BitLocation FaultInjector::FlipWeightBit(const Model& model, uint8_t* model_bytes) {
  BitLocation location;
  const uint64_t weight_bytes = WeightBytes(model);
  if (weight_bytes == 0) return location;
  uint64_t pick = Below(weight_bytes * 8);
  for (const fb::Buffer* buffer : *model.fb().buffers()) {
    if (buffer->data() == nullptr) continue;
    const uint64_t bits = uint64_t{buffer->data()->size()} * 8;
    if (pick < bits) {
      location.byte = static_cast<uint64_t>(buffer->data()->data() - model.data()) + pick / 8;
      location.bit = static_cast<int>(pick % 8);
      break;
    }
    pick -= bits;
  }
  model_bytes[location.byte] ^= static_cast<uint8_t>(1u << location.bit);
  return location;
}

const char* FaultInjector::DamageFrame(Frame* frame) {
  const uint64_t row_bytes = uint64_t(frame->width) * uint64_t(BytesPerPixel(frame->format));
  if (Below(2) == 0) {
    const uint64_t needed = uint64_t(frame->stride_bytes) * uint64_t(frame->height - 1) + row_bytes;
    frame->size_bytes = static_cast<size_t>(Below(needed));
    return "truncated-frame";
  }
  frame->stride_bytes = static_cast<int32_t>(Below(row_bytes));
  return "short-stride";
}

size_t FaultInjector::CorruptState(const Model& model, const Session& session) {
  size_t bytes = 0;
  auto scramble = [&](uint8_t* data, size_t size) {
    for (size_t i = 0; i < size; ++i) data[i] = static_cast<uint8_t>(random_());
    bytes += size;
  };
  for (int32_t i = 0; i < model.tensor_count(); ++i) {
    uint8_t* data = session.plan().tensor_data(i);
    if (model.tensor(i).is_state() && data != nullptr) scramble(data, TensorBytes(model.tensor(i)));
  }
  if (session.window_length() > 0) {
    scramble(session.plan().window_data(),
             size_t(session.window_length()) * TensorBytes(model.tensor(model.feature_tensor())));
  }
  return bytes;
}

}  // namespace kestrel::fwsim
