// The model verifier behind Model::Load (docs/model-format.md, "What the verifier checks").
#ifndef KESTREL_SRC_MODEL_VERIFIER_H_
#define KESTREL_SRC_MODEL_VERIFIER_H_

#include <cstddef>
#include <cstdint>

#include "kestrel/model.h"

namespace kestrel {

// Verifies `size` bytes at `data` as a Kestrel model; on success *model points at its root.
Status VerifyModel(const uint8_t* data, size_t size, const LoadOptions& options, const fb::Model** model);

// CRC-32 of every buffer's data in buffer order (0 without buffers); `model` must have passed
// FlatBuffers' Verifier.
uint32_t WeightsCrc(const fb::Model& model);

// Where file_crc32 is stored in the verified bytes `data`, or nullptr when the file has none.
const uint8_t* FileCrcField(const uint8_t* data);

}  // namespace kestrel

#endif  // KESTREL_SRC_MODEL_VERIFIER_H_
