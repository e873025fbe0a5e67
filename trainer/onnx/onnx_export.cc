#include "trainer/onnx/onnx_export.h"

#include <onnx/onnx_pb.h>

#include <cstring>
#include <map>
#include <set>
#include <stdexcept>

#include "kestrel/output_shapes.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "trainer/model_file/model_file.h"

namespace kestrel::onnx_export {
namespace {

constexpr int64_t kOpset = 13;
constexpr int64_t kIrVersion = 7;  // the IR version that goes with opset 13

using Dims = std::vector<int64_t>;

std::string Str(const flatbuffers::String* s) { return s == nullptr ? std::string() : s->str(); }

[[noreturn]] void Fail(const std::string& where, const std::string& what) {
  throw std::runtime_error("ONNX export: " + where + ": " + what);
}

// One scale and zero point per element index along the quantization's channel axis (or one).
struct QuantParams {
  std::vector<float> scale;
  std::vector<int32_t> zero_point;
  int32_t axis = -1;
  float scale_of(size_t channel) const { return scale.size() == 1 ? scale[0] : scale.at(channel); }
  int32_t zero_point_of(size_t channel) const {
    return zero_point.size() == 1 ? zero_point[0] : zero_point.at(channel);
  }
};

QuantParams QuantOf(const fb::Tensor& t) {
  QuantParams q;
  const fb::Quantization* fq = t.quantization();
  if (fq == nullptr || fq->scale() == nullptr || fq->scale()->size() == 0) Fail(Str(t.name()), "no quantization");
  q.scale.assign(fq->scale()->begin(), fq->scale()->end());
  q.zero_point.assign(fq->zero_point()->begin(), fq->zero_point()->end());
  q.axis = fq->channel_axis();
  return q;
}

Dims ShapeOf(const fb::Tensor& t) { return Dims(t.shape()->begin(), t.shape()->end()); }

// NHWC [1, H, W, C] -> NCHW [1, C, H, W]; [1, N] stays.
Dims OnnxShape(const fb::Tensor& t) {
  const Dims s = ShapeOf(t);
  return s.size() == 4 ? Dims{s[0], s[3], s[1], s[2]} : s;
}

// An int8 tensor of the QDQ graph: the QuantizeLinear output and its parameters.
struct Quantized {
  std::string integers, scale, zero_point;
};

// A Kestrel model's operators as the nodes of an ONNX GraphProto.
class OnnxGraphWriter {
 public:
  OnnxGraphWriter(const Model& model, OnnxFlavour flavour, const OnnxOptions& options, onnx::GraphProto* graph)
      : model_(model), flavour_(flavour), options_(options), graph_(graph), names_(OnnxTensorNames(model)) {}

  void Write() {
    const int32_t input = model_.input_tensor();
    AddValueInfo(graph_->add_input(), "input", onnx::TensorProto::FLOAT, OnnxShape(model_.tensor(input)));
    Produced(input, "input");
    for (int s = 0; s < kStageCount; ++s) {
      const Stage stage = static_cast<Stage>(s);
      for (int32_t i = 0; i < model_.operator_count(stage); ++i) WriteOperator(model_.op(stage, i));
    }
    const std::string feature = FlatInput(model_.feature_tensor());
    Node("Identity", {feature}, {"feature"}, "feature");
    AddValueInfo(graph_->add_output(), "feature", onnx::TensorProto::FLOAT,
                 {1, ElementCount(model_.tensor(model_.feature_tensor()))});
    for (const auto& [name, dims] : extra_outputs_)
      AddValueInfo(graph_->add_output(), name, onnx::TensorProto::FLOAT, dims);
    for (const auto& [name, dims] : probes_) AddValueInfo(graph_->add_output(), name, onnx::TensorProto::FLOAT, dims);
  }

 private:
  bool qdq() const { return flavour_ == OnnxFlavour::kQdq; }

  // --- graph building blocks -----------------------------------------------------------------
  onnx::NodeProto* Node(const std::string& type, const std::vector<std::string>& inputs,
                        const std::vector<std::string>& outputs, const std::string& name) {
    onnx::NodeProto* node = graph_->add_node();
    node->set_op_type(type);
    node->set_name(UniqueNodeName(name));
    for (const auto& in : inputs) node->add_input(in);
    for (const auto& out : outputs) node->add_output(out);
    return node;
  }

  std::string UniqueNodeName(const std::string& name) {
    std::string unique = name;
    for (int k = 2; !node_names_.insert(unique).second; ++k) unique = name + "#" + std::to_string(k);
    return unique;
  }

  static void Ints(onnx::NodeProto* node, const std::string& name, const Dims& values) {
    onnx::AttributeProto* a = node->add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INTS);
    for (const int64_t v : values) a->add_ints(v);
  }
  static void Int(onnx::NodeProto* node, const std::string& name, int64_t value) {
    onnx::AttributeProto* a = node->add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INT);
    a->set_i(value);
  }

  static void AddValueInfo(onnx::ValueInfoProto* info, const std::string& name, int32_t type, const Dims& dims) {
    info->set_name(name);
    onnx::TypeProto_Tensor* tensor = info->mutable_type()->mutable_tensor_type();
    tensor->set_elem_type(type);
    for (const int64_t d : dims) tensor->mutable_shape()->add_dim()->set_dim_value(d);
  }

  template <typename T>
  std::string Initializer(const std::string& name, int32_t type, const Dims& dims, const std::vector<T>& values) {
    onnx::TensorProto* t = graph_->add_initializer();
    t->set_name(name);
    t->set_data_type(type);
    for (const int64_t d : dims) t->add_dims(d);
    t->set_raw_data(values.data(), values.size() * sizeof(T));  // little endian, as ONNX's raw_data
    return name;
  }
  std::string FloatConstant(const std::string& name, const Dims& dims, const std::vector<float>& values) {
    return Initializer(name, onnx::TensorProto::FLOAT, dims, values);
  }
  std::string Int64Constant(const std::string& name, const std::vector<int64_t>& values) {
    return Initializer(name, onnx::TensorProto::INT64, {static_cast<int64_t>(values.size())}, values);
  }

  // --- activations ---------------------------------------------------------------------------
  // The producer of Kestrel tensor `t` wrote its float value into `real`. Consumers read `real`
  // in the float file; in the QDQ file it is quantized with the tensor's scale and zero point,
  // and every consumer gets its own DequantizeLinear: ONNX Runtime fuses a node group only when
  // its DQ feeds that one node (and converts int8 Q/DQ pairs to uint8 on x86 only then).
  void Produced(int32_t t, const std::string& real) {
    const fb::Tensor& tensor = model_.tensor(t);
    if (!qdq() || tensor.type() != fb::ElementType::INT8) {
      read_[t] = real;
      return;
    }
    const QuantParams q = QuantOf(tensor);
    const std::string& base = names_[size_t(t)];
    const std::string scale = FloatConstant(base + ":scale", {}, {q.scale[0]});
    std::string zero_point, integers;
    if (options_.qdq_activations == QdqActivations::kUint8) {
      integers = base + ":uint8";
      zero_point = Initializer(base + ":zero_point", onnx::TensorProto::UINT8, {},
                               std::vector<uint8_t>{uint8_t(q.zero_point[0] + 128)});
    } else {
      integers = base + ":int8";
      zero_point =
          Initializer(base + ":zero_point", onnx::TensorProto::INT8, {}, std::vector<int8_t>{int8_t(q.zero_point[0])});
    }
    Node("QuantizeLinear", {real, scale, zero_point}, {integers}, base + ":quantize");
    quantized_[t] = {integers, scale, zero_point};
    if (options_.probe_activations && t != model_.input_tensor() && !tensor.is_state()) {
      const std::string probe = OnnxProbeName(base);
      Node("DequantizeLinear", {integers, scale, zero_point}, {probe}, probe);
      probes_.emplace_back(probe, OnnxShape(tensor));
    }
  }

  // The float value a consumer of tensor `t` reads (QDQ: a DequantizeLinear of its own).
  std::string Read(int32_t t) {
    const auto q = quantized_.find(t);
    if (q != quantized_.end()) return Dequantize(q->second, names_[size_t(t)]);
    const auto it = read_.find(t);
    if (it == read_.end()) Fail(names_[size_t(t)], "read before any operator wrote it");
    return it->second;
  }

  std::string Dequantize(const Quantized& q, const std::string& base) {
    const int k = dequantize_count_[base]++;
    const std::string dq = base + ":dq" + (k == 0 ? "" : "#" + std::to_string(k + 1));
    Node("DequantizeLinear", {q.integers, q.scale, q.zero_point}, {dq}, dq);
    return dq;
  }

  // Tensor `t` as [1, K] in Kestrel's flattening order (NHWC), for fully connected and LSTM
  // inputs. The QDQ file flattens the int8 tensor, so each consumer still reads a DQ of its own.
  std::string FlatInput(int32_t t) {
    const Dims shape = ShapeOf(model_.tensor(t));
    if (shape.size() != 4) return Read(t);
    const std::string& base = names_[size_t(t)];
    const std::string flat = base + ":flat";
    const auto q = quantized_.find(t);
    if (flat_.count(t) == 0) {
      std::string source = q != quantized_.end() ? q->second.integers : Read(t);
      const std::string suffix = q != quantized_.end() ? ":integers" : "";
      if (shape[1] * shape[2] > 1) {
        Ints(Node("Transpose", {source}, {base + ":nhwc" + suffix}, base + ":nhwc"), "perm", {0, 2, 3, 1});
        source = base + ":nhwc" + suffix;
      }
      Int(Node("Flatten", {source}, {flat + suffix}, flat), "axis", 1);
      flat_[t] = flat + suffix;
    }
    if (q == quantized_.end()) return flat_[t];
    return Dequantize({flat_[t], q->second.scale, q->second.zero_point}, flat);
  }

  // --- constants -------------------------------------------------------------------------------
  // Rows [row_begin, row_end) of a constant tensor (axis 0), in ONNX layout (conv filters OHWI ->
  // OIHW): the float file gets real values scale[c] * (q - zero_point[c]); the QDQ file the
  // integers and a DequantizeLinear (per channel along axis 0 when the tensor has per-row scales).
  std::string Constant(int32_t t, int64_t row_begin = 0, int64_t row_end = -1, const std::string& suffix = "") {
    const fb::Tensor& tensor = model_.tensor(t);
    const std::string where = names_[size_t(t)];
    const uint8_t* data = model_.constant_data(t);
    if (data == nullptr) Fail(where, "expected constant data (weights or bias)");
    const Dims shape = ShapeOf(tensor);
    const int64_t rows = shape[0];
    if (row_end < 0) row_end = rows;
    const int64_t per_row = ElementCount(tensor) / rows;
    Dims dims = shape.size() == 4 ? Dims{row_end - row_begin, shape[3], shape[1], shape[2]} : shape;
    dims[0] = row_end - row_begin;
    const QuantParams q = QuantOf(tensor);
    if (q.scale.size() != 1 && q.axis != 0)
      Fail(where, "per-channel quantization along axis " + std::to_string(q.axis));
    // ONNX element e of a row -> Kestrel element of that row (the OHWI -> OIHW permutation).
    auto source_index = [&](int64_t e) -> int64_t {
      if (shape.size() != 4) return e;
      const int64_t kh = shape[1], kw = shape[2], ci = shape[3];
      const int64_t i = e / (kh * kw), y = e / kw % kh, x = e % kw;
      return (y * kw + x) * ci + i;
    };
    const std::string name = where + suffix;
    const bool int32_data = tensor.type() == fb::ElementType::INT32;
    if (!int32_data && tensor.type() != fb::ElementType::INT8)
      Fail(where, "constant of a type ONNX export does not take");
    auto value = [&](int64_t row, int64_t e) -> int32_t {
      const int64_t index = row * per_row + source_index(e);
      if (int32_data) {
        int32_t v;
        std::memcpy(&v, data + index * 4, 4);
        return v;
      }
      return static_cast<int8_t>(data[index]);
    };
    if (!qdq()) {
      std::vector<float> real;
      real.reserve(size_t((row_end - row_begin) * per_row));
      for (int64_t r = row_begin; r < row_end; ++r) {
        for (int64_t e = 0; e < per_row; ++e) {
          real.push_back(q.scale_of(size_t(r)) * static_cast<float>(value(r, e) - q.zero_point_of(size_t(r))));
        }
      }
      return FloatConstant(name, dims, real);
    }
    std::vector<float> scales;
    std::vector<int32_t> zero_points;
    for (int64_t r = row_begin; r < row_end && (q.scale.size() > 1 || r == row_begin); ++r) {
      scales.push_back(q.scale_of(size_t(r)));
      zero_points.push_back(q.zero_point_of(size_t(r)));
    }
    const bool per_channel = scales.size() > 1;
    const Dims scale_dims = per_channel ? Dims{int64_t(scales.size())} : Dims{};
    std::string integers, zero_point;
    if (int32_data) {
      std::vector<int32_t> v;
      for (int64_t r = row_begin; r < row_end; ++r)
        for (int64_t e = 0; e < per_row; ++e) v.push_back(value(r, e));
      integers = Initializer(name + ":int32", onnx::TensorProto::INT32, dims, v);
      zero_point = Initializer(name + ":zero_point", onnx::TensorProto::INT32, scale_dims, zero_points);
    } else {
      std::vector<int8_t> v;
      for (int64_t r = row_begin; r < row_end; ++r)
        for (int64_t e = 0; e < per_row; ++e) v.push_back(static_cast<int8_t>(value(r, e)));
      integers = Initializer(name + ":int8", onnx::TensorProto::INT8, dims, v);
      std::vector<int8_t> zp8(zero_points.begin(), zero_points.end());
      zero_point = Initializer(name + ":zero_point", onnx::TensorProto::INT8, scale_dims, zp8);
    }
    const std::string scale = FloatConstant(name + ":scale", scale_dims, scales);
    onnx::NodeProto* dq = Node("DequantizeLinear", {integers, scale, zero_point}, {name}, name + ":dequantize");
    if (per_channel) Int(dq, "axis", 0);
    return name;
  }

  // --- operators -------------------------------------------------------------------------------
  void WriteOperator(const fb::Operator& op) {
    switch (op.options_type()) {
      case fb::OperatorOptions::Conv2DOptions:
        return WriteConv2D(op);
      case fb::OperatorOptions::Pool2DOptions:
        return WritePool2D(op);
      case fb::OperatorOptions::ConcatOptions:
        return WriteConcat(op);
      case fb::OperatorOptions::FullyConnectedOptions:
        return WriteFullyConnected(op);
      case fb::OperatorOptions::LstmCellOptions:
        return WriteLstmCell(op);
      case fb::OperatorOptions::PoseOutputOptions:
        return WritePoseOutput(op);
      case fb::OperatorOptions::NONE:
        Fail(Str(op.name()), "operator without options");
    }
  }

  // `value` through a Relu when the operator has one, then handed to tensor `output`.
  void Finish(const std::string& value, bool relu, int32_t output, const std::string& op_name) {
    const std::string& base = names_[size_t(output)];
    if (relu) {
      Node("Relu", {value}, {base}, op_name + ":relu");
    } else if (value != base) {
      Node("Identity", {value}, {base}, op_name + ":out");
    }
    Produced(output, base);
  }

  void WriteConv2D(const fb::Operator& op) {
    const fb::Conv2DOptions& o = *op.options_as_Conv2DOptions();
    const std::string name = Str(op.name());
    const int32_t input = op.inputs()->Get(0), filter = op.inputs()->Get(1), bias = op.inputs()->Get(2);
    const int32_t output = op.outputs()->Get(0);
    const Dims f = ShapeOf(model_.tensor(filter));
    const bool relu = o.activation() == fb::Activation::RELU;
    const std::string conv_out = relu ? names_[size_t(output)] + ":conv" : names_[size_t(output)];
    onnx::NodeProto* conv = Node("Conv", {Read(input), Constant(filter), Constant(bias)}, {conv_out}, name);
    Ints(conv, "kernel_shape", {f[1], f[2]});
    Ints(conv, "strides", {o.stride_h(), o.stride_w()});
    Ints(conv, "pads", {o.pad_top(), o.pad_left(), o.pad_bottom(), o.pad_right()});
    Ints(conv, "dilations", {1, 1});
    Int(conv, "group", 1);
    Finish(conv_out, relu, output, name);
  }

  void WritePool2D(const fb::Operator& op) {
    const fb::Pool2DOptions& o = *op.options_as_Pool2DOptions();
    const std::string name = Str(op.name());
    const int32_t input = op.inputs()->Get(0), output = op.outputs()->Get(0);
    const Dims in = ShapeOf(model_.tensor(input)), out = ShapeOf(model_.tensor(output));
    const std::string& out_name = names_[size_t(output)];
    const char* type = nullptr;
    bool average = false;
    switch (o.kind()) {
      case fb::PoolKind::MAXIMUM:
        type = "MaxPool";
        break;
      case fb::PoolKind::AVERAGE:
        type = "AveragePool";
        average = true;
        break;
    }
    const bool no_pads = o.pad_top() == 0 && o.pad_bottom() == 0 && o.pad_left() == 0 && o.pad_right() == 0;
    if (average && no_pads && o.filter_h() == in[1] && o.filter_w() == in[2]) {
      Node("GlobalAveragePool", {Read(input)}, {out_name}, name);
      Produced(output, out_name);
      return;
    }
    // ONNX's ceil rule lacks PyTorch's "drop a last window that starts in the end padding";
    // where the two differ, the same windows come from floor mode with a longer end padding.
    const bool onnx_ceil_agrees =
        !o.ceil_mode() ||
        (CeilWithoutCorrection(in[1], o.filter_h(), o.stride_h(), o.pad_top() + o.pad_bottom()) == out[1] &&
         CeilWithoutCorrection(in[2], o.filter_w(), o.stride_w(), o.pad_left() + o.pad_right()) == out[2]);
    int64_t pad_bottom = o.pad_bottom(), pad_right = o.pad_right();
    if (!onnx_ceil_agrees) {
      pad_bottom = (out[1] - 1) * o.stride_h() + o.filter_h() - in[1] - o.pad_top();
      pad_right = (out[2] - 1) * o.stride_w() + o.filter_w() - in[2] - o.pad_left();
    }
    onnx::NodeProto* pool = Node(type, {Read(input)}, {out_name}, name);
    Ints(pool, "kernel_shape", {o.filter_h(), o.filter_w()});
    Ints(pool, "strides", {o.stride_h(), o.stride_w()});
    Ints(pool, "pads", {o.pad_top(), o.pad_left(), pad_bottom, pad_right});
    Int(pool, "ceil_mode", o.ceil_mode() && onnx_ceil_agrees ? 1 : 0);
    if (average) Int(pool, "count_include_pad", 0);  // Kestrel's average counts no padding
    Produced(output, out_name);
  }

  static int64_t CeilWithoutCorrection(int64_t in, int64_t filter, int64_t stride, int64_t pads) {
    return (in + pads - filter + stride - 1) / stride + 1;
  }

  void WriteConcat(const fb::Operator& op) {
    std::vector<std::string> inputs;
    for (const int32_t t : *op.inputs()) inputs.push_back(Read(t));
    const int32_t output = op.outputs()->Get(0);
    Int(Node("Concat", inputs, {names_[size_t(output)]}, Str(op.name())), "axis", 1);
    Produced(output, names_[size_t(output)]);
  }

  void WriteFullyConnected(const fb::Operator& op) {
    const fb::FullyConnectedOptions& o = *op.options_as_FullyConnectedOptions();
    const std::string name = Str(op.name());
    const int32_t input = op.inputs()->Get(0), weights = op.inputs()->Get(1), bias = op.inputs()->Get(2);
    const int32_t output = op.outputs()->Get(0);
    const bool relu = o.activation() == fb::Activation::RELU;
    const std::string gemm_out = relu ? names_[size_t(output)] + ":gemm" : names_[size_t(output)];
    Int(Node("Gemm", {FlatInput(input), Constant(weights), Constant(bias)}, {gemm_out}, name), "transB", 1);
    Finish(gemm_out, relu, output, name);
  }

  // The state tensors are graph inputs (float); the QDQ file quantizes the int8 hidden state.
  void WriteLstmCell(const fb::Operator& op) {
    const std::string name = Str(op.name());
    const auto& in = *op.inputs();
    const int32_t x = in.Get(0), wx = in.Get(1), wh = in.Get(2), bias = in.Get(3), h_state = in.Get(4),
                  c_state = in.Get(5);
    const int32_t output = op.outputs()->Get(0);
    const int64_t units = ShapeOf(model_.tensor(h_state))[1];
    for (const int32_t state : {h_state, c_state}) {
      AddValueInfo(graph_->add_input(), names_[size_t(state)], onnx::TensorProto::FLOAT, {1, units});
    }
    Produced(h_state, names_[size_t(h_state)]);
    read_[c_state] = names_[size_t(c_state)];
    // Kestrel's gate rows: input, forget, cell candidate, output.
    const char* gate_names[4] = {"i", "f", "g", "o"};
    std::string gates[4];
    for (int g = 0; g < 4; ++g) {
      const std::string gate = name + "/" + gate_names[g];
      const std::string suffix = std::string(":") + gate_names[g];
      const int64_t begin = g * units, end = (g + 1) * units;
      Int(Node("Gemm", {FlatInput(x), Constant(wx, begin, end, suffix), Constant(bias, begin, end, suffix)},
               {gate + ":x"}, gate + ":x"),
          "transB", 1);
      Int(Node("Gemm", {Read(h_state), Constant(wh, begin, end, suffix)}, {gate + ":h"}, gate + ":h"), "transB", 1);
      Node("Add", {gate + ":x", gate + ":h"}, {gate + ":pre"}, gate + ":pre");
      Node(g == 2 ? "Tanh" : "Sigmoid", {gate + ":pre"}, {gate}, gate);
      gates[g] = gate;
    }
    const std::string c_next = names_[size_t(c_state)] + ":next";
    Node("Mul", {gates[1], Read(c_state)}, {name + "/fc"}, name + "/fc");
    Node("Mul", {gates[0], gates[2]}, {name + "/ig"}, name + "/ig");
    Node("Add", {name + "/fc", name + "/ig"}, {c_next}, name + "/c_next");
    Node("Tanh", {c_next}, {name + "/tanh_c"}, name + "/tanh_c");
    const std::string& h_out = names_[size_t(output)];
    Node("Mul", {gates[3], name + "/tanh_c"}, {h_out}, name + "/h");
    Produced(output, h_out);
    extra_outputs_.emplace_back(h_out, Dims{1, units});
    extra_outputs_.emplace_back(c_next, Dims{1, units});
  }

  // q / |q| with the sign that makes w >= 0: s = 1 - 2 relu(-sign(w)).
  void WritePoseOutput(const fb::Operator& op) {
    const std::string name = Str(op.name());
    const std::string position = Read(op.inputs()->Get(0)), orientation = Read(op.inputs()->Get(1));
    // Spelled for OpenCV 4.6's importer too: no LpNormalization, and the per-pose factors are
    // widened to [1, 4] by Concat before the elementwise Div / Mul (it cannot broadcast two
    // computed tensors).
    const int64_t components = ShapeOf(model_.tensor(op.inputs()->Get(1)))[1];
    auto widen = [&](const std::string& value) {
      Int(Node("Concat", std::vector<std::string>(size_t(components), value), {value + ":wide"}, value + ":wide"),
          "axis", 1);
      return value + ":wide";
    };
    onnx::NodeProto* square = Node("ReduceSumSquare", {orientation}, {name + "/norm2"}, name + "/norm2");
    Ints(square, "axes", {1});
    Int(square, "keepdims", 1);
    Node("Sqrt", {name + "/norm2"}, {name + "/norm"}, name + "/norm");
    Node("Div", {orientation, widen(name + "/norm")}, {name + "/unit"}, name + "/unit");
    Node("Slice",
         {name + "/unit", Int64Constant(name + "/w_begin", {0}), Int64Constant(name + "/w_end", {1}),
          Int64Constant(name + "/w_axis", {1})},
         {name + "/w"}, name + "/w");
    Node("Sign", {name + "/w"}, {name + "/sign"}, name + "/sign");
    Node("Neg", {name + "/sign"}, {name + "/neg_sign"}, name + "/neg_sign");
    Node("Relu", {name + "/neg_sign"}, {name + "/w_negative"}, name + "/w_negative");
    Node("Mul", {name + "/w_negative", FloatConstant(name + "/two", {1}, {2.0f})}, {name + "/flip"}, name + "/flip");
    Node("Sub", {FloatConstant(name + "/one", {1}, {1.0f}), name + "/flip"}, {name + "/hemisphere"},
         name + "/hemisphere");
    Node("Mul", {name + "/unit", widen(name + "/hemisphere")}, {name + "/quaternion"}, name + "/quaternion");
    Int(Node("Concat", {position, name + "/quaternion"}, {"pose"}, name), "axis", 1);
    read_[op.outputs()->Get(0)] = "pose";
    extra_outputs_.emplace_back("pose", Dims{1, 7});
  }

  const Model& model_;
  OnnxFlavour flavour_;
  OnnxOptions options_;
  onnx::GraphProto* graph_;
  std::vector<std::string> names_;
  std::map<int32_t, std::string> read_;     // float files, and tensors the QDQ file keeps float
  std::map<int32_t, Quantized> quantized_;  // QDQ: int8 tensors
  std::map<std::string, int> dequantize_count_;
  std::map<int32_t, std::string> flat_;
  std::set<std::string> node_names_;
  std::vector<std::pair<std::string, Dims>> extra_outputs_;
  std::vector<std::pair<std::string, Dims>> probes_;
};

}  // namespace

std::string OnnxProbeName(const std::string& tensor_name) { return tensor_name + ":probe"; }

const char* OnnxFlavourName(OnnxFlavour flavour) { return flavour == OnnxFlavour::kQdq ? "qdq" : "float"; }

std::vector<std::string> OnnxTensorNames(const Model& model) {
  std::map<std::string, int> uses;
  for (int32_t t = 0; t < model.tensor_count(); ++t) ++uses[Str(model.tensor(t).name())];
  std::vector<std::string> names;
  for (int32_t t = 0; t < model.tensor_count(); ++t) {
    std::string name = Str(model.tensor(t).name());
    if (t == model.input_tensor()) {
      name = "input";
    } else if (name.empty() || name == "input" || name == "pose" || name == "feature" || uses[name] > 1) {
      name += "#" + std::to_string(t);
    }
    names.push_back(name);
  }
  return names;
}

std::string OnnxBytes(const uint8_t* model_bytes, size_t size, OnnxFlavour flavour, const OnnxOptions& options) {
  // The runtime wants 16-byte aligned model bytes.
  model_file::AlignedBytes aligned(std::vector<uint8_t>(model_bytes, model_bytes + size));
  Model model;
  const Status status = model.Load(aligned.data(), aligned.size());
  if (!status.ok()) Fail("model file", std::string(StatusCodeName(status.code())) + ": " + status.message());
  if (options.probe_activations && flavour != OnnxFlavour::kQdq) Fail("options", "probes need the QDQ flavour");

  onnx::ModelProto onnx_model;
  onnx_model.set_ir_version(kIrVersion);
  onnx::OperatorSetIdProto* opset = onnx_model.add_opset_import();
  opset->set_domain("");
  opset->set_version(kOpset);
  onnx_model.set_producer_name("kestrel");
  onnx_model.set_doc_string(std::string("Kestrel model exported to ONNX, ") + OnnxFlavourName(flavour) +
                            " flavour (trainer/onnx/onnx_export.h)");
  if (model.fb().metadata() != nullptr) {
    for (const fb::KeyValue* kv : *model.fb().metadata()) {
      onnx::StringStringEntryProto* entry = onnx_model.add_metadata_props();
      entry->set_key(Str(kv->key()));
      entry->set_value(Str(kv->value()));
    }
  }
  onnx::StringStringEntryProto* entry = onnx_model.add_metadata_props();
  entry->set_key("kestrel_onnx_flavour");
  entry->set_value(OnnxFlavourName(flavour));
  onnx::GraphProto* graph = onnx_model.mutable_graph();
  graph->set_name("kestrel");
  OnnxGraphWriter(model, flavour, options, graph).Write();
  std::string bytes;
  if (!onnx_model.SerializeToString(&bytes)) Fail("serialization", "protobuf could not serialize the model");
  return bytes;
}

void WriteOnnx(const std::vector<uint8_t>& model_bytes, OnnxFlavour flavour, const std::string& path,
               const OnnxOptions& options) {
  const std::string bytes = OnnxBytes(model_bytes.data(), model_bytes.size(), flavour, options);
  model_file::WriteFileAtomically(path, std::vector<uint8_t>(bytes.begin(), bytes.end()));
}

}  // namespace kestrel::onnx_export
