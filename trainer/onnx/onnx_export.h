// ONNX export of a Kestrel model: interop with other runtimes (`kestrel onnx`, and
// `kestrel export --onnx`), and the network the benchmark's peers run (bench/, docs/benchmark.md).
//
// Two flavours of one network, both opset 13, NCHW:
//  kFloat: the real-valued network the int8 model quantizes, exactly: conv and FC weights
//          s_w[o] * q, biases s_in * s_w[o] * b (BatchNorm is already folded in the model file),
//          every operator in float and nothing quantized.
//  kQdq:   ONNX Runtime's QDQ format carrying Kestrel's own quantization: every int8 activation
//          is a QuantizeLinear (its scale and zero point) followed by a DequantizeLinear that its
//          consumers read; weights are int8 initializers with a per-channel DequantizeLinear
//          (axis 0, zero points 0), biases int32 with scale s_in * s_w[o]. A runtime that knows
//          QDQ fuses DQ -> Conv -> (Relu) -> Q into one int8 kernel. Requantization rounding is
//          the other runtime's own, so results differ from Kestrel's by about one LSB.
//
// Operators: Conv2D -> Conv (explicit pads) [+ Relu]; max pool -> MaxPool (ceil_mode kept where
// ONNX's ceil rule gives Kestrel's size, explicit end padding otherwise); average pool ->
// GlobalAveragePool (whole-input window) or AveragePool (count_include_pad 0); concat ->
// Concat(axis 1); fully connected -> Gemm(transB) [+ Relu], inputs with a spatial extent are
// transposed to NHWC order before flattening, as Kestrel flattens; LSTM cell -> per gate two
// Gemms (input and recurrent weights, Kestrel's rows i, f, g, o), Sigmoid / Tanh, and
// c' = f c + i g, h' = o tanh(c') in float (the QDQ file quantizes x and h with Kestrel's
// scales; the cell state stays float: opset 13 has no int16 QuantizeLinear); pose output ->
// q / sqrt(ReduceSumSquare(q)), sign flipped so w >= 0, concatenated after the position.
//
// Graph interface (both flavours):
//   input  "input"          float [1, C, H, W]: the real value of the model's input tensor (the
//                           image after the mean/std normalisation, channels in the InputSpec's
//                           order), i.e. s_in * (q - zp_in).
//   LSTM head, per cell:
//   input  "<h_state>"      float [1, U], "<c_state>" float [1, U]: the state carried in from the
//                           previous frame (zeros after a reset);
//   output "<h>"            float [1, U]: the new hidden state, "<c_state>:next" the new cell state.
//                           The state across frames lives outside the graph: the caller feeds these
//                           back in on the next frame (Kestrel's carried-state mode).
//   output "feature"        float [1, F]: the backbone's feature vector.
//   output "pose"           float [1, 7]: position x y z (m), then the unit quaternion w x y z of the
//                           camera-to-world rotation with w >= 0.
//   QDQ with probe_activations: also every int8 activation as output "<tensor>:probe", float NCHW
//                           (or [1, N]) holding exactly s * (q - zp) of the int8 value q, so
//                           q = round(v / s) + zp: the values to compare with Kestrel's tensors. (A
//                           DequantizeLinear of its own: an int8 graph output would stop ONNX
//                           Runtime from fusing the producer into an int8 kernel.)
// Names in the graph: "<tensor>" is a Kestrel tensor's real value; in the QDQ file "<tensor>" is the
// float value before quantization, "<tensor>:int8" (or ":uint8") the QuantizeLinear output and "<tensor>:dq",
// "<tensor>:dq#2", ... the DequantizeLinear each consumer reads.
#ifndef KESTREL_TRAINER_ONNX_ONNX_EXPORT_H_
#define KESTREL_TRAINER_ONNX_ONNX_EXPORT_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "kestrel/model.h"

namespace kestrel::onnx_export {

enum class OnnxFlavour { kFloat, kQdq };

const char* OnnxFlavourName(OnnxFlavour flavour);  // "float", "qdq"

// How the QDQ file stores activations. kInt8 is Kestrel's own (q, zero point). kUint8 stores
// q + 128 with zero point + 128: the same real values and the same rounding, in the activation
// type ONNX Runtime's x86 int8 kernels take (its int8 path converts int8 Q/DQ pairs to uint8
// itself, but only where a QuantizeLinear feeds a single consumer, which leaves every convolution
// that reads a tensor several branches share in float).
enum class QdqActivations { kInt8, kUint8 };

struct OnnxOptions {
  QdqActivations qdq_activations = QdqActivations::kInt8;
  // QDQ only: make every int8 activation a graph output (the cross-check with Kestrel). A file
  // with probes keeps more tensors alive, so time the one without.
  bool probe_activations = false;
};

// The serialized ONNX ModelProto of the Kestrel model in `model_bytes` (a model file's bytes; it
// is verified as the runtime loads it). Throws std::runtime_error naming the operator or tensor
// it cannot express, or the verifier's message.
std::string OnnxBytes(const uint8_t* model_bytes, size_t size, OnnxFlavour flavour,
                      const OnnxOptions& options = OnnxOptions());

// Writes OnnxBytes(...) to `path` atomically (trainer/model_file/model_file.h).
void WriteOnnx(const std::vector<uint8_t>& model_bytes, OnnxFlavour flavour, const std::string& path,
               const OnnxOptions& options = OnnxOptions());

// The ONNX name of every tensor of `model` (its Kestrel name; "input" for the input tensor; a name
// used twice gets "#<index>").
std::vector<std::string> OnnxTensorNames(const Model& model);

// The graph output of an int8 activation named `onnx_tensor_name` (OnnxTensorNames) in a QDQ file
// with probes.
std::string OnnxProbeName(const std::string& onnx_tensor_name);

}  // namespace kestrel::onnx_export

#endif  // KESTREL_TRAINER_ONNX_ONNX_EXPORT_H_
