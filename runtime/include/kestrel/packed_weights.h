// Packed weight copies inside a model file (schema: Tensor.packing, Tensor.packed_buffer): the
// verifier's check and the interpreter's lookup. The layout itself is
// kestrel/kernels/packed_layout.h.
#ifndef KESTREL_PACKED_WEIGHTS_H_
#define KESTREL_PACKED_WEIGHTS_H_

#include <cstdint>

#include "kestrel/kernels/packed_layout.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "kestrel/status.h"

namespace kestrel {

// The filter shape of an OHWI tensor (rank 4) or of an FC / LSTM matrix [O, K] (rank 2, as
// O x 1 x 1 x K); false for any other rank or a dimension outside [1, INT32_MAX].
bool PackedWeightShape(const fb::Tensor& tensor, kernels::WeightShape* shape);

// The semantic verifier's check of tensor `tensor_index`'s packed copy. Call it after FlatBuffers'
// Verifier accepted the model and after the tensor's own checks (its canonical buffer holds its
// int8 elements). Ok for a tensor with packing NONE and packed_buffer 0, and for a packing this
// runtime does not know (newer files: the copy is ignored and the reference kernel runs).
// BLOCKED_16X4 needs an int8 constant of rank 4 or 2 and a packed_buffer index in range whose data
// is exactly kernels::PackWeights of the canonical values (CheckPackedWeights; no allocation).
// Errors are kInvalidModel and name the tensor and the field.
// kLayoutOnly skips the byte comparison (the size, the channel sums' range and every other check
// remain, so the kernels never read outside the copy nor overflow their int32 arithmetic): like
// the weights CRC it checks the weights' integrity, and tools
// that load without the CRC check (LoadOptions::check_weights_crc) skip it with the CRC.
enum class PackedWeightsCheck : uint8_t { kLayoutAndContent, kLayoutOnly };
Status VerifyPackedWeights(const fb::Model& model, int32_t tensor_index,
                           PackedWeightsCheck check = PackedWeightsCheck::kLayoutAndContent);

// The packed BLOCKED_16X4 bytes of a verified tensor, nullptr when it has none: what the
// interpreter passes as ConvFilter::packed / FullyConnectedParams::packed_weights.
const uint8_t* PackedWeights(const fb::Model& model, int32_t tensor_index);

}  // namespace kestrel

#endif  // KESTREL_PACKED_WEIGHTS_H_
