// The optimised kernel tables, one per ISA file; which exist depends on the target
// (runtime/CMakeLists.txt sets the KESTREL_HAVE_* definitions). select.cc chooses among them.
#ifndef KESTREL_KERNELS_OPTIMIZED_TABLES_H_
#define KESTREL_KERNELS_OPTIMIZED_TABLES_H_

#include "kestrel/kernels/kernel_types.h"

namespace kestrel::kernels::optimized {

const KernelTable& Avx2Kernels();        // kernels_avx2.cc
const KernelTable& Avx512VnniKernels();  // kernels_avx512_vnni.cc
const KernelTable& NeonKernels();        // kernels_neon.cc
const KernelTable& NeonDotKernels();     // kernels_neon_dot.cc

}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_TABLES_H_
