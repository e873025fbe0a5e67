// The AVX-512 VNNI kernel table. Compiled with -mavx512f -mavx512bw -mavx512vl -mavx512vnni;
// select.cc calls it only on a CPU that has them.
#include "kernels/optimized/conv_driver.h"
#include "kernels/optimized/isa_avx512_vnni.h"
#include "kernels/optimized/pool_driver.h"
#include "kernels/optimized/tables.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels::optimized {
namespace {

void Conv(const Conv2DParams& params, const ConstInt8View& input, const ConvFilter& filter, const Int8View& output) {
  Conv2D<Avx512Vnni>(params, input, filter, output);
}

void FullyConnectedToInt8(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights,
                          const int32_t* bias, int8_t* output) {
  FullyConnected<Avx512Vnni>(params, input, weights, bias, output, &reference::FullyConnectedInt8);
}

void FullyConnectedToInt32(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights,
                           const int32_t* bias, int32_t* output) {
  FullyConnected<Avx512Vnni>(params, input, weights, bias, output, &reference::FullyConnectedInt32);
}

}  // namespace

const KernelTable& Avx512VnniKernels() {
  static constexpr KernelTable kTable = {
      "avx512_vnni",
      Conv,
      MaxPool2D,
      AveragePool2D,
      reference::CopyChannels,
      FullyConnectedToInt8,
      FullyConnectedToInt32,
      reference::LstmCell,
      reference::PoseOutput,
  };
  return kTable;
}

}  // namespace kestrel::kernels::optimized
