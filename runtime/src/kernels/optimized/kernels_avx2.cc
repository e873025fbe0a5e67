// The AVX2 kernel table. Compiled with -mavx2; select.cc uses it only on a CPU that has AVX2.
#include "kernels/optimized/isa_avx2.h"
#include "kernels/optimized/kernel_table.h"
#include "kernels/optimized/tables.h"

namespace kestrel::kernels::optimized {

const KernelTable& Avx2Kernels() {
  static constexpr KernelTable kTable = MakeKernelTable<Avx2>("avx2");
  return kTable;
}

}  // namespace kestrel::kernels::optimized
