// The reference implementation's KernelTable.
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels {

const KernelTable& ReferenceKernels() {
  static constexpr KernelTable kTable = {
      "reference",
      KernelScratch{},  // the reference kernels need no scratch
      reference::Conv2D,
      reference::MaxPool2D,
      reference::AveragePool2D,
      reference::CopyChannels,
      reference::FullyConnectedInt8,
      reference::FullyConnectedInt32,
      reference::LstmCell,
      reference::LstmUpdateUnits,
      reference::PoseOutput,
  };
  return kTable;
}

}  // namespace kestrel::kernels
