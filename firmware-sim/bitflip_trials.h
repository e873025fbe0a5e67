// The bit-flip experiment (docs/firmware-sim.md, "Bit-flip detection rate"): random single-bit
// flips of a model file in memory (or every bit of a region in turn), each followed by a load as
// the runtime does it. A flip is either detected by a CRC (the file's or the weights':
// kCorruptModel, kCorruptWeights), rejected by the rest of the verifier, or loads; a flip that loads is run on a fixed
// random input and its pose compared, bit for bit, with the pristine model's. Flips are counted apart by where they
// land: in a weight value (a byte of a buffer's data) or elsewhere (in the weights region: the padding and FlatBuffer
// framing between buffers).
#ifndef KESTREL_FIRMWARE_SIM_BITFLIP_TRIALS_H_
#define KESTREL_FIRMWARE_SIM_BITFLIP_TRIALS_H_

#include <cstdint>

#include "kestrel/model.h"
#include "kestrel/status.h"

namespace kestrel::fwsim {

enum class FlipRegion : uint8_t {
  kWeights,  // from the first byte of the first weight buffer to the last byte of the last
  kFile,     // the whole file
};

struct BitflipOptions {
  const char* model_path = nullptr;
  int64_t trials = 1000;
  bool every_bit = false;  // flip each bit of the region once, in order, instead of `trials` random ones
  uint64_t seed = 1;
  FlipRegion region = FlipRegion::kWeights;
  bool progress = false;
};

// Outcomes of the flips that landed in one kind of byte.
struct FlipOutcomes {
  int64_t flips = 0;
  int64_t detected_by_crc = 0;
  int64_t rejected_by_verifier = 0;
  int64_t loaded_same_output = 0;
  int64_t loaded_different_output = 0;  // silent corruption: loads and changes the pose
};

struct BitflipReport {
  Status status;                                                 // setup: the model file and the pristine model
  IntegrityCoverage coverage = IntegrityCoverage::kWeightsOnly;  // what the pristine model's CRCs cover
  int64_t trials = 0;
  uint64_t region_begin = 0, region_end = 0;  // byte offsets in the file
  uint64_t value_bytes = 0;                   // bytes of weight values in the region
  FlipOutcomes in_values;
  FlipOutcomes outside_values;
  int64_t heap_allocations = 0;
  double seconds = 0;
};

BitflipReport RunBitflipTrials(const BitflipOptions& options);

}  // namespace kestrel::fwsim

#endif  // KESTREL_FIRMWARE_SIM_BITFLIP_TRIALS_H_
