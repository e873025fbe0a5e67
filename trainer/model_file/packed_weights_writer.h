// Host side of the packed weight copies (schema: Tensor.packing, Tensor.packed_buffer): adds the
// BLOCKED_16X4 copy of a weight tensor to a model being written, with the runtime's own packing
// function, so the file holds exactly what the runtime's verifier (kestrel/packed_weights.h)
// will recompute and compare.
#ifndef KESTREL_TRAINER_MODEL_FILE_PACKED_WEIGHTS_WRITER_H_
#define KESTREL_TRAINER_MODEL_FILE_PACKED_WEIGHTS_WRITER_H_

#include "kestrel/schema/kestrel_model_generated.h"

namespace kestrel::model_file {

// Appends a buffer with kernels::PackWeights of constant tensor `tensor` (int8, a conv filter
// OHWI or an FC / LSTM matrix [O, K]) to model.buffers and points the tensor at it
// (packing = BLOCKED_16X4, packed_buffer = the new index). A tensor packed before gets a fresh
// copy (the old buffer stays unused). Throws std::invalid_argument when the tensor is not such a
// constant or its buffer does not hold its elements.
void AttachPackedWeights(fb::ModelT& model, int tensor);

}  // namespace kestrel::model_file

#endif  // KESTREL_TRAINER_MODEL_FILE_PACKED_WEIGHTS_WRITER_H_
