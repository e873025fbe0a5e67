#include "trainer/model_file/model_builder.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "kestrel/crc32.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/requantize.h"
#include "trainer/model_file/model_file.h"
#include "trainer/model_file/packed_weights_writer.h"

namespace kestrel::model_file {
namespace {

fb::QuantizationT PerTensor(float scale, int32_t zero_point) {
  fb::QuantizationT q;
  q.scale = {scale};
  q.zero_point = {zero_point};
  q.channel_axis = -1;
  return q;
}

fb::RequantizationT ToRequantization(const std::vector<QuantizedMultiplier>& pairs) {
  fb::RequantizationT r;
  for (const QuantizedMultiplier& p : pairs) {
    r.multiplier.push_back(p.multiplier);
    r.shift.push_back(p.shift);
  }
  return r;
}

std::unique_ptr<fb::RequantizationT> MakeRequantization(const std::vector<QuantizedMultiplier>& pairs) {
  return std::make_unique<fb::RequantizationT>(ToRequantization(pairs));
}

// factor * scales[c] for every c (one pair if there is one scale).
std::vector<QuantizedMultiplier> QuantizeAll(double factor, const std::vector<float>& scales, size_t count) {
  std::vector<QuantizedMultiplier> pairs;
  for (size_t c = 0; c < count; ++c) {
    pairs.push_back(QuantizeMultiplier(factor * static_cast<double>(scales.size() == 1 ? scales[0] : scales.at(c))));
  }
  return pairs;
}

}  // namespace

QuantizedMultiplier QuantizeMultiplier(double real_multiplier) {
  if (!(real_multiplier > 0.0) || !std::isfinite(real_multiplier)) {
    throw std::invalid_argument("requantization: real multiplier " + std::to_string(real_multiplier) +
                                " is not a positive finite number");
  }
  int exponent = 0;
  const double fraction = std::frexp(real_multiplier, &exponent);  // [0.5, 1)
  int64_t multiplier = std::llround(fraction * 2147483648.0);      // [2^30, 2^31]
  if (multiplier == (int64_t{1} << 31)) {
    multiplier /= 2;
    ++exponent;
  }
  if (exponent < kernels::kMinRequantShift || exponent > kernels::kMaxRequantShift) {
    throw std::invalid_argument("requantization: real multiplier " + std::to_string(real_multiplier) + " needs shift " +
                                std::to_string(exponent) + ", outside [-31, 31]");
  }
  return {static_cast<int32_t>(multiplier), exponent};
}

uint32_t WeightsCrc(const fb::ModelT& model) {
  uint32_t crc = 0;
  for (const auto& buffer : model.buffers) {
    if (buffer && !buffer->data.empty()) crc = Crc32(buffer->data.data(), buffer->data.size(), crc);
  }
  return crc;
}

std::vector<uint8_t> Serialize(const fb::ModelT& model) {
  flatbuffers::FlatBufferBuilder fbb(1 << 20);
  fb::FinishModelBuffer(fbb, fb::Model::Pack(fbb, &model));
  std::vector<uint8_t> bytes(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize());
  if (model.file_crc32.has_value()) {
    const uint8_t* field =
        flatbuffers::GetRoot<flatbuffers::Table>(bytes.data())->GetAddressOf(fb::Model::VT_FILE_CRC32);
    const size_t offset = static_cast<size_t>(field - bytes.data());
    const uint32_t crc = FileCrc32(bytes.data(), bytes.size(), offset);
    for (int i = 0; i < 4; ++i) bytes[offset + size_t(i)] = static_cast<uint8_t>(crc >> (8 * i));  // little endian
  }
  return bytes;
}

ModelBuilder::ModelBuilder(const ModelBuilderOptions& options) : options_(options) {
  // Every file this builder writes is checked whole (format 3 requires it).
  model_.format_version = Model::kFileCrcFormatVersion;
  model_.file_crc32 = 0;                                      // sealed by Serialize
  model_.buffers.push_back(std::make_unique<fb::BufferT>());  // buffers[0]: no data
  model_.input_tensor = model_.feature_tensor = model_.output_tensor = -1;
}

void ModelBuilder::CheckTensorIndex(int index) const {
  if (index < 0 || index >= tensor_count()) {
    throw std::invalid_argument("model builder: tensor index " + std::to_string(index) + " out of range");
  }
}

const fb::TensorT& ModelBuilder::tensor(int index) const {
  CheckTensorIndex(index);
  return *model_.tensors[static_cast<size_t>(index)];
}

int ModelBuilder::tensor_count() const { return static_cast<int>(model_.tensors.size()); }

int ModelBuilder::AddTensor(const std::string& name, fb::ElementType type, const std::vector<int32_t>& shape) {
  auto t = std::make_unique<fb::TensorT>();
  t->name = name;
  t->type = type;
  t->shape = shape;
  model_.tensors.push_back(std::move(t));
  return tensor_count() - 1;
}

int ModelBuilder::AddActivation(const std::string& name, fb::ElementType type, const std::vector<int32_t>& shape,
                                float scale, int32_t zero_point) {
  const int index = AddTensor(name, type, shape);
  model_.tensors.back()->quantization = std::make_unique<fb::QuantizationT>(PerTensor(scale, zero_point));
  return index;
}

int ModelBuilder::AddPoseTensor(const std::string& name) {
  return AddTensor(name, fb::ElementType::INT32, {1, kernels::kPoseOutputSize});
}

int ModelBuilder::AddState(const std::string& name, fb::ElementType type, const std::vector<int32_t>& shape,
                           float scale, int32_t zero_point) {
  const int index = AddActivation(name, type, shape, scale, zero_point);
  model_.tensors.back()->is_state = true;
  return index;
}

int ModelBuilder::AddWeights(const std::string& name, const std::vector<int32_t>& shape,
                             const std::vector<int8_t>& values, const std::vector<float>& scales) {
  if (shape.empty() || (scales.size() != 1 && scales.size() != static_cast<size_t>(shape[0]))) {
    throw std::invalid_argument("model builder: weights '" + name + "' need one scale or one per row");
  }
  const int index = AddTensor(name, fb::ElementType::INT8, shape);
  fb::TensorT& t = *model_.tensors.back();
  t.quantization = std::make_unique<fb::QuantizationT>();
  t.quantization->scale = scales;
  t.quantization->zero_point.assign(scales.size(), 0);
  t.quantization->channel_axis = scales.size() == 1 ? -1 : 0;
  auto buffer = std::make_unique<fb::BufferT>();
  buffer->data.assign(reinterpret_cast<const uint8_t*>(values.data()),
                      reinterpret_cast<const uint8_t*>(values.data()) + values.size());
  model_.buffers.push_back(std::move(buffer));
  t.buffer = static_cast<uint32_t>(model_.buffers.size() - 1);
  return index;
}

int ModelBuilder::AddBias(const std::string& name, const std::vector<int32_t>& values, int input, int weights) {
  const float input_scale = scale(input);
  const std::vector<float>& weight_scales = tensor(weights).quantization->scale;
  const int index = AddTensor(name, fb::ElementType::INT32, {static_cast<int32_t>(values.size())});
  fb::TensorT& t = *model_.tensors.back();
  t.quantization = std::make_unique<fb::QuantizationT>();
  for (const float s : weight_scales) t.quantization->scale.push_back(static_cast<float>(double(input_scale) * s));
  t.quantization->zero_point.assign(weight_scales.size(), 0);
  t.quantization->channel_axis = weight_scales.size() == 1 ? -1 : 0;
  auto buffer = std::make_unique<fb::BufferT>();
  buffer->data.resize(values.size() * sizeof(int32_t));
  for (size_t i = 0; i < values.size(); ++i) {
    const uint32_t v = static_cast<uint32_t>(values[i]);
    for (int b = 0; b < 4; ++b) buffer->data[i * 4 + size_t(b)] = static_cast<uint8_t>(v >> (8 * b));  // little endian
  }
  model_.buffers.push_back(std::move(buffer));
  t.buffer = static_cast<uint32_t>(model_.buffers.size() - 1);
  return index;
}

fb::OperatorT& ModelBuilder::AddOperator(Stage stage, const std::string& name, std::vector<int32_t> inputs,
                                         int output) {
  for (const int32_t i : inputs) CheckTensorIndex(i);
  CheckTensorIndex(output);
  auto op = std::make_unique<fb::OperatorT>();
  op->name = name;
  op->inputs = std::move(inputs);
  op->outputs = {output};
  auto& list = stage == Stage::kBackbone    ? model_.backbone
               : stage == Stage::kRecurrent ? model_.head_recurrent
                                            : model_.head_readout;
  list.push_back(std::move(op));
  return *list.back();
}

void ModelBuilder::PackWeights(int weights) {
  if (!options_.packed_weights || tensor(weights).packing != fb::WeightPacking::NONE) return;
  AttachPackedWeights(model_, weights);
}

std::vector<QuantizedMultiplier> ModelBuilder::LayerRequantization(int input, int weights, int output) const {
  const std::vector<float>& weight_scales = tensor(weights).quantization->scale;
  return QuantizeAll(double(scale(input)) / scale(output), weight_scales, weight_scales.size());
}

void ModelBuilder::AddConv2D(Stage stage, const std::string& name, int input, int filter, int bias, int output,
                             const WindowGeometry& geometry, bool relu) {
  fb::Conv2DOptionsT options;
  options.stride_h = geometry.stride_h;
  options.stride_w = geometry.stride_w;
  options.pad_top = geometry.pad_top;
  options.pad_bottom = geometry.pad_bottom;
  options.pad_left = geometry.pad_left;
  options.pad_right = geometry.pad_right;
  options.activation = relu ? fb::Activation::RELU : fb::Activation::NONE;
  options.requant = MakeRequantization(LayerRequantization(input, filter, output));
  AddOperator(stage, name, {input, filter, bias}, output).options.Set(std::move(options));
  PackWeights(filter);
}

void ModelBuilder::AddPool2D(Stage stage, const std::string& name, fb::PoolKind kind, int input, int output,
                             int32_t filter_h, int32_t filter_w, const WindowGeometry& geometry, bool ceil_mode) {
  fb::Pool2DOptionsT options;
  options.kind = kind;
  options.filter_h = filter_h;
  options.filter_w = filter_w;
  options.stride_h = geometry.stride_h;
  options.stride_w = geometry.stride_w;
  options.pad_top = geometry.pad_top;
  options.pad_bottom = geometry.pad_bottom;
  options.pad_left = geometry.pad_left;
  options.pad_right = geometry.pad_right;
  options.ceil_mode = ceil_mode;
  AddOperator(stage, name, {input}, output).options.Set(std::move(options));
}

void ModelBuilder::AddConcat(Stage stage, const std::string& name, const std::vector<int>& inputs, int output) {
  fb::ConcatOptionsT options;
  options.axis = 3;
  AddOperator(stage, name, std::vector<int32_t>(inputs.begin(), inputs.end()), output).options.Set(std::move(options));
}

void ModelBuilder::AddFullyConnected(Stage stage, const std::string& name, int input, int weights, int bias, int output,
                                     bool relu) {
  fb::FullyConnectedOptionsT options;
  options.activation = relu ? fb::Activation::RELU : fb::Activation::NONE;
  options.requant = MakeRequantization(LayerRequantization(input, weights, output));
  AddOperator(stage, name, {input, weights, bias}, output).options.Set(std::move(options));
  PackWeights(weights);
}

void ModelBuilder::AddLstmCell(Stage stage, const std::string& name, int x, int input_weights, int recurrent_weights,
                               int bias, int h_state, int c_state, int h_out, int32_t cell_integer_bits) {
  // Gate pre-activations are Q3.12: scale 2^-12. The hidden output o * tanh(c) is Q0.30.
  const double gate_scale = std::ldexp(1.0, -12);
  const size_t rows = static_cast<size_t>(tensor(input_weights).shape.at(0));
  fb::LstmCellOptionsT options;
  options.input_requant =
      MakeRequantization(QuantizeAll(double(scale(x)) / gate_scale, tensor(input_weights).quantization->scale, rows));
  options.recurrent_requant = MakeRequantization(
      QuantizeAll(double(scale(h_state)) / gate_scale, tensor(recurrent_weights).quantization->scale, rows));
  options.hidden_requant = MakeRequantization({QuantizeMultiplier(std::ldexp(1.0, -30) / scale(h_state))});
  options.cell_integer_bits = cell_integer_bits;
  AddOperator(stage, name, {x, input_weights, recurrent_weights, bias, h_state, c_state}, h_out)
      .options.Set(std::move(options));
  PackWeights(input_weights);
  PackWeights(recurrent_weights);
}

void ModelBuilder::AddPoseOutput(Stage stage, const std::string& name, int position, int orientation, int output) {
  fb::PoseOutputOptionsT options;
  options.position_requant =
      MakeRequantization({QuantizeMultiplier(double(scale(position)) * (1 << kernels::kPositionFractionBits))});
  AddOperator(stage, name, {position, orientation}, output).options.Set(std::move(options));
}

void ModelBuilder::SetInput(const fb::InputSpecT& spec, int tensor) {
  CheckTensorIndex(tensor);
  model_.input = std::make_unique<fb::InputSpecT>(spec);
  model_.input_tensor = tensor;
}

void ModelBuilder::SetFeatureTensor(int tensor) {
  CheckTensorIndex(tensor);
  model_.feature_tensor = tensor;
}

void ModelBuilder::SetOutputTensor(int tensor) {
  CheckTensorIndex(tensor);
  model_.output_tensor = tensor;
}

void ModelBuilder::SetSequenceLength(int32_t frames) { model_.sequence_length = frames; }

void ModelBuilder::SetPoseCovariance(const PoseVariances& variances) {
  model_.pose_covariance.reset();
  if (!variances.known) return;
  auto covariance = std::make_unique<fb::PoseCovarianceT>();
  covariance->position_variance.assign(variances.position, variances.position + 3);
  covariance->orientation_variance.assign(variances.orientation, variances.orientation + 3);
  covariance->held_out_frames = variances.held_out_frames;
  model_.pose_covariance = std::move(covariance);
}

void ModelBuilder::AddMetadata(const std::string& key, const std::string& value) {
  auto kv = std::make_unique<fb::KeyValueT>();
  kv->key = key;
  kv->value = value;
  model_.metadata.push_back(std::move(kv));
}

std::vector<uint8_t> ModelBuilder::Finish() {
  // FlatBuffers wants keyed vectors sorted for lookups by key.
  std::stable_sort(model_.metadata.begin(), model_.metadata.end(),
                   [](const auto& a, const auto& b) { return a->key < b->key; });
  model_.weights_crc32 = WeightsCrc(model_);
  std::vector<uint8_t> bytes = Serialize(model_);
  const AlignedBytes aligned(bytes);
  Model check;
  const Status status = check.Load(aligned.data(), aligned.size());
  if (!status.ok()) {
    throw std::runtime_error(std::string("model builder: the runtime rejects the model: ") + status.message());
  }
  return bytes;
}

}  // namespace kestrel::model_file
