// The kernel table of one ISA: the conv and FC driver, the LSTM cell (lstm_driver.h) and its
// element-wise update (lstm_update.h) and the pools over that ISA's primitives; copy_channels (a
// memcpy per pixel) and the pose output are the reference kernels. Included by the kernels_*.cc
// files only.
#ifndef KESTREL_KERNELS_OPTIMIZED_KERNEL_TABLE_H_
#define KESTREL_KERNELS_OPTIMIZED_KERNEL_TABLE_H_

#include <cstdint>

#include "kernels/optimized/conv_driver.h"
#include "kernels/optimized/lstm_driver.h"
#include "kernels/optimized/lstm_update.h"
#include "kernels/optimized/pool_driver.h"
#include "kestrel/kernels/kernel_types.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

template <class Isa>
void FullyConnectedToInt8(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights,
                          const int32_t* bias, int8_t* output) {
  FullyConnected<Isa>(params, input, weights, bias, output, &reference::FullyConnectedInt8);
}

template <class Isa>
void FullyConnectedToInt32(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights,
                           const int32_t* bias, int32_t* output) {
  FullyConnected<Isa>(params, input, weights, bias, output, &reference::FullyConnectedInt32);
}

// The largest slot any of the table's tasks needs: a conv task's (also the fully connected
// layer's and the LSTM cell's products) or a pool task's.
template <class Isa>
constexpr KernelScratch ScratchOf() {
  constexpr size_t conv = ConvTaskScratch<Isa>::kBytes;
  constexpr size_t pool = AlignTo64(kPoolTaskScratchBytes);
  return KernelScratch{conv > pool ? conv : pool, kLstmGateRowBytes};
}

template <class Isa>
constexpr KernelTable MakeKernelTable(const char* name) {
  return KernelTable{name,
                     ScratchOf<Isa>(),
                     &Conv2D<Isa>,
                     &MaxPool2D<Isa>,
                     &AveragePool2D,
                     &reference::CopyChannels,
                     &FullyConnectedToInt8<Isa>,
                     &FullyConnectedToInt32<Isa>,
                     &LstmCell<Isa>,
                     &LstmUpdateUnits<Isa>,
                     &reference::PoseOutput};
}

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_KERNEL_TABLE_H_
