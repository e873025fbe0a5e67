// Thread counts a user gives (--threads): more threads than the cores this process may use only
// fight over them (1000 on 2 cores stalled the machine at a load average of 160), so every
// command bounds its thread flags by UsableCores.
#ifndef KESTREL_TRAINER_UTIL_CORES_H_
#define KESTREL_TRAINER_UTIL_CORES_H_

#include <string>

namespace kestrel::util {

// The cores this process may run on (its CPU affinity, which taskset and containers narrow).
int UsableCores();

// `threads` when it lies in [1, UsableCores()], UsableCores() for 0; otherwise throws
// std::invalid_argument "NAME THREADS: this process may use N cores; give 1 to N (0: every core)".
int CheckedThreadCount(const std::string& name, int threads);

}  // namespace kestrel::util

#endif  // KESTREL_TRAINER_UTIL_CORES_H_
