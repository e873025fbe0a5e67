// The AVX-512 VNNI kernel table. Compiled with -mavx512f -mavx512bw -mavx512vl -mavx512vnni; select.cc uses it only on
// a CPU that has them.
#include "kernels/optimized/isa_avx512_vnni.h"
#include "kernels/optimized/kernel_table.h"
#include "kernels/optimized/tables.h"

namespace kestrel::kernels::optimized {

const KernelTable& Avx512VnniKernels() {
  static constexpr KernelTable kTable = MakeKernelTable<Avx512Vnni>("avx512_vnni");
  return kTable;
}

}  // namespace kestrel::kernels::optimized
