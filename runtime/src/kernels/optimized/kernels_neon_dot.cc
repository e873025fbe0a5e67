// The NEON dot-product kernel table. Compiled with -march=armv8.2-a+dotprod; select.cc uses it only where the CPU has
// the extension.
#include "kernels/optimized/isa_neon_dot.h"
#include "kernels/optimized/kernel_table.h"
#include "kernels/optimized/tables.h"

namespace kestrel::kernels::optimized {

const KernelTable& NeonDotKernels() {
  static constexpr KernelTable kTable = MakeKernelTable<NeonDot>("neon_dot");
  return kTable;
}

}  // namespace kestrel::kernels::optimized
