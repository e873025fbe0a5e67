// Choosing a kernel table: the reference kernels (always there), or an optimised table for an
// instruction set, built in where the target has it and used only when the CPU has it too.
//
//   x86-64:  kAvx2 (AVX2), kAvx512Vnni (AVX-512 F/BW/VL + VNNI), chosen at run time from CPUID.
//   AArch64: kNeon (plain Advanced SIMD, every AArch64 CPU), kNeonDot (the dot-product extension,
//            from the build flags or, on Linux, from the kernel's hardware capabilities).
//   others (Cortex-M7, ...): the reference kernels only.
//
// Every optimised table gives the reference table's bits for every input. It has its own conv,
// fully connected, LSTM cell (matrix-vector part) and pool kernels, and runs the reference kernel
// for an operator without packed weights (kestrel/kernels/packed_layout.h), for copy_channels and
// for the pose output.
#ifndef KESTREL_KERNELS_SELECT_H_
#define KESTREL_KERNELS_SELECT_H_

#include <cstdint>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/status.h"

namespace kestrel::kernels {

enum class KernelChoice : uint8_t {
  kAuto,  // the fastest table this CPU runs (the reference table where there is none)
  kReference,
  kAvx2,
  kAvx512Vnni,
  kNeon,
  kNeonDot,
};

// "auto", "reference", "avx2", "avx512_vnni", "neon", "neon_dot"; nullptr for an unknown value.
const char* KernelChoiceName(KernelChoice choice);
// The inverse of KernelChoiceName; false for an unknown name.
bool ParseKernelChoice(const char* name, KernelChoice* choice);

// True when this build contains the table and this CPU can run it (kAuto and kReference: always).
bool KernelChoiceAvailable(KernelChoice choice);

// Sets *table to the chosen table. kUnsupported (with the reason) when the build lacks it or the
// CPU cannot run it; *table is left alone then.
Status SelectKernels(KernelChoice choice, const KernelTable** table);

}  // namespace kestrel::kernels

#endif  // KESTREL_KERNELS_SELECT_H_
