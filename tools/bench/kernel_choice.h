// Which KernelTable a benchmark runs: the reference kernels are always there; optimised tables
// (AVX2, AVX-512 VNNI, NEON, ...) join the list when the runtime offers them for this CPU.
#ifndef KESTREL_TOOLS_BENCH_KERNEL_CHOICE_H_
#define KESTREL_TOOLS_BENCH_KERNEL_CHOICE_H_

#include <string>
#include <vector>

#include "kestrel/kernels/kernel_types.h"

namespace kestrel::bench {

// The tables this build can run on this CPU, slowest (the portable reference) first.
std::vector<const kernels::KernelTable*> AvailableKernelTables();

// "auto": the last (fastest) available table; otherwise the table of that name. Throws
// std::invalid_argument listing the available names.
const kernels::KernelTable& ChooseKernels(const std::string& name);

}  // namespace kestrel::bench

#endif  // KESTREL_TOOLS_BENCH_KERNEL_CHOICE_H_
