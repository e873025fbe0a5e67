#include "bench/peers/torch_peer.h"

#include <torch/torch.h>

#include <stdexcept>

#include "kestrel/schema/kestrel_model_generated.h"
#include "tools/host/timing.h"
#include "trainer/onnx/onnx_export.h"

namespace kestrel::peers {
namespace {

std::string Str(const flatbuffers::String* s) { return s == nullptr ? std::string() : s->str(); }

// A constant tensor's real values scale[c] * (q - zero_point[c]) (channel c along axis 0), with
// conv filters OHWI turned into torch's OIHW.
torch::Tensor Dequantized(const Model& model, int32_t index) {
  const fb::Tensor& t = model.tensor(index);
  std::vector<int64_t> shape(t.shape()->begin(), t.shape()->end());
  const auto type = t.type() == fb::ElementType::INT32 ? torch::kInt32 : torch::kInt8;
  if (t.type() != fb::ElementType::INT32 && t.type() != fb::ElementType::INT8) {
    throw std::runtime_error("libtorch peer: constant '" + Str(t.name()) + "' has a type it does not take");
  }
  torch::Tensor q = torch::from_blob(const_cast<uint8_t*>(model.constant_data(index)), shape, type).to(torch::kFloat);
  const auto& scale = *t.quantization()->scale();
  const auto& zero_point = *t.quantization()->zero_point();
  std::vector<int64_t> per_row(shape.size(), 1);
  per_row[0] = scale.size() == 1 ? 1 : shape[0];
  const torch::Tensor s = torch::tensor(std::vector<float>(scale.begin(), scale.end())).view(per_row);
  std::vector<float> zp;
  for (const int32_t z : zero_point) zp.push_back(float(z));
  torch::Tensor real = (q - torch::tensor(zp).view(per_row)) * s;
  if (shape.size() == 4) real = real.permute({0, 3, 1, 2});
  return real.contiguous();
}

// [1, K] in Kestrel's (NHWC) flattening order.
torch::Tensor Flat(const torch::Tensor& x) { return x.dim() == 4 ? x.permute({0, 2, 3, 1}).reshape({1, -1}) : x; }

}  // namespace

struct TorchPeer::Network {
  const Model& model;
  std::vector<torch::Tensor> constants;  // by tensor index, for the tensors with data
  std::vector<std::string> names;        // OnnxTensorNames
  torch::Tensor image;
  std::map<int32_t, torch::Tensor> state;

  Network(const Model& m, const PeerInput& input) : model(m), names(onnx_export::OnnxTensorNames(m)) {
    constants.resize(size_t(m.tensor_count()));
    for (int32_t t = 0; t < m.tensor_count(); ++t) {
      if (m.constant_data(t) != nullptr) constants[size_t(t)] = Dequantized(m, t);
    }
    image = torch::from_blob(const_cast<float*>(input.image.values.data()), input.image.dims).clone();
    for (int32_t t = 0; t < m.tensor_count(); ++t) {
      const auto it = input.state.find(names[size_t(t)]);
      if (it != input.state.end()) {
        state[t] = torch::from_blob(const_cast<float*>(it->second.values.data()), it->second.dims).clone();
      }
    }
  }

  // Runs the network; the ONNX graph's outputs by name.
  std::map<std::string, torch::Tensor> Forward() const {
    std::vector<torch::Tensor> v(size_t(model.tensor_count()));
    v[size_t(model.input_tensor())] = image;
    for (const auto& [t, value] : state) v[size_t(t)] = value;
    std::map<std::string, torch::Tensor> outputs;
    for (int s = 0; s < kStageCount; ++s) {
      const Stage stage = static_cast<Stage>(s);
      for (int32_t i = 0; i < model.operator_count(stage); ++i) Run(model.op(stage, i), v, outputs);
    }
    outputs["feature"] = Flat(v[size_t(model.feature_tensor())]);
    return outputs;
  }

  void Run(const fb::Operator& op, std::vector<torch::Tensor>& v, std::map<std::string, torch::Tensor>& out) const {
    const auto& in = *op.inputs();
    const int32_t output = op.outputs()->Get(0);
    auto at = [&](int k) -> const torch::Tensor& { return v[size_t(in.Get(uint32_t(k)))]; };
    auto constant = [&](int k) -> const torch::Tensor& { return constants[size_t(in.Get(uint32_t(k)))]; };
    switch (op.options_type()) {
      case fb::OperatorOptions::Conv2DOptions: {
        const auto& o = *op.options_as_Conv2DOptions();
        torch::Tensor x = at(0);
        std::vector<int64_t> padding = {o.pad_top(), o.pad_left()};
        if (o.pad_top() != o.pad_bottom() || o.pad_left() != o.pad_right()) {
          x = torch::constant_pad_nd(x, {o.pad_left(), o.pad_right(), o.pad_top(), o.pad_bottom()});
          padding = {0, 0};
        }
        torch::Tensor y = torch::conv2d(x, constant(1), constant(2), {o.stride_h(), o.stride_w()}, padding);
        v[size_t(output)] = o.activation() == fb::Activation::RELU ? torch::relu(y) : y;
        return;
      }
      case fb::OperatorOptions::Pool2DOptions: {
        const auto& o = *op.options_as_Pool2DOptions();
        const torch::Tensor& x = at(0);
        if (o.pad_top() != o.pad_bottom() || o.pad_left() != o.pad_right()) {
          throw std::runtime_error("libtorch peer: pool '" + Str(op.name()) + "' has asymmetric padding");
        }
        const std::vector<int64_t> kernel = {o.filter_h(), o.filter_w()}, stride = {o.stride_h(), o.stride_w()},
                                   padding = {o.pad_top(), o.pad_left()};
        switch (o.kind()) {  // no default: a new pool kind must be named here
          case fb::PoolKind::MAXIMUM:
            v[size_t(output)] = torch::max_pool2d(x, kernel, stride, padding, {1, 1}, o.ceil_mode());
            break;
          case fb::PoolKind::AVERAGE:
            v[size_t(output)] = torch::avg_pool2d(x, kernel, stride, padding, o.ceil_mode(), false);
            break;
        }
        return;
      }
      case fb::OperatorOptions::ConcatOptions: {
        std::vector<torch::Tensor> parts;
        for (const int32_t t : in) parts.push_back(v[size_t(t)]);
        v[size_t(output)] = torch::cat(parts, 1);
        return;
      }
      case fb::OperatorOptions::FullyConnectedOptions: {
        const torch::Tensor y = torch::linear(Flat(at(0)), constant(1), constant(2));
        const bool relu = op.options_as_FullyConnectedOptions()->activation() == fb::Activation::RELU;
        v[size_t(output)] = relu ? torch::relu(y) : y;
        return;
      }
      case fb::OperatorOptions::LstmCellOptions: {
        // Kestrel's gate rows: input, forget, cell candidate, output.
        const torch::Tensor gates =
            torch::linear(Flat(at(0)), constant(1), constant(3)) + torch::linear(at(4), constant(2));
        const auto chunks = gates.chunk(4, 1);
        const torch::Tensor c = torch::sigmoid(chunks[1]) * at(5) + torch::sigmoid(chunks[0]) * torch::tanh(chunks[2]);
        const torch::Tensor h = torch::sigmoid(chunks[3]) * torch::tanh(c);
        v[size_t(output)] = h;
        out[names[size_t(output)]] = h;
        out[names[size_t(in.Get(5))] + ":next"] = c;
        return;
      }
      case fb::OperatorOptions::PoseOutputOptions: {
        torch::Tensor q = at(1) / at(1).norm(2, 1, true);
        q = torch::where(q.slice(1, 0, 1) < 0, -q, q);
        out["pose"] = v[size_t(output)] = torch::cat({at(0), q}, 1);
        return;
      }
      case fb::OperatorOptions::NONE:
        break;
    }
    throw std::runtime_error("libtorch peer: operator '" + Str(op.name()) + "' without options");
  }
};

void SetTorchThreads(int threads) { torch::set_num_threads(threads); }

TorchPeer::TorchPeer(const Model& model, int threads, const PeerInput& input)
    : network_(std::make_unique<Network>(model, input)) {
  details_ = "libtorch " + std::string(TORCH_VERSION) + ", op by op from the dequantized weights, " +
             std::to_string(threads) + " thread(s)";
}

TorchPeer::~TorchPeer() = default;

std::vector<double> TorchPeer::Time(int frames) {
  torch::InferenceMode inference;
  std::vector<double> ms;
  for (int f = 0; f < frames; ++f) {
    const double start = host::NowMs();
    network_->Forward();
    ms.push_back(host::NowMs() - start);
  }
  return ms;
}

Tensors TorchPeer::Outputs() {
  torch::InferenceMode inference;
  Tensors tensors;
  for (const auto& [name, value] : network_->Forward()) {
    const torch::Tensor t = value.contiguous();
    tensors[name] = {t.sizes().vec(), std::vector<float>(t.data_ptr<float>(), t.data_ptr<float>() + t.numel())};
  }
  return tensors;
}

}  // namespace kestrel::peers
