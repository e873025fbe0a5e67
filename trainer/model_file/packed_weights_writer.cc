#include "trainer/model_file/packed_weights_writer.h"

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "kestrel/kernels/packed_layout.h"

namespace kestrel::model_file {

void AttachPackedWeights(fb::ModelT& model, int tensor) {
  const std::string where = "AttachPackedWeights: tensor " + std::to_string(tensor);
  if (tensor < 0 || tensor >= static_cast<int>(model.tensors.size()))
    throw std::invalid_argument(where + " out of range");
  fb::TensorT& t = *model.tensors[static_cast<size_t>(tensor)];
  const std::vector<int32_t>& shape = t.shape;
  kernels::WeightShape weight_shape;
  if (shape.size() == 4) {
    weight_shape = {shape[0], shape[1], shape[2], shape[3]};
  } else if (shape.size() == 2) {
    weight_shape = {shape[0], 1, 1, shape[1]};
  } else {
    throw std::invalid_argument(where + " '" + t.name + "': needs rank 4 (OHWI) or 2 ([O, K]), has rank " +
                                std::to_string(shape.size()));
  }
  kernels::PackedLayout layout;
  if (t.type != fb::ElementType::INT8 || t.buffer == 0 || t.buffer >= model.buffers.size() ||
      !kernels::PackedLayoutOf(weight_shape, &layout)) {
    throw std::invalid_argument(where + " '" + t.name + "': needs int8 constant weights with a buffer");
  }
  const std::vector<uint8_t>& canonical = model.buffers[t.buffer]->data;
  const size_t elements = size_t(weight_shape.out_channels) * size_t(weight_shape.kernel_h) *
                          size_t(weight_shape.kernel_w) * size_t(weight_shape.in_channels);
  if (canonical.size() != elements) {
    throw std::invalid_argument(where + " '" + t.name + "': buffer holds " + std::to_string(canonical.size()) +
                                " bytes, the shape " + std::to_string(elements));
  }
  auto packed = std::make_unique<fb::BufferT>();
  packed->data.resize(static_cast<size_t>(layout.total_bytes));
  kernels::PackWeights(reinterpret_cast<const int8_t*>(canonical.data()), weight_shape, packed->data.data());
  model.buffers.push_back(std::move(packed));
  t.packing = fb::WeightPacking::BLOCKED_16X4;
  t.packed_buffer = static_cast<uint32_t>(model.buffers.size() - 1);
}

}  // namespace kestrel::model_file
