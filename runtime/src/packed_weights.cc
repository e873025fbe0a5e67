#include "kestrel/packed_weights.h"

#include <cinttypes>
#include <cstdint>

namespace kestrel {
namespace {

const char* TensorName(const fb::Tensor& tensor) { return tensor.name() != nullptr ? tensor.name()->c_str() : ""; }

const flatbuffers::Vector<uint8_t>* BufferData(const fb::Model& model, uint32_t index) {
  if (model.buffers() == nullptr || index >= model.buffers()->size()) return nullptr;
  return model.buffers()->Get(index)->data();
}

}  // namespace

bool PackedWeightShape(const fb::Tensor& tensor, kernels::WeightShape* shape) {
  const auto* dims = tensor.shape();
  if (dims == nullptr || (dims->size() != 4 && dims->size() != 2)) return false;
  for (const int32_t d : *dims) {
    if (d < 1) return false;
  }
  if (dims->size() == 4) {
    *shape = kernels::WeightShape{dims->Get(0), dims->Get(1), dims->Get(2), dims->Get(3)};
  } else {
    *shape = kernels::WeightShape{dims->Get(0), 1, 1, dims->Get(1)};
  }
  return true;
}

Status VerifyPackedWeights(const fb::Model& model, int32_t tensor_index, PackedWeightsCheck check) {
  const fb::Tensor& tensor = *model.tensors()->Get(static_cast<uint32_t>(tensor_index));
  const fb::WeightPacking packing = tensor.packing();
  if (packing == fb::WeightPacking::NONE) {
    if (tensor.packed_buffer() == 0) return Status::Ok();
    return Status::Error(StatusCode::kInvalidModel,
                         "tensor %" PRId32 " '%s': packed_buffer %" PRIu32 " is set but packing is NONE", tensor_index,
                         TensorName(tensor), tensor.packed_buffer());
  }
  if (packing != fb::WeightPacking::BLOCKED_16X4) return Status::Ok();  // a newer layout: ignored

  kernels::WeightShape shape;
  if (tensor.type() != fb::ElementType::INT8 || tensor.buffer() == 0 || !PackedWeightShape(tensor, &shape)) {
    return Status::Error(StatusCode::kInvalidModel,
                         "tensor %" PRId32
                         " '%s': packing BLOCKED_16X4 needs constant int8 weights of rank 4 (OHWI) or 2",
                         tensor_index, TensorName(tensor));
  }
  const flatbuffers::Vector<uint8_t>* canonical = BufferData(model, tensor.buffer());
  const flatbuffers::Vector<uint8_t>* packed = BufferData(model, tensor.packed_buffer());
  if (tensor.packed_buffer() == 0 || packed == nullptr) {
    return Status::Error(StatusCode::kInvalidModel,
                         "tensor %" PRId32 " '%s': packed_buffer %" PRIu32 " is not a buffer with data", tensor_index,
                         TensorName(tensor), tensor.packed_buffer());
  }
  const int64_t elements = int64_t{shape.out_channels} * shape.kernel_h * shape.kernel_w * shape.in_channels;
  if (canonical == nullptr || static_cast<int64_t>(canonical->size()) != elements) {
    return Status::Error(StatusCode::kInvalidModel,
                         "tensor %" PRId32 " '%s': buffer %" PRIu32 " does not hold its %lld weights", tensor_index,
                         TensorName(tensor), tensor.buffer(), static_cast<long long>(elements));
  }
  if (check == PackedWeightsCheck::kLayoutOnly) {
    kernels::PackedLayout layout;
    if (!kernels::PackedLayoutOf(shape, &layout) || static_cast<uint64_t>(layout.total_bytes) != packed->size()) {
      return Status::Error(StatusCode::kInvalidModel,
                           "tensor %" PRId32 " '%s': packed_buffer %" PRIu32 " holds %" PRIu32
                           " bytes, not the BLOCKED_16X4 layout of its weights",
                           tensor_index, TensorName(tensor), tensor.packed_buffer(), packed->size());
    }
    // The kernels fold the zero point in as (z + d) * sum[o] in int32, exact only for a sum that
    // K int8 weights can give (conv_driver.h): a copy taken from another buffer must not
    // overflow it.
    const int64_t depth = int64_t{shape.kernel_h} * shape.kernel_w * shape.in_channels;
    const uint8_t* sums = packed->data() + layout.sums_offset;
    for (int64_t channel = 0; channel < layout.blocks * kernels::kPackedBlockChannels; ++channel) {
      const uint8_t* at = sums + 4 * channel;
      const int32_t sum =
          static_cast<int32_t>(uint32_t{at[0]} | uint32_t{at[1]} << 8 | uint32_t{at[2]} << 16 | uint32_t{at[3]} << 24);
      const int64_t most = channel < shape.out_channels ? 128 * depth : 0;
      if (sum < -most || sum > most) {
        return Status::Error(StatusCode::kInvalidModel,
                             "tensor %" PRId32 " '%s': packed_buffer %" PRIu32 ": channel sum %lld is %" PRId32
                             ", outside the +-%lld its %lld int8 weights can give",
                             tensor_index, TensorName(tensor), tensor.packed_buffer(), static_cast<long long>(channel),
                             sum, static_cast<long long>(most), static_cast<long long>(depth));
      }
    }
    return Status::Ok();
  }
  const Status match = kernels::CheckPackedWeights(reinterpret_cast<const int8_t*>(canonical->data()), shape,
                                                   packed->data(), packed->size());
  if (!match.ok()) {
    return Status::Error(StatusCode::kInvalidModel, "tensor %" PRId32 " '%s': packed_buffer %" PRIu32 ": %s",
                         tensor_index, TensorName(tensor), tensor.packed_buffer(), match.message());
  }
  return Status::Ok();
}

const uint8_t* PackedWeights(const fb::Model& model, int32_t tensor_index) {
  const fb::Tensor& tensor = *model.tensors()->Get(static_cast<uint32_t>(tensor_index));
  if (tensor.packing() != fb::WeightPacking::BLOCKED_16X4 || tensor.packed_buffer() == 0) return nullptr;
  const flatbuffers::Vector<uint8_t>* packed = BufferData(model, tensor.packed_buffer());
  return packed != nullptr ? packed->data() : nullptr;
}

}  // namespace kestrel
