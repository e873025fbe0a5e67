// Reference fully connected layer (docs/integer-arithmetic.md, "Fully connected").
#include <cstddef>
#include <cstdint>

#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/requantize.h"

namespace kestrel::kernels::reference {
namespace {

// out[o] = requant(bias[o] + sum_k (input[k] - input_zero_point) * weights[o, k], o), converted
// to Output (the requantization's bounds keep it inside Output's range).
template <typename Output>
void FullyConnected(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights, const int32_t* bias,
                    Output* output) {
  for (int32_t o = 0; o < params.output_size; ++o) {
    const int8_t* row = weights + ptrdiff_t{o} * params.input_size;
    int32_t acc = bias[o];
    for (int32_t k = 0; k < params.input_size; ++k) acc += (int32_t{input[k]} - params.input_zero_point) * row[k];
    output[o] = static_cast<Output>(Requantize(acc, params.requant, o));
  }
}

}  // namespace

void FullyConnectedInt8(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights,
                        const int32_t* bias, int8_t* output) {
  FullyConnected(params, input, weights, bias, output);
}

void FullyConnectedInt32(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights,
                         const int32_t* bias, int32_t* output) {
  FullyConnected(params, input, weights, bias, output);
}

}  // namespace kestrel::kernels::reference
