// Fault injection for firmware-sim (docs/firmware-sim.md, "Fault injection"): the faults an
// onboard computer meets, made reproducible by a seed.
//   bitflip-weights: a single bit of the model's weight bytes flips (a memory or flash fault).
//   truncate-frame:  the camera driver hands over a frame shorter than its header says, or with a
//                    row stride shorter than a row.
//   drop-frame:      a frame never arrives (its timestamp is missing from the sequence).
//   stale-state:     the LSTM state and the sliding window's features in the arena turn to
//                    random bytes between two frames.
#ifndef KESTREL_FIRMWARE_SIM_FAULT_INJECTOR_H_
#define KESTREL_FIRMWARE_SIM_FAULT_INJECTOR_H_

#include <cstddef>
#include <cstdint>
#include <random>

#include "kestrel/model.h"
#include "kestrel/preprocess.h"
#include "kestrel/session.h"

namespace kestrel::fwsim {

enum class FaultKind : uint8_t { kNone, kBitflipWeights, kTruncateFrame, kDropFrame, kStaleState };

const char* FaultKindName(FaultKind kind);  // "none", "bitflip-weights", ...
// false for an unknown name.
bool ParseFaultKind(const char* name, FaultKind* kind);

// A bit of the model file: byte offset from the start of the file, bit 0..7.
struct BitLocation {
  uint64_t byte = 0;
  int bit = 0;
};

class FaultInjector {
 public:
  FaultInjector(FaultKind kind, double rate, uint64_t seed) : kind_(kind), rate_(rate), random_(seed) {}

  FaultKind kind() const { return kind_; }
  double rate() const { return rate_; }

  // Whether the fault hits the coming frame: true with probability rate().
  bool Strikes();
  // Uniform in [0, n), n > 0 (rejection sampling: no modulo bias, the same on every platform).
  uint64_t Below(uint64_t n);

  // Picks a bit uniformly among the bytes of the model's weight buffers and flips it in
  // `model_bytes`, the memory `model` views (a model without weights: nothing, bit 0 of byte 0
  // is returned unflipped).
  BitLocation FlipWeightBit(const Model& model, uint8_t* model_bytes);
  // Damages the frame's description: fewer bytes than its size and stride need (a truncated
  // transfer) or a stride shorter than a row. Returns which: "truncated-frame" or "short-stride".
  const char* DamageFrame(Frame* frame);
  // Overwrites the LSTM state tensors and the sliding window's feature ring with random bytes;
  // returns how many bytes.
  size_t CorruptState(const Model& model, const Session& session);

 private:
  FaultKind kind_;
  double rate_;
  std::mt19937_64 random_;  // specified bit for bit by the standard: same faults on every platform
};

// Total bytes of the model's weight buffers' data.
uint64_t WeightBytes(const Model& model);

}  // namespace kestrel::fwsim

#endif  // KESTREL_FIRMWARE_SIM_FAULT_INJECTOR_H_
