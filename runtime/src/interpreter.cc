#include "kestrel/interpreter.h"

#include <cstdint>

#include "kestrel/packed_weights.h"

namespace kestrel {
namespace {

// Requantization arrays, int32 weights data and every tensor are read in place from the file:
// the format is little endian.
static_assert(FLATBUFFERS_LITTLEENDIAN, "Kestrel models are little endian; this target is not");

int32_t ZeroPoint(const fb::Tensor& t) { return t.quantization()->zero_point()->Get(0); }

// The kernels' requantization for an output tensor: int8 clamps to [-128, 127] (ReLU: from the
// zero point up), int32 to the whole int32 range.
kernels::Requantization MakeRequantization(const fb::Requantization& r, const fb::Tensor& output,
                                           fb::Activation activation) {
  kernels::Requantization q;
  q.multiplier = r.multiplier()->data();
  q.shift = r.shift()->data();
  q.count = static_cast<int32_t>(r.multiplier()->size());
  if (output.type() == fb::ElementType::INT32) {
    q.output_zero_point = 0;
    q.output_min = INT32_MIN;
    q.output_max = INT32_MAX;
  } else {
    q.output_zero_point = ZeroPoint(output);
    q.output_min = activation == fb::Activation::RELU ? q.output_zero_point : -128;
    q.output_max = 127;
  }
  return q;
}

}  // namespace

void Interpreter::Init(const Model& model, const MemoryPlan& plan, const kernels::KernelTable& kernels,
                       WorkerPool* workers) {
  model_ = &model;
  plan_ = &plan;
  kernels_ = &kernels;
  workers_ = workers;
}

const uint8_t* Interpreter::tensor_data(int32_t index) const {
  const uint8_t* constant = model_->constant_data(index);
  return constant != nullptr ? constant : plan_->tensor_data(index);
}

kernels::ConstInt8View Interpreter::InputView(int32_t index) const {
  const auto& shape = *model_->tensor(index).shape();
  kernels::ConstInt8View view;
  view.data = reinterpret_cast<const int8_t*>(tensor_data(index));
  view.height = shape.Get(1);
  view.width = shape.Get(2);
  view.channels = shape.Get(3);
  view.pixel_stride = plan_->pixel_stride(index);
  return view;
}

kernels::Int8View Interpreter::OutputView(int32_t index) const {
  const auto& shape = *model_->tensor(index).shape();
  kernels::Int8View view;
  view.data = reinterpret_cast<int8_t*>(plan_->tensor_data(index));
  view.height = shape.Get(1);
  view.width = shape.Get(2);
  view.channels = shape.Get(3);
  view.pixel_stride = plan_->pixel_stride(index);
  return view;
}

void Interpreter::RunStage(Stage stage) const {
  for (int32_t i = 0; i < model_->operator_count(stage); ++i) {
    const fb::Operator& op = model_->op(stage, i);
    if (observer_.before_operator != nullptr) observer_.before_operator(observer_.context, stage, i);
    switch (op.options_type()) {
      case fb::OperatorOptions::Conv2DOptions:
        RunConv2D(op);
        break;
      case fb::OperatorOptions::Pool2DOptions:
        RunPool2D(op);
        break;
      case fb::OperatorOptions::ConcatOptions:
        RunConcat(op);
        break;
      case fb::OperatorOptions::FullyConnectedOptions:
        RunFullyConnected(op);
        break;
      case fb::OperatorOptions::LstmCellOptions:
        RunLstmCell(op);
        break;
      case fb::OperatorOptions::PoseOutputOptions:
        RunPoseOutput(op);
        break;
      case fb::OperatorOptions::NONE:
        break;
    }
    if (observer_.after_operator != nullptr) {
      const int32_t output = op.outputs()->Get(0);
      observer_.after_operator(observer_.context, stage, i, output, plan_->tensor_data(output),
                               plan_->pixel_stride(output));
    }
  }
}

void Interpreter::RunConv2D(const fb::Operator& op) const {
  const fb::Conv2DOptions& o = *op.options_as_Conv2DOptions();
  const int32_t input = op.inputs()->Get(0), filter = op.inputs()->Get(1), bias = op.inputs()->Get(2);
  const int32_t output = op.outputs()->Get(0);
  const auto& filter_shape = *model_->tensor(filter).shape();
  kernels::Conv2DParams params;
  params.stride_h = o.stride_h();
  params.stride_w = o.stride_w();
  params.pad_top = o.pad_top();
  params.pad_left = o.pad_left();
  params.input_zero_point = ZeroPoint(model_->tensor(input));
  params.requant = MakeRequantization(*o.requant(), model_->tensor(output), o.activation());
  params.workers = workers_;
  kernels::ConvFilter weights;
  weights.data = reinterpret_cast<const int8_t*>(tensor_data(filter));
  weights.bias = reinterpret_cast<const int32_t*>(tensor_data(bias));
  weights.out_channels = filter_shape.Get(0);
  weights.kernel_h = filter_shape.Get(1);
  weights.kernel_w = filter_shape.Get(2);
  weights.in_channels = filter_shape.Get(3);
  weights.packed = PackedWeights(model_->fb(), filter);
  kernels_->conv2d(params, InputView(input), weights, OutputView(output));
}

void Interpreter::RunPool2D(const fb::Operator& op) const {
  const fb::Pool2DOptions& o = *op.options_as_Pool2DOptions();
  kernels::Pool2DParams params;
  params.filter_h = o.filter_h();
  params.filter_w = o.filter_w();
  params.stride_h = o.stride_h();
  params.stride_w = o.stride_w();
  params.pad_top = o.pad_top();
  params.pad_left = o.pad_left();
  params.workers = workers_;
  const auto pool = o.kind() == fb::PoolKind::MAXIMUM ? kernels_->max_pool2d : kernels_->average_pool2d;
  pool(params, InputView(op.inputs()->Get(0)), OutputView(op.outputs()->Get(0)));
}

// Branches the planner placed as channel slices are already in place; the others are copied.
void Interpreter::RunConcat(const fb::Operator& op) const {
  const int32_t output = op.outputs()->Get(0);
  const kernels::Int8View whole = OutputView(output);
  int32_t channel = 0;
  for (const int32_t input : *op.inputs()) {
    const kernels::ConstInt8View source = InputView(input);
    if (plan_->slice_of(input) != output) {
      kernels::Int8View slice = whole;
      slice.data += channel;
      slice.channels = source.channels;
      kernels_->copy_channels(source, slice);
    }
    channel += source.channels;
  }
}

void Interpreter::RunFullyConnected(const fb::Operator& op) const {
  const fb::FullyConnectedOptions& o = *op.options_as_FullyConnectedOptions();
  const int32_t input = op.inputs()->Get(0), weights = op.inputs()->Get(1), bias = op.inputs()->Get(2);
  const int32_t output = op.outputs()->Get(0);
  const fb::Tensor& out = model_->tensor(output);
  kernels::FullyConnectedParams params;
  params.input_size = model_->tensor(weights).shape()->Get(1);
  params.output_size = model_->tensor(weights).shape()->Get(0);
  params.input_zero_point = ZeroPoint(model_->tensor(input));
  params.requant = MakeRequantization(*o.requant(), out, o.activation());
  params.packed_weights = PackedWeights(model_->fb(), weights);
  params.workers = workers_;
  const auto* x = reinterpret_cast<const int8_t*>(tensor_data(input));
  const auto* w = reinterpret_cast<const int8_t*>(tensor_data(weights));
  const auto* b = reinterpret_cast<const int32_t*>(tensor_data(bias));
  if (out.type() == fb::ElementType::INT32) {
    kernels_->fully_connected_int32(params, x, w, b, reinterpret_cast<int32_t*>(plan_->tensor_data(output)));
  } else {
    kernels_->fully_connected_int8(params, x, w, b, reinterpret_cast<int8_t*>(plan_->tensor_data(output)));
  }
}

void Interpreter::RunLstmCell(const fb::Operator& op) const {
  const fb::LstmCellOptions& o = *op.options_as_LstmCellOptions();
  const auto& in = *op.inputs();
  const int32_t x = in.Get(0), h_state = in.Get(4), c_state = in.Get(5);
  const int32_t output = op.outputs()->Get(0);
  kernels::LstmCellParams params;
  params.input_size = model_->tensor(in.Get(1)).shape()->Get(1);
  params.units = model_->tensor(h_state).shape()->Get(1);
  params.input_zero_point = ZeroPoint(model_->tensor(x));
  params.hidden_zero_point = ZeroPoint(model_->tensor(h_state));
  params.input_multiplier = o.input_requant()->multiplier()->data();
  params.input_shift = o.input_requant()->shift()->data();
  params.recurrent_multiplier = o.recurrent_requant()->multiplier()->data();
  params.recurrent_shift = o.recurrent_requant()->shift()->data();
  params.hidden_multiplier = o.hidden_requant()->multiplier()->Get(0);
  params.hidden_shift = o.hidden_requant()->shift()->Get(0);
  params.cell_integer_bits = o.cell_integer_bits();
  params.workers = workers_;
  kernels::LstmWeights weights;
  weights.input_weights = reinterpret_cast<const int8_t*>(tensor_data(in.Get(1)));
  weights.recurrent_weights = reinterpret_cast<const int8_t*>(tensor_data(in.Get(2)));
  weights.bias = reinterpret_cast<const int32_t*>(tensor_data(in.Get(3)));
  weights.packed_input_weights = PackedWeights(model_->fb(), in.Get(1));
  weights.packed_recurrent_weights = PackedWeights(model_->fb(), in.Get(2));
  kernels_->lstm_cell(params, reinterpret_cast<const int8_t*>(tensor_data(x)), weights,
                      reinterpret_cast<int8_t*>(plan_->tensor_data(h_state)),
                      reinterpret_cast<int16_t*>(plan_->tensor_data(c_state)),
                      reinterpret_cast<int8_t*>(plan_->tensor_data(output)));
}

void Interpreter::RunPoseOutput(const fb::Operator& op) const {
  const fb::PoseOutputOptions& o = *op.options_as_PoseOutputOptions();
  kernels::PoseOutputParams params;
  params.position_multiplier = o.position_requant()->multiplier()->Get(0);
  params.position_shift = o.position_requant()->shift()->Get(0);
  kernels_->pose_output(params, reinterpret_cast<const int32_t*>(tensor_data(op.inputs()->Get(0))),
                        reinterpret_cast<const int32_t*>(tensor_data(op.inputs()->Get(1))),
                        reinterpret_cast<int32_t*>(plan_->tensor_data(op.outputs()->Get(0))));
}

}  // namespace kestrel
