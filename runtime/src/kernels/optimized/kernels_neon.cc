// The plain NEON kernel table (Advanced SIMD, part of every AArch64 CPU).
#include "kernels/optimized/isa_neon.h"
#include "kernels/optimized/kernel_table.h"
#include "kernels/optimized/tables.h"

namespace kestrel::kernels::optimized {

const KernelTable& NeonKernels() {
  static constexpr KernelTable kTable = MakeKernelTable<Neon>("neon");
  return kTable;
}

}  // namespace kestrel::kernels::optimized
