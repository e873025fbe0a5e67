// The operator kernels' interface: plain pointers and sizes, no FlatBuffers, so that reference
// and optimised kernels can be tested against each other on arrays, and chosen at run time
// through a KernelTable. docs/integer-arithmetic.md is the contract every kernel follows.
#ifndef KESTREL_KERNELS_KERNEL_TYPES_H_
#define KESTREL_KERNELS_KERNEL_TYPES_H_

#include <cstddef>
#include <cstdint>

namespace kestrel {
class WorkerPool;  // kestrel/worker_pool.h
}  // namespace kestrel

namespace kestrel::kernels {

// A batch-1 NHWC activation. The channels of one pixel are contiguous; consecutive pixels are
// `pixel_stride` elements apart: `channels` for a dense tensor, more for a channel slice of a
// concat output (each branch writes straight into its slice).
template <typename T>
struct ActivationView {
  T* data = nullptr;
  int32_t height = 0;
  int32_t width = 0;
  int32_t channels = 0;
  int32_t pixel_stride = 0;
};
using ConstInt8View = ActivationView<const int8_t>;
using Int8View = ActivationView<int8_t>;

// Where an operator's kernel runs: the threads it may split its work over, and the scratch
// memory its tasks work in, which the memory planner placed in the arena for this operator's
// step (KernelTable::scratch says how much; no kernel keeps a large buffer on its stack). A task
// given thread number t (WorkerPool::Task) uses only TaskScratch(t); the kernel's calling
// thread may use `shared` between its tasks. The reference kernels need neither.
struct Workspace {
  WorkerPool* workers = nullptr;  // nullptr: the calling thread only; results never depend on it
  uint8_t* shared = nullptr;      // KernelScratch::lstm_gate_row_bytes per gate row (lstm_cell)
  uint8_t* tasks = nullptr;       // one slot of task_bytes per thread, 64-byte aligned
  size_t task_bytes = 0;
  uint8_t* TaskScratch(int32_t thread) const { return tasks + static_cast<size_t>(thread) * task_bytes; }
};

// What a table's kernels need of the Workspace. The planner gives an operator that runs tasks
// (conv2d, the pools, the fully connected layer, the LSTM cell's products) task_bytes (a multiple
// of 64) for each of the thread_count() threads, and the LSTM cell lstm_gate_row_bytes * 4U
// more as `shared` (at most 64 bytes a row). Zero for a table that needs none (the reference).
struct KernelScratch {
  size_t task_bytes = 0;
  size_t lstm_gate_row_bytes = 0;
};

// Requantization of int32 accumulators into the output type (docs/integer-arithmetic.md):
//   out = clamp(MultiplyByQuantizedMultiplier(acc, multiplier[c], shift[c]) + output_zero_point,
//               output_min, output_max)
// with the addition done in int64. `count` is 1 (one pair for all channels) or the number of
// output channels. ReLU is output_min = max(output_zero_point, type minimum).
struct Requantization {
  const int32_t* multiplier = nullptr;
  const int32_t* shift = nullptr;
  int32_t count = 0;
  int32_t output_zero_point = 0;
  int32_t output_min = -128;
  int32_t output_max = 127;
};

// Filter OHWI int8 (symmetric per output channel), bias int32 per output channel.
// acc = bias[o] + sum over (kh, kw, i) inside the input of (in - input_zero_point) * filter;
// taps that fall into the padding contribute nothing.
struct Conv2DParams {
  int32_t stride_h = 1;
  int32_t stride_w = 1;
  int32_t pad_top = 0;
  int32_t pad_left = 0;
  int32_t input_zero_point = 0;
  Requantization requant;
  Workspace workspace;  // the optimised kernels' threads and scratch; the reference ignores it
};
struct ConvFilter {
  const int8_t* data = nullptr;
  const int32_t* bias = nullptr;
  int32_t out_channels = 0;
  int32_t kernel_h = 0;
  int32_t kernel_w = 0;
  int32_t in_channels = 0;
  // Optional copy of `data` in the BLOCKED_16X4 layout (kestrel/kernels/packed_layout.h), as the
  // model file stores it. Optimised tables need it and run the reference kernel without it.
  const uint8_t* packed = nullptr;
};

// Output (oy, ox) covers input rows oy * stride_h - pad_top .. + filter_h - 1, clipped to the
// input (columns likewise). Max takes the largest value; average sums in int32 and divides by
// the number of real inputs in the window, rounding half away from zero. Quantization passes
// through unchanged.
struct Pool2DParams {
  int32_t filter_h = 1;
  int32_t filter_w = 1;
  int32_t stride_h = 1;
  int32_t stride_w = 1;
  int32_t pad_top = 0;
  int32_t pad_left = 0;
  Workspace workspace;  // as in Conv2DParams
};

// out[o] = requant(bias[o] + sum_k (in[k] - input_zero_point) * weights[o * input_size + k]).
// Output int8 (an activation) or int32 (a regressor; zero point 0, bounds the int32 range).
struct FullyConnectedParams {
  int32_t input_size = 0;
  int32_t output_size = 0;
  int32_t input_zero_point = 0;
  Requantization requant;
  // Optional BLOCKED_16X4 copy of the [O, K] weights, packed as an O x 1 x 1 x K filter
  // (kestrel/kernels/packed_layout.h); as ConvFilter::packed.
  const uint8_t* packed_weights = nullptr;
  Workspace workspace;  // as in Conv2DParams
};

// One LSTM step in TFLite's 8x8_16 scheme (docs/integer-arithmetic.md, "LSTM cell").
// For gate row r of 4U (input, forget, cell candidate, output):
//   gx = MBQM(bias[r] + sum_k (x[k] - input_zero_point) * wx[r, k], input_multiplier[r], input_shift[r])
//   gh = MBQM(sum_j (h[j] - hidden_zero_point) * wh[r, j], recurrent_multiplier[r], recurrent_shift[r])
//   pre[r] = saturate_int16(gx + gh)                                   (Q3.12)
// i, f, o = logistic(pre) and g = tanh(pre), all Q0.15 (gemmlowp fixedpoint);
//   c' = saturate_int16(RDBPOT(f * c, 15) + RDBPOT(i * g, 15 + cell_integer_bits))
//   h' = clamp(MBQM(o * tanh(c' as Q(cell_integer_bits)), hidden_multiplier, hidden_shift)
//              + hidden_zero_point, -128, 127)
// c' replaces c_state; h' goes to h_out, then to h_state (so every gate sees the old h).
struct LstmCellParams {
  int32_t input_size = 0;  // K
  int32_t units = 0;       // U
  int32_t input_zero_point = 0;
  int32_t hidden_zero_point = 0;
  const int32_t* input_multiplier = nullptr;  // 4U
  const int32_t* input_shift = nullptr;
  const int32_t* recurrent_multiplier = nullptr;  // 4U
  const int32_t* recurrent_shift = nullptr;
  int32_t hidden_multiplier = 0;
  int32_t hidden_shift = 0;
  int32_t cell_integer_bits = 4;
  Workspace workspace;  // as in Conv2DParams
};
struct LstmWeights {
  const int8_t* input_weights = nullptr;      // [4U, K]
  const int8_t* recurrent_weights = nullptr;  // [4U, U]
  const int32_t* bias = nullptr;              // [4U]
  // Optional BLOCKED_16X4 copies of the two matrices (as FullyConnectedParams::packed_weights);
  // optimised tables need both and run the reference kernel otherwise.
  const uint8_t* packed_input_weights = nullptr;
  const uint8_t* packed_recurrent_weights = nullptr;
};

// Position: MBQM(position[i], position_multiplier, position_shift) metres in Q15.16.
// Orientation: the int32 quaternion normalised to Q1.30 with w >= 0 (the exact integer
// algorithm is in docs/integer-arithmetic.md, "Pose output"); an all-zero quaternion gives
// the identity.
struct PoseOutputParams {
  int32_t position_multiplier = 0;
  int32_t position_shift = 0;
};

// The kernels of one implementation (reference, AVX2, AVX-512 VNNI, NEON, ...). Every optimised
// table must give the reference table's bits for every input.
struct KernelTable {
  const char* name;
  KernelScratch scratch;
  void (*conv2d)(const Conv2DParams& params, const ConstInt8View& input, const ConvFilter& filter,
                 const Int8View& output);
  void (*max_pool2d)(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output);
  void (*average_pool2d)(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output);
  // Copies `input` into `output` (a channel slice of a concat output); a no-op when the planner
  // already made them the same memory.
  void (*copy_channels)(const ConstInt8View& input, const Int8View& output);
  void (*fully_connected_int8)(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights,
                               const int32_t* bias, int8_t* output);
  void (*fully_connected_int32)(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights,
                                const int32_t* bias, int32_t* output);
  void (*lstm_cell)(const LstmCellParams& params, const int8_t* x, const LstmWeights& weights, int8_t* h_state,
                    int16_t* c_state, int8_t* h_out);
  // lstm_cell's element-wise second half on its own (reference::LstmUpdateUnits), so that it can
  // be tested on every pre-activation value.
  void (*lstm_update_units)(const LstmCellParams& params, const int16_t* pre, int16_t* c_state, int8_t* h_out);
  void (*pose_output)(const PoseOutputParams& params, const int32_t* position, const int32_t* orientation,
                      int32_t* pose);
};

}  // namespace kestrel::kernels

#endif  // KESTREL_KERNELS_KERNEL_TYPES_H_
