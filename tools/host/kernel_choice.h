// What the tools' `--kernels NAME` and `--threads N` ask of the runtime: a KernelChoice
// (kestrel/kernels/select.h) that this build and CPU can run, and a worker pool for N > 1.
#ifndef KESTREL_TOOLS_HOST_KERNEL_CHOICE_H_
#define KESTREL_TOOLS_HOST_KERNEL_CHOICE_H_

#include <memory>
#include <string>
#include <vector>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/kernels/select.h"
#include "tools/host/thread_pool.h"

namespace kestrel::host {

// The tables this build can run on this CPU, slowest (the portable reference) first, the one
// `auto` picks last.
std::vector<const kernels::KernelTable*> AvailableKernelTables();

// "auto|reference|avx2|avx512_vnni" (what AvailableKernelTables() holds here), for help texts.
std::string KernelNamesHelp();

// The choice named `name` ("auto" or a table name). Throws std::invalid_argument for an unknown
// name or one this build or CPU cannot run, listing the available names.
kernels::KernelChoice ChooseKernels(const std::string& name);

// A pool of `threads` (>= 1) for SessionOptions::workers; nullptr for one thread, so that the
// kernels run unsplit on the calling thread.
std::unique_ptr<ThreadPool> MakeWorkers(int threads);

}  // namespace kestrel::host

#endif  // KESTREL_TOOLS_HOST_KERNEL_CHOICE_H_
